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
from numba import njit

from vsynth.aam.model import AAM


@njit(cache=True, boundscheck=False)
def _project(xy, centred_mean, centred_norm, centre, shape_modes, p, q, out):
    """:meth:`Fitter.project` of the (n, 2) shape ``xy`` into ``p``, ``q`` and ``out`` (its model
    shape): the same complex arithmetic, in loops."""
    n = xy.shape[0]
    w = 0j
    zsum = 0j
    for k in range(n):
        z = complex(xy[k, 0], xy[k, 1])
        w += centred_mean[k].conjugate() * z
        zsum += z
    w /= centred_norm
    t = zsum / n - centre
    shift = centre + t
    ns = shape_modes.shape[0]
    for m in range(ns):
        p[m] = 0.0
    for k in range(n):
        local = (complex(xy[k, 0], xy[k, 1]) - shift) / w - centred_mean[k]
        for m in range(ns):
            p[m] += shape_modes[m, 2 * k] * local.real + shape_modes[m, 2 * k + 1] * local.imag
    for k in range(n):
        re, im = 0.0, 0.0
        for m in range(ns):
            re += p[m] * shape_modes[m, 2 * k]
            im += p[m] * shape_modes[m, 2 * k + 1]
        z = w * (centred_mean[k] + complex(re, im)) + shift
        out[k, 0], out[k, 1] = z.real, z.imag
    q[0], q[1], q[2], q[3] = w.real - 1.0, w.imag, t.real, t.imag


@njit(cache=True, boundscheck=False)
def _compose(delta, basis, composer, shape, centred_mean, centred_norm, centre, shape_modes, width, height,
             p, q, out):
    """One iteration's update after the residual's product (``delta``, the increment of (q, p)):
    the inverse increment composed with the current warp at the points (:meth:`Fitter.fit`'s
    steps, in loops), projected onto the model into ``p``, ``q``, ``out``. Returns the mean
    absolute vertex move, or -1 where the fit diverges (non-finite values, a shape leaving the
    image, a scale outside (0.5, 2))."""
    n = shape.shape[0]
    step = np.zeros(2 * n)  # W(x; delta) - x at the mean shape
    for k in range(delta.shape[0]):
        d = np.float64(delta[k])
        for j in range(2 * n):
            step[j] += d * basis[k, j]
    target = np.empty((n, 2))
    for k in range(n):
        for i in range(2):
            a0, a1 = 0.0, 0.0  # the warp's linear part at point k: lin[k, j, i] = (composer @ shape)[2k + j, i]
            for s_ in range(n):
                a0 += composer[2 * k, s_] * shape[s_, i]
                a1 += composer[2 * k + 1, s_] * shape[s_, i]
            target[k, i] = shape[k, i] - a0 * step[2 * k] - a1 * step[2 * k + 1]
    _project(target, centred_mean, centred_norm, centre, shape_modes, p, q, out)
    limit = 2.0 * max(width, height)
    if not (0.5 < 1.0 + q[0] < 2.0):
        return -1.0
    moved = 0.0
    for k in range(n):
        for i in range(2):
            v = out[k, i]
            if not (v >= -width and v <= limit):  # NaN fails too
                return -1.0
            moved += abs(v - shape[k, i])
    return moved / (2 * n)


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
        # w = <s0 - c, z> / |s0 - c|^2 = (1 + a) + i b, t = mean(z) - c the translation; undoing the
        # similarity, local = (z - c - t) / w - (s0 - c) = S p; the model shape w (s0 - c + S p) + c + t.
        p, q = np.empty(len(self.shape_modes)), np.empty(4)
        new = np.empty((len(self.centred_mean_c), 2))
        _project(np.ascontiguousarray(shape, np.float64), self.centred_mean_c, self.centred_norm, self.centre_c,
                 self.shape_modes, p, q, new)
        return p, q, new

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
            # W_current o W(.; delta)^-1 at the points: s_k - A_k (step_k), A_k the warp's linear part
            # (composer @ shape), step = delta @ basis the increment's vertex motion at the mean shape;
            # then projected onto the model (one compiled pass, _compose).
            p, q, new_shape = np.empty(len(p)), np.empty(4), np.empty_like(shape)
            moved = _compose(both[:num_params], self.basis, self.composer, shape, self.centred_mean_c,
                             self.centred_norm, self.centre_c, self.shape_modes, float(width), float(height),
                             p, q, new_shape)
            if moved < 0:
                return FitResult(start[0], start[1], start[2], float("inf"), it)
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
