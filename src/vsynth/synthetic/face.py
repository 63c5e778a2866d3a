"""The synthetic face: articulatory parameters -> the 34 landmarks -> a rendered frame.

Geometry is defined in a canonical 360x288 frame; head motion is a similarity transform applied to
the whole rendered canonical image and to the landmarks alike, so the landmarks stay exact.
Colours are BGR.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from vsynth.synthetic.articulation import APERTURE, JAW, PROTRUSION, SPREAD, TEETH

SKIN = np.array([120, 150, 205], float)
NECK = np.array([100, 128, 180], float)
LIP = np.array([95, 85, 170], float)
MOUTH = np.array([45, 30, 55], float)
TEETH_COLOUR = np.array([215, 225, 230], float)
BACKGROUND_TOP = np.array([120, 100, 80], float)
BACKGROUND_BOTTOM = np.array([90, 75, 60], float)
SUBPIXEL_SHIFT = 4  # cv2 fixed-point drawing: coordinates in 1/16 pixel


@dataclass(frozen=True)
class FaceGeometry:
    width: int = 360
    height: int = 288
    mouth_x: float = 180.0
    mouth_y: float = 200.0
    lip_half_width: float = 27.0  # neutral mouth half width, pixels
    max_gap: float = 24.0  # inner lip gap at aperture 1
    upper_thickness: float = 7.0
    lower_thickness: float = 9.0
    chin_y: float = 258.0
    max_jaw_drop: float = 16.0
    face_centre: tuple[float, float] = (180.0, 150.0)
    face_axes: tuple[float, float] = (92.0, 118.0)


def _profile(u: np.ndarray) -> np.ndarray:
    """Height profile of a lip across its width, u in [-1, 1]: 1 at the centre, 0 at the corners."""
    return np.sqrt(np.clip(1.0 - u**2, 0.0, 1.0))


def landmarks_from_parameters(params: np.ndarray, geom: FaceGeometry = FaceGeometry()) -> np.ndarray:
    """(34, 2) landmarks in canonical coordinates, in the order of vsynth.landmarks."""
    a, spread, prot, jaw = (float(params[i]) for i in (APERTURE, SPREAD, PROTRUSION, JAW))
    mx, my = geom.mouth_x, geom.mouth_y
    hw = geom.lip_half_width * (1.0 + 0.18 * spread - 0.15 * prot)
    hwi = hw * (0.80 - 0.22 * prot)  # rounding pulls the inner corners in
    gap = geom.max_gap * max(a, 0.0)
    # The jaw carries the lower lip: the gap opens mostly downwards.
    up_inner, low_inner = 0.3 * gap, 0.7 * gap
    tu = geom.upper_thickness * (1.0 + 0.35 * prot)
    tl = geom.lower_thickness * (1.0 + 0.35 * prot)

    def outer_upper(u):
        bow = 0.12 * tu * np.exp(-(((np.abs(u) - 0.3) / 0.15) ** 2))  # Cupid's bow peaks
        return my - up_inner * _profile(u * hw / hwi) - tu * (0.35 + 0.65 * _profile(u)) - bow

    def outer_lower(u):
        return my + low_inner * _profile(u * hw / hwi) + tl * (0.3 + 0.7 * _profile(u))

    pts = np.zeros((34, 2))
    # Outer lip, clockwise from the left corner: 48, 49..53 upper, 54 right corner, 55..59 lower.
    upper_u = np.array([-0.62, -0.3, 0.0, 0.3, 0.62])
    lower_u = np.array([0.62, 0.3, 0.0, -0.3, -0.62])
    pts[0] = (mx - hw, my)
    pts[1:6, 0] = mx + upper_u * hw
    pts[1:6, 1] = outer_upper(upper_u)
    pts[6] = (mx + hw, my)
    pts[7:12, 0] = mx + lower_u * hw
    pts[7:12, 1] = outer_lower(lower_u)
    # Inner lip: 60 left corner, 61..63 upper, 64 right corner, 65..67 lower.
    iu = np.array([-0.5, 0.0, 0.5])
    pts[12] = (mx - hwi, my)
    pts[13:16, 0] = mx + iu * hwi
    pts[13:16, 1] = my - up_inner * _profile(iu)
    pts[16] = (mx + hwi, my)
    pts[17:20, 0] = mx - iu * hwi
    pts[17:20, 1] = my + low_inner * _profile(iu)
    # Jaw, dlib 4..12: a U from the left lower cheek through the chin; the chin drops with the jaw.
    angles = np.linspace(np.pi * 0.95, np.pi * 0.05, 9)
    drop = geom.max_jaw_drop * max(jaw, 0.0)
    weight = np.sin(angles) ** 2  # points near the chin move most
    pts[20:29, 0] = mx + 80.0 * np.cos(angles)
    pts[20:29, 1] = 190.0 + (geom.chin_y - 190.0) * np.sin(angles) + drop * weight
    # Nostrils, dlib 31..35.
    pts[29:34, 0] = mx + np.array([-14.0, -7.0, 0.0, 7.0, 14.0])
    pts[29:34, 1] = np.array([171.0, 174.0, 175.0, 174.0, 171.0])
    return pts


def _poly(points: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(points) * (1 << SUBPIXEL_SHIFT)).astype(np.int32).reshape(-1, 1, 2)


def _fill(img: np.ndarray, points: np.ndarray, colour) -> None:
    cv2.fillPoly(img, [_poly(points)], tuple(float(c) for c in colour), cv2.LINE_AA, SUBPIXEL_SHIFT)


@lru_cache(maxsize=16)
def _catmull_rom_basis(n: int, closed: bool, samples: int) -> np.ndarray:
    """Matrix B with B @ points = Catmull-Rom samples through the points (they lie on the curve)."""
    rows = []
    segs = n if closed else n - 1
    for i in range(segs):
        idx = [(i - 1) % n if closed else max(i - 1, 0), i, (i + 1) % n, (i + 2) % n if closed else min(i + 2, n - 1)]
        for t in np.linspace(0, 1, samples, endpoint=False):
            w = 0.5 * np.array([-t + 2 * t**2 - t**3, 2 - 5 * t**2 + 3 * t**3, t + 4 * t**2 - 3 * t**3, -(t**2) + t**3])
            row = np.zeros(n)
            np.add.at(row, idx, w)
            rows.append(row)
    if not closed:
        row = np.zeros(n)
        row[-1] = 1.0
        rows.append(row)
    return np.array(rows)


def _smooth_contour(points: np.ndarray, closed: bool = True, samples: int = 8) -> np.ndarray:
    """Catmull-Rom interpolation through the points, so lips look curved but pass through them."""
    p = np.asarray(points, float)
    return _catmull_rom_basis(len(p), closed, samples) @ p


class FaceRenderer:
    """Draws canonical frames. Everything above the mouth region is static and drawn once; each
    frame redraws only the lower-face region of interest (the jaw, lips and mouth move)."""

    def __init__(self, geom: FaceGeometry = FaceGeometry()):
        self.geom = geom
        h, w = geom.height, geom.width
        ramp = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
        self.background = ((BACKGROUND_TOP * (1 - ramp) + BACKGROUND_BOTTOM * ramp) * np.ones((h, w, 1))).astype(
            np.float32
        )
        yy, xx = np.mgrid[0:h, 0:w]
        cx, cy = geom.face_centre
        ax, ay = geom.face_axes
        r2 = ((xx - cx) / ax) ** 2 + ((yy - cy) / ay) ** 2
        # Soft shading: darker towards the face edge, light from the upper left.
        shading = (1.0 - 0.25 * np.clip(r2, 0, 1.3) ** 2 + 0.06 * (cx - xx) / ax - 0.04 * (yy - cy) / ay)[..., None]
        self.skin = (SKIN[None, None, :] * shading).astype(np.float32)
        self.face_top = cv2.ellipse2Poly((int(cx), int(cy)), (int(ax), int(ay)), 0, 180, 360, 5).astype(float)
        self.neck = np.array([[cx - 55, 200], [cx + 55, 200], [cx + 65, h], [cx - 65, h]], float)
        # The region each frame redraws: below the nostrils, across the jaw.
        self.roi = (slice(int(geom.mouth_y - 21), h), slice(int(cx - 100), int(cx + 101)))
        neutral = landmarks_from_parameters(np.array([0.04, 0.0, 0.1, 0.05, 0.0]), geom)
        self.static = self._draw_full(np.array([0.04, 0.0, 0.1, 0.05, 0.0]), neutral)

    def _draw_full(self, params: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
        img = self.background.copy()
        self._draw_lower_face(img, self.skin, params, landmarks, offset=np.zeros(2))
        self._draw_eyes_and_nose(img, landmarks[29:34])
        return img

    def render(self, params: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
        """A float32 canonical frame (H, W, 3) for the given parameters and their landmarks."""
        img = self.static.copy()
        ys, xs = self.roi
        offset = np.array([xs.start, ys.start], float)
        roi = self.background[ys, xs].copy()
        self._draw_lower_face(roi, self.skin[ys, xs], params, landmarks, offset)
        img[ys, xs] = roi
        return img

    def _draw_lower_face(
        self, img: np.ndarray, skin: np.ndarray, params: np.ndarray, landmarks: np.ndarray, offset: np.ndarray
    ) -> None:
        lm = landmarks - offset
        _fill(img, self.neck - offset, NECK)
        face_mask = np.zeros(img.shape[:2], np.float32)
        # Forehead and cheeks (left -> top -> right), then the jaw back from right to left.
        face = np.vstack([self.face_top - offset, lm[20:29][::-1]])
        cv2.fillPoly(face_mask, [_poly(face)], 1.0, cv2.LINE_AA, SUBPIXEL_SHIFT)
        img[:] = img * (1 - face_mask[..., None]) + skin * face_mask[..., None]
        outer = _smooth_contour(lm[0:12])
        inner = _smooth_contour(lm[12:20])
        _fill(img, outer, LIP * 0.95)
        # Mouth interior and teeth, clipped to the inner lip contour.
        gap = lm[17:20, 1].mean() - lm[13:16, 1].mean()
        if gap > 0.5:
            mouth = np.zeros(img.shape[:2], np.float32)
            cv2.fillPoly(mouth, [_poly(inner)], 1.0, cv2.LINE_AA, SUBPIXEL_SHIFT)
            interior = np.empty_like(img)
            interior[:] = MOUTH
            teeth = float(params[TEETH])
            if teeth > 0.02:
                top = lm[13:16, 1].min()
                x0, x1 = lm[12, 0], lm[16, 0]
                height = teeth * min(gap * 0.55, 6.0)
                rect = np.array([[x0, top - 2], [x1, top - 2], [x1, top + height], [x0, top + height]])
                _fill(interior, rect, TEETH_COLOUR)
            img[:] = img * (1 - mouth[..., None]) + interior * mouth[..., None]
        # A darker line where the lips meet.
        cv2.polylines(img, [_poly(inner)], True, tuple(float(c) for c in LIP * 0.6), 1, cv2.LINE_AA, SUBPIXEL_SHIFT)

    def _draw_eyes_and_nose(self, img: np.ndarray, nostrils: np.ndarray) -> None:
        cx = self.geom.face_centre[0]
        for side in (-1, 1):
            ex, ey = cx + side * 38, 118
            cv2.ellipse(img, (int(ex), ey), (17, 8), 0, 0, 360, (235, 235, 240), -1, cv2.LINE_AA)
            cv2.circle(img, (int(ex), ey), 6, (60, 50, 40), -1, cv2.LINE_AA)
            cv2.circle(img, (int(ex), ey), 3, (15, 15, 15), -1, cv2.LINE_AA)
            cv2.ellipse(img, (int(ex), ey - 16), (21, 5), 0, 190, 350, (50, 60, 80), 3, cv2.LINE_AA)
        # The nose: a ridge shadow down to the alae, and its base through the nostril landmarks.
        ridge = np.array([[cx - 6, 125], [cx - 12, 158], nostrils[0] + (-3, -2)])
        cv2.polylines(img, [_poly(ridge)], False, tuple(float(c) for c in SKIN * 0.8), 2, cv2.LINE_AA, SUBPIXEL_SHIFT)
        cv2.polylines(
            img,
            [_poly(_smooth_contour(nostrils, closed=False, samples=4))],
            False,
            tuple(float(c) for c in SKIN * 0.55),
            2,
            cv2.LINE_AA,
            SUBPIXEL_SHIFT,
        )
        for i in (1, 3):
            centre = nostrils[i] + (0, -2.5)
            cv2.ellipse(
                img,
                (int(round(centre[0])), int(round(centre[1]))),
                (4, 2),
                0,
                0,
                360,
                tuple(float(c) for c in SKIN * 0.35),
                -1,
                cv2.LINE_AA,
            )


def similarity_matrix(dx: float, dy: float, angle_deg: float, scale: float, centre: tuple[float, float]) -> np.ndarray:
    """2x3 matrix of a rotation/scale about ``centre`` followed by a translation."""
    m = cv2.getRotationMatrix2D(centre, angle_deg, scale)
    m[:, 2] += (dx, dy)
    return m


def apply_similarity(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ m[:, :2].T + m[:, 2]
