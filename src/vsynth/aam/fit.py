"""Fitting an AAM to images: inverse-compositional, project-out (Matthews & Baker 2004), with a
global similarity transform for head motion, on grey textures.

Precomputed once per model: the steepest-descent images of the mean grey texture for the 4
similarity and ns shape parameters, with the appearance subspace (and gain and bias) projected out,
and the matrix R = H^-1 SD^T. Each iteration then warps the image onto the reference frame (one
product for the sample positions and one cv2.remap over them as a single row), takes R @ (I(W) - A0)
and the residual's appearance coordinates in one product, and composes the inverse increment with
the current warp at the mesh vertices (the first-order vertex composition of Matthews & Baker,
section 4.1; the warp's per-point linear parts are one precomputed product with the shape). The
pose and shape parameters of a shape come from complex arithmetic on precomputed constants.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vsynth.aam.model import AAM


@dataclass
class FitResult:
    shape: np.ndarray  # (34, 2) image coordinates
    p: np.ndarray  # shape parameters
    q: np.ndarray  # pose (a, b, tx, ty)
    error: float  # RMS of the appearance residual (grey levels) after projecting out appearance
    iterations: int


class Fitter:
    def __init__(self, model: AAM, max_iterations: int = 20, tolerance: float = 0.02):
        self.model = model
        self.max_iterations = max_iterations
        self.tolerance = tolerance  # stop when the mean vertex update is below this (pixels)
        warp = model.warp
        self.warp = warp
        n = len(model.mean_shape)
        s0 = model.mean_shape
        c = s0 - s0.mean(0)
        # Similarity basis in the (a, b, tx, ty) parameterisation: d shape / d q at q = 0.
        sim = np.stack(
            [c.ravel(), np.column_stack([-c[:, 1], c[:, 0]]).ravel(), np.tile([1.0, 0.0], n), np.tile([0.0, 1.0], n)]
        )
        self.basis = np.vstack([sim, model.shape_modes])  # (4 + ns, 68): d shape / d (q, p)
        self.num_params = len(self.basis)
        vert_basis = np.stack([model.margin @ b.reshape(-1, 2) for b in self.basis])  # (K, V, 2)
        # Jacobian of the warp at each reference pixel: barycentric blend of the vertex fields.
        jac = np.einsum("pk,jpkd->pjd", warp.pixel_weights, vert_basis[:, warp.pixel_vertices])  # (P, K, 2)
        a0 = model.grey_mean
        a0_img = warp.texture_image(a0)
        gx = cv2.Sobel(a0_img, cv2.CV_32F, 1, 0, ksize=3) / 8.0
        gy = cv2.Sobel(a0_img, cv2.CV_32F, 0, 1, ksize=3) / 8.0
        grad = np.stack([gx[warp.pixel_rows, warp.pixel_cols], gy[warp.pixel_rows, warp.pixel_cols]], 1)
        sd = np.einsum("pd,pkd->pk", grad, jac)  # (P, K)
        # Project out appearance variation, gain (A0) and bias (constant).
        span = np.column_stack([model.grey_modes.T, a0, np.ones_like(a0)])
        u, _ = np.linalg.qr(span)
        sd = sd - u @ (u.T @ sd)
        self.appearance_basis = u.astype(np.float32)
        hessian = sd.T @ sd
        self.update_matrix = np.linalg.solve(hessian, sd.T).astype(np.float32)  # (K, P)
        self.a0 = a0.astype(np.float32)
        # Vertex -> incident triangles, for the per-vertex affine of the composition.
        tri = model.triangles
        incident = (tri[None, :, :] == np.arange(n)[:, None, None]).any(2).astype(float)  # (n, T)
        self.vertex_average = incident / incident.sum(1, keepdims=True)
        ref_v = warp.ref_vertices
        self.ref_tri_inv = np.array(
            [np.linalg.pinv(np.array([ref_v[b] - ref_v[a], ref_v[cc] - ref_v[a]]).T) for a, b, cc in tri]
        )  # (T, 2, 2)
        # The per-point affines are linear in the shape: (n, j, s) with affine[k][i, j] = sum_s
        # composer[k, j, s] shape[s, i], one product (2n, 34) @ (34, 2) per iteration.
        edges = np.zeros((len(tri), 2, len(ref_v)))  # triangle edge vectors from the mesh vertices
        edges[np.arange(len(tri)), 0, tri[:, 1]] += 1
        edges[np.arange(len(tri)), 0, tri[:, 0]] -= 1
        edges[np.arange(len(tri)), 1, tri[:, 2]] += 1
        edges[np.arange(len(tri)), 1, tri[:, 0]] -= 1
        per_triangle = np.einsum("tmv,tmj->tjv", edges, self.ref_tri_inv)  # (T, 2, V)
        self.composer = (np.einsum("nt,tjv->njv", self.vertex_average, per_triangle) @ model.margin).reshape(2 * n, n)
        # One product of the residual gives the update and the appearance coordinates of the error.
        self.stacked = np.vstack([self.update_matrix, self.appearance_basis.T]).astype(np.float32)
        self.centre_c = complex(*model.centre)
        self.centred_mean_c = np.ascontiguousarray(model.mean_shape - model.centre).view(np.complex128).ravel()
        self.centred_norm = float(np.sum(np.abs(self.centred_mean_c) ** 2))
        self.shape_modes = np.ascontiguousarray(model.shape_modes, np.float64)

    def _vertex_affines(self, verts: np.ndarray) -> np.ndarray:
        """Linear part (n, 2, 2) of the current warp at each of the 34 points (mean over triangles):
        the definition of what :meth:`fit` computes as one product, ``composer @ shape``."""
        tri = self.model.triangles
        d = np.stack([verts[tri[:, 1]] - verts[tri[:, 0]], verts[tri[:, 2]] - verts[tri[:, 0]]], 2)  # (T, 2, 2)
        lin = (d @ self.ref_tri_inv).reshape(len(tri), 4)  # image = lin @ ref
        return (self.vertex_average @ lin).reshape(-1, 2, 2)

    def residual(self, grey: np.ndarray, shape: np.ndarray) -> np.ndarray:
        return self.model.sample(grey, shape).astype(np.float32) - self.a0

    def projected_error(self, e: np.ndarray) -> float:
        """RMS of a residual with the appearance subspace (and gain and bias) projected out."""
        return self._error(e, self.appearance_basis.T @ e)

    def error(self, grey: np.ndarray, shape: np.ndarray) -> float:
        return self.projected_error(self.residual(grey, shape))

    def project(self, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, q, model shape): :meth:`AAM.params_from_shape` and then :meth:`AAM.shape_from_params`,
        in complex arithmetic (a point x + iy; the similarity 1 + q0 + i q1 a complex factor), with the
        model's constants precomputed. The centred mean shape sums to zero, so the pose needs no
        centring of ``shape``."""
        z = np.ascontiguousarray(shape, np.float64).view(np.complex128).ravel()
        w = np.vdot(self.centred_mean_c, z) / self.centred_norm  # (1 + a) + i b
        t = z.sum() / len(z) - self.centre_c  # the translation
        local = (z - (self.centre_c + t)) / w - self.centred_mean_c  # undo the similarity: s0 + S p - s0
        p = self.shape_modes @ local.view(np.float64)
        new = w * (self.centred_mean_c + (p @ self.shape_modes).view(np.complex128)) + (self.centre_c + t)
        return p, np.array([w.real - 1.0, w.imag, t.real, t.imag]), new.view(np.float64).reshape(-1, 2)

    def fit(self, grey: np.ndarray, shape: np.ndarray) -> FitResult:
        """Fit from an initial image shape (e.g. the previous frame's, or dlib's landmarks).

        Returns the iterate of the lowest projected-out error, the start included: project-out
        inverse composition is not a descent method (its Jacobian is the mean texture's, and the
        composition is first order), and on real video its later iterates drift, mostly by closing
        an open mouth (on GRID s1 the last iterate's inner-lip aperture at open vowels was 20% under
        dlib's, the best iterate's within 2%).
        A fit that diverges (non-finite values, a shape leaving the image or collapsing) returns the
        initial shape with an infinite error, so that the caller re-initialises.
        """
        p, q, shape = self.project(np.asarray(shape, np.float64))
        start = (shape, p, q)
        height, width = grey.shape[:2]
        num_params = self.num_params
        best = None  # (error, shape, p, q) of the best iterate so far
        it = 0
        for it in range(1, self.max_iterations + 1):
            e = self.residual(grey, shape)
            both = self.stacked @ e  # the increment of (q, p) and the appearance coordinates of e
            err = self._error(e, both[num_params:])
            if best is None or err < best[0]:
                best = (err, shape, p, q)
            ref_step = (both[:num_params] @ self.basis).reshape(-1, 2)  # W(x; delta) - x at the mean shape
            # W_current o W(.; delta)^-1 at the points: s_k - A_k (step_k), A_k the warp's linear part.
            lin = (self.composer @ shape).reshape(-1, 2, 2)  # lin[k, j, i] = A_k[i, j]
            target = shape - lin[:, 0] * ref_step[:, :1] - lin[:, 1] * ref_step[:, 1:]
            p, q, new_shape = self.project(target)
            lo, hi = new_shape.min(), new_shape.max()  # NaN if any is (and an infinity shows here)
            if not (-width <= lo and hi <= 2 * max(width, height) and 0.5 < 1 + q[0] < 2.0):
                return FitResult(start[0], start[1], start[2], float("inf"), it)
            moved = float(np.abs(new_shape - shape).sum()) / new_shape.size
            shape = new_shape
            if moved < self.tolerance:
                break
        err = self.error(grey, shape)
        if best is not None and best[0] < err:
            err, shape, p, q = best
        return FitResult(shape, p, q, err, it)

    @staticmethod
    def _error(e: np.ndarray, coords: np.ndarray) -> float:
        """:meth:`projected_error` from the appearance coordinates ``coords`` = U'e of ``e``:
        |e - U U'e|^2 = |e|^2 - |U'e|^2 for the orthonormal U."""
        return float(np.sqrt(max(float(e @ e) - float(coords @ coords), 0.0) / len(e)))
