"""Piecewise-affine warping between a reference frame (the mean shape) and images.

The mesh is a Delaunay triangulation of the 34 landmarks plus a margin: points on the landmarks'
convex hull pushed outwards from the centroid, so the warped region covers a little skin around the
lips and jaw. Margin points are linear in the landmarks, so a mesh is a linear function of a shape.
Every reference pixel inside the mesh stores its triangle and barycentric weights; warping an image
onto the reference is one gather of vertex coordinates and one cv2.remap.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numba import njit


@njit(cache=True, boundscheck=False)
def _affine_maps(tri_map, table, map_x, map_y):
    """Each pixel's reference coordinates from its triangle's affine map (row tri_map + 1 of
    ``table``: (a, b, c, d, e, f) with x' = a x + b y + c, y' = d x + e y + f), in float64 and
    then rounded to float32."""
    h, w = tri_map.shape
    for y in range(h):
        for x in range(w):
            c = table[tri_map[y, x] + 1]
            map_x[y, x] = c[0] * x + c[1] * y + c[2]
            map_y[y, x] = c[3] * x + c[4] * y + c[5]


@njit(cache=True, boundscheck=False)
def _raster_triangles(tri_map, corners):
    """Writes t into every pixel of ``tri_map`` whose centre (x, y) lies inside or on triangle t of
    ``corners`` (T, 3, 2), integer vertex coordinates in 1/16 pixel, for t = 0 .. T - 1 in turn (a
    later triangle over an earlier one where they share an edge). The edge tests are exact integer
    arithmetic, so triangles that share vertices leave no pixel of their union out; triangles of
    no area are skipped. (It replaced one cv2.fillConvexPoly per triangle, whose outline reaches
    about half a pixel beyond each edge, at a tenth of the time: the renderer's mask then covers
    a pixel less at the mesh's rim.)"""
    h, w = tri_map.shape
    for t in range(corners.shape[0]):
        ax, ay = corners[t, 0, 0], corners[t, 0, 1]
        bx, by = corners[t, 1, 0], corners[t, 1, 1]
        cx, cy = corners[t, 2, 0], corners[t, 2, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area == 0:
            continue
        s = 1 if area > 0 else -1
        x0, x1 = max(0, (min(ax, bx, cx) + 15) // 16), min(w - 1, max(ax, bx, cx) // 16)
        y0, y1 = max(0, (min(ay, by, cy) + 15) // 16), min(h - 1, max(ay, by, cy) // 16)
        for y in range(y0, y1 + 1):
            py = 16 * y
            for x in range(x0, x1 + 1):
                px = 16 * x
                if (s * ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) >= 0
                        and s * ((cx - bx) * (py - by) - (cy - by) * (px - bx)) >= 0
                        and s * ((ax - cx) * (py - cy) - (ay - cy) * (px - cx)) >= 0):
                    tri_map[y, x] = t


def margin_operator(shape: np.ndarray, margin: float) -> np.ndarray:
    """Matrix L (V, 34) with L @ s = mesh vertices (the 34 points, then the margin points) of shape s."""
    from scipy.spatial import ConvexHull

    n = len(shape)
    hull = ConvexHull(shape).vertices
    rows = [np.eye(n)]
    centroid = np.full((1, n), 1.0 / n)
    for h in hull:
        e = np.zeros((1, n))
        e[0, h] = 1.0
        rows.append((1.0 + margin) * e - margin * centroid)
    return np.vstack(rows)


@dataclass
class PiecewiseAffineWarp:
    """The reference frame: a mask of pixels inside the mesh of the reference mesh vertices."""

    ref_vertices: np.ndarray  # (V, 2) mesh vertices in the reference frame
    triangles: np.ndarray  # (T, 3) vertex indices
    height: int
    width: int
    pixel_rows: np.ndarray  # (P,) row of each masked pixel
    pixel_cols: np.ndarray  # (P,) column of each masked pixel
    pixel_vertices: np.ndarray  # (P, 3) vertices of each pixel's triangle
    pixel_weights: np.ndarray  # (P, 3) barycentric weights

    @classmethod
    def build(cls, ref_vertices: np.ndarray, triangles: np.ndarray | None = None) -> "PiecewiseAffineWarp":
        ref_vertices = np.asarray(ref_vertices, float)
        if triangles is None:  # a saved model has its triangles: scipy.spatial (0.5 s to import) is not needed
            from scipy.spatial import Delaunay

            triangles = Delaunay(ref_vertices).simplices
        triangles = np.asarray(triangles, np.int64)
        height = int(np.ceil(ref_vertices[:, 1].max())) + 2
        width = int(np.ceil(ref_vertices[:, 0].max())) + 2
        yy, xx = np.mgrid[0:height, 0:width]
        points = np.stack([xx.ravel(), yy.ravel()], 1).astype(float)
        tri_of_pixel = np.full(len(points), -1)
        weights = np.zeros((len(points), 3))
        for t, (a, b, c) in enumerate(triangles):
            pa, pb, pc = ref_vertices[a], ref_vertices[b], ref_vertices[c]
            m = np.array([pb - pa, pc - pa]).T
            if abs(np.linalg.det(m)) < 1e-9:
                continue
            lam = np.linalg.solve(m, (points - pa).T).T  # (N, 2)
            w = np.column_stack([1 - lam.sum(1), lam])
            inside = (w >= -1e-9).all(1) & (tri_of_pixel < 0)
            tri_of_pixel[inside] = t
            weights[inside] = w[inside]
        keep = tri_of_pixel >= 0
        return cls(
            ref_vertices,
            triangles,
            height,
            width,
            yy.ravel()[keep],
            xx.ravel()[keep],
            triangles[tri_of_pixel[keep]],
            weights[keep],
        )

    @property
    def num_pixels(self) -> int:
        return len(self.pixel_rows)

    def mask(self) -> np.ndarray:
        m = np.zeros((self.height, self.width), bool)
        m[self.pixel_rows, self.pixel_cols] = True
        return m

    def sample_points(self, vertices: np.ndarray) -> np.ndarray:
        """Image coordinates (P, 2) of every reference pixel for mesh ``vertices`` (V, 2) in an image."""
        v = vertices[self.pixel_vertices]  # (P, 3, 2)
        return np.einsum("pk,pkd->pd", self.pixel_weights, v)

    def warp_to_reference(self, image: np.ndarray, vertices: np.ndarray) -> np.ndarray:
        """Sample ``image`` (H, W) or (H, W, C) at the mesh: (P,) or (P, C) float32 texture."""
        pts = self.sample_points(vertices).astype(np.float32)
        sampled = cv2.remap(
            image, pts[:, 0].reshape(-1, 1), pts[:, 1].reshape(-1, 1), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return (
            sampled.reshape(self.num_pixels, -1).squeeze(-1).astype(np.float32)
            if image.ndim == 2
            else sampled.reshape(self.num_pixels, image.shape[2]).astype(np.float32)
        )

    def texture_image(self, texture: np.ndarray, fill: float | None = None) -> np.ndarray:
        """A texture vector laid out in the reference frame; outside the mesh, ``fill`` or inpainting."""
        channels = 1 if texture.ndim == 1 else texture.shape[1]
        img = np.zeros((self.height, self.width, channels), np.float32)
        img[self.pixel_rows, self.pixel_cols] = texture.reshape(self.num_pixels, channels)
        if fill is not None:
            outside = ~self.mask()
            img[outside] = fill
        else:
            # Extend the texture outwards so that gradients and interpolation at the edge stay sane.
            outside = (~self.mask()).astype(np.uint8)
            lo, hi = float(img.min()), float(img.max())
            scale = 255.0 / max(hi - lo, 1e-6)
            for c in range(channels):
                u8 = np.clip((img[:, :, c] - lo) * scale, 0, 255).astype(np.uint8)
                filled = cv2.inpaint(u8, outside, 3, cv2.INPAINT_TELEA).astype(np.float32) / scale + lo
                img[:, :, c] = np.where(outside.astype(bool), filled, img[:, :, c])
        return img[:, :, 0] if channels == 1 else img

    def triangle_map(self, vertices: np.ndarray, shape_hw: tuple[int, int]) -> np.ndarray:
        """The triangle covering each pixel of an image of size ``shape_hw`` under the mesh at
        ``vertices``, -1 outside the mesh: the triangle whose closed interior holds the pixel's centre,
        the vertices rounded to 1/16 pixel (:func:`_raster_triangles`; a later triangle over an
        earlier one on their shared edge)."""
        tri_map = np.full(shape_hw, -1, np.int32)
        corners = np.round(np.asarray(vertices, float) * 16).astype(np.int64)[self.triangles]
        _raster_triangles(tri_map, corners)
        return tri_map

    def affine_tables(self, vertices: np.ndarray) -> np.ndarray:
        """Per-triangle affine maps from image to reference coordinates for mesh ``vertices`` (V, 2),
        or for the frames of (N, V, 2) at once, in one batched solve (as cv2.getAffineTransform solves
        each): tables (T + 1, 6), or (N, T + 1, 6), of (a, b, c, d, e, f) with x' = a x + b y + c,
        y' = d x + e y + f, indexed by the triangle map + 1. Row 0 (outside the mesh) and degenerate
        triangles map every pixel to -1."""
        vertices = np.asarray(vertices, float)
        frames = vertices[None] if vertices.ndim == 2 else vertices
        n, num = len(frames), len(self.triangles)
        src = frames[:, self.triangles].astype(np.float32).astype(np.float64)  # (N, T, 3, 2)
        dst = np.broadcast_to(self.ref_vertices[self.triangles].astype(np.float32).astype(np.float64), src.shape)
        e1, e2 = src[:, :, 1] - src[:, :, 0], src[:, :, 2] - src[:, :, 0]
        valid = np.abs(e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]) >= 1e-6  # (N, T)
        table = np.tile(np.array([0.0, 0.0, -1.0, 0.0, 0.0, -1.0]), (n, num + 1, 1))
        if valid.any():
            src_h = np.concatenate([src[valid], np.ones((int(valid.sum()), 3, 1))], 2)  # rows (x, y, 1)
            rows = table[:, 1:]
            rows[valid] = np.linalg.solve(src_h, dst[valid]).transpose(0, 2, 1).reshape(-1, 6)
        return table[0] if vertices.ndim == 2 else table

    def reference_maps(self, vertices: np.ndarray, shape_hw: tuple[int, int]):
        """For each pixel of an image of size ``shape_hw`` covered by the mesh at ``vertices``, its
        reference-frame coordinates: (map_x, map_y, triangle map), -1 outside the mesh and in
        degenerate triangles (the triangle map still marks those as covered)."""
        tri_map = self.triangle_map(vertices, shape_hw)
        map_x, map_y = np.empty(shape_hw, np.float32), np.empty(shape_hw, np.float32)
        _affine_maps(tri_map, self.affine_tables(vertices), map_x, map_y)
        return map_x, map_y, tri_map

    def warp_to_image(
        self, texture: np.ndarray, vertices: np.ndarray, shape_hw: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Paint a texture onto an image canvas of size ``shape_hw`` at mesh ``vertices``.

        Returns (canvas float32 (H, W[, C]), coverage mask float32 (H, W)).
        """
        map_x, map_y, _ = self.reference_maps(vertices, shape_hw)
        canvas = cv2.remap(
            self.texture_image(texture), map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
        )
        return canvas, (map_x >= 0).astype(np.float32)
