"""The Active Appearance Model: Procrustes-aligned shape PCA, appearance PCA on shape-normalised
textures, and a combined shape+appearance PCA whose coefficients are the AAM vector.

Conventions. A shape is (34, 2) image coordinates in the order of vsynth.landmarks. The reference
frame holds the mean shape at the training set's mean size, so textures are at about the video's
resolution. The global pose of a face is a similarity transform about the reference centroid,
q = (a, b, tx, ty): x' = c + [[1 + a, -b], [b, 1 + a]] (x - c) + t.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vsynth.aam.warp import PiecewiseAffineWarp, margin_operator
from vsynth.utils.fileio import atomic_path


def _centre_scale(shape: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    c = shape.mean(0)
    x = shape - c
    s = float(np.sqrt((x**2).sum()))
    return x / s, c, s


def similarity_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares similarity (M 2x2 = scale*rotation, t) with dst ~ src @ M.T + t."""
    sc, dc = src.mean(0), dst.mean(0)
    x, y = src - sc, dst - dc
    denom = (x**2).sum()
    a = (x * y).sum() / denom
    b = (x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]).sum() / denom
    m = np.array([[a, -b], [b, a]])
    return m, dc - sc @ m.T


def procrustes(shapes: np.ndarray, iterations: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Generalised Procrustes analysis: (aligned shapes (N, 34, 2) of unit size, mean shape)."""
    normed = np.stack([_centre_scale(s)[0] for s in shapes])
    mean = normed[0]
    for _ in range(iterations):
        aligned = []
        for s in normed:
            m, t = similarity_fit(s, mean)
            aligned.append(s @ m.T + t)
        aligned = np.stack(aligned)
        new_mean = _centre_scale(aligned.mean(0))[0]
        m, t = similarity_fit(new_mean, mean)  # keep the mean's orientation fixed
        new_mean = new_mean @ m.T + t
        new_mean = _centre_scale(new_mean)[0]
        if np.abs(new_mean - mean).max() < 1e-10:
            mean = new_mean
            break
        mean = new_mean
    aligned = []
    for s in normed:
        m, t = similarity_fit(s, mean)
        aligned.append(s @ m.T + t)
    return np.stack(aligned), mean


def pca(data: np.ndarray, variance: float | None = None, max_modes: int | None = None):
    """PCA of rows: (mean, components (K, D) orthonormal, eigenvalues (K,), share of variance kept)."""
    mean = data.mean(0)
    x = data - mean
    _, s, vt = np.linalg.svd(x, full_matrices=False)
    eig = s**2 / max(len(data) - 1, 1)
    total = eig.sum()
    k = len(eig)
    if variance is not None:
        k = int(np.searchsorted(np.cumsum(eig) / total, variance) + 1)
    if max_modes is not None:
        k = min(k, max_modes)
    k = max(1, min(k, len(eig)))
    return mean, vt[:k], eig[:k], float(eig[:k].sum() / total)


@dataclass
class AAM:
    """A built model. Arrays are in the reference frame; see the module docstring."""

    mean_shape: np.ndarray  # (34, 2) reference-frame mean shape
    shape_modes: np.ndarray  # (ns, 68) orthonormal, reference pixels
    shape_eigenvalues: np.ndarray  # (ns,)
    margin: np.ndarray  # (V, 34) mesh vertices = margin @ shape
    triangles: np.ndarray  # (T, 3)
    texture_mean: np.ndarray  # (P * C,) appearance mean (C = 3 for colour, 1 for grey)
    texture_modes: np.ndarray  # (na, P * C)
    texture_eigenvalues: np.ndarray
    grey_mean: np.ndarray  # (P,) grey appearance used for fitting
    grey_modes: np.ndarray  # (ng, P)
    shape_weight: float  # Ws of the combined model
    combined_mean: np.ndarray  # (ns + na,)
    combined_modes: np.ndarray  # (nc, ns + na)
    combined_eigenvalues: np.ndarray
    channels: int
    mean_pose: np.ndarray = field(default_factory=lambda: np.zeros(4))  # mean pose of the training frames
    # "gain_bias": each frame's colour texture is normalised photometrically before the appearance
    # PCA (per channel, the gain and bias that best map the reference texture onto it are undone),
    # so lighting stays out of the AAM vector; "none": raw textures.
    photometric: str = "none"
    photometric_reference: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (P * C,) the reference
    variance_kept: dict = field(default_factory=dict)
    _warp: PiecewiseAffineWarp | None = None
    _sampler: np.ndarray | None = None
    _sampler_rows: np.ndarray | None = None
    _photometric_fit: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def num_shape(self) -> int:
        return len(self.shape_modes)

    @property
    def num_texture(self) -> int:
        return len(self.texture_modes)

    @property
    def dim(self) -> int:
        return len(self.combined_modes)

    @property
    def centre(self) -> np.ndarray:
        return self.mean_shape.mean(0)

    @property
    def warp(self) -> PiecewiseAffineWarp:
        if self._warp is None:
            self._warp = PiecewiseAffineWarp.build(self.margin @ self.mean_shape, self.triangles)
        return self._warp

    @property
    def sampler(self) -> np.ndarray:
        """(P, 34) float32: reference-pixel sample positions in an image = sampler @ shape."""
        if self._sampler is None:
            w = self.warp
            blend = np.zeros((w.num_pixels, len(w.ref_vertices)))
            np.add.at(blend, (np.repeat(np.arange(w.num_pixels), 3), w.pixel_vertices.ravel()), w.pixel_weights.ravel())
            self._sampler = (blend @ self.margin).astype(np.float32)
        return self._sampler

    def sample(self, image: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """Bilinear samples (P,) or (P, C) of an image at the reference pixels under a shape."""
        import cv2

        # One row of P samples (maps of 1 x P): cv2.remap is four times faster than on P rows of one.
        if self._sampler_rows is None:
            self._sampler_rows = np.ascontiguousarray(self.sampler.T)  # (34, P)
        xy = np.asarray(shape, np.float32).T @ self._sampler_rows
        out = cv2.remap(image, xy[:1], xy[1:], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        n = xy.shape[1]
        return out.reshape(n) if image.ndim == 2 else out.reshape(n, image.shape[2])

    # --- shapes and poses -------------------------------------------------------------------------
    def shape_from_params(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Image shape N(s0 + S p; q): (34, 2), or (T, 34, 2) for shape parameters (T, ns)."""
        p = np.asarray(p)
        local = self.mean_shape + (p @ self.shape_modes).reshape(p.shape[:-1] + (-1, 2))
        a, b, tx, ty = q
        m = np.array([[1 + a, -b], [b, 1 + a]])
        return self.centre + (local - self.centre) @ m.T + (tx, ty)

    def params_from_shape(self, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose q and shape parameters p that best explain an image shape."""
        c = self.centre
        x = self.mean_shape - c  # centred mean shape
        y = shape - shape.mean(0)
        denom = (x * x).sum()
        a = (x * y).sum() / denom
        b = (x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0]).sum() / denom
        t = shape.mean(0) - c  # the mean shape's centroid is c
        q = np.array([a - 1.0, b, t[0], t[1]])
        # Undo the similarity: local = c + R^-1 (shape - c - t), R = [[a, -b], [b, a]].
        inv = np.array([[a, b], [-b, a]]) / (a * a + b * b)
        local = c + (shape - c - t) @ inv.T
        p = self.shape_modes @ (local - self.mean_shape).ravel()
        return p, q

    def vertices(self, shape: np.ndarray) -> np.ndarray:
        return self.margin @ shape

    # --- textures and the combined model ----------------------------------------------------------
    def texture(self, image: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """Shape-normalised texture of an image (BGR or grey, as the model's channels)."""
        import cv2

        if self.channels == 1 and image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        return self.sample(image, shape).reshape(-1).astype(np.float32)

    def photometric_params(self, texture: np.ndarray) -> np.ndarray:
        """(C, 2) per-channel (gain, bias) with texture ~ gain * reference texture + bias, least
        squares; (gain 1, bias 0) for a model without photometric normalisation."""
        if self.photometric == "none":
            return np.tile(np.array([1.0, 0.0], np.float32), (self.channels, 1))
        if self._photometric_fit is None:  # what gain_bias derives from the reference, once
            reference = self.photometric_reference.reshape(-1, self.channels).astype(float)
            centred = reference - reference.mean(0)
            self._photometric_fit = (
                (centred / (centred * centred).sum(0)).astype(np.float32), reference.mean(0).astype(np.float32)
            )
        weights, level = self._photometric_fit
        t = np.asarray(texture, np.float32).reshape(-1, self.channels)
        gain = (t * weights).sum(0)  # as gain_bias, in float32 for one frame
        return np.stack([np.maximum(gain, 1e-3), t.sum(0) / len(t) - gain * level], -1).astype(np.float32)

    def normalise(self, texture: np.ndarray, photometric: np.ndarray | None = None) -> np.ndarray:
        """A texture in the model's photometric frame: each channel's gain and bias undone."""
        if self.photometric == "none":
            return texture
        photometric = self.photometric_params(texture) if photometric is None else photometric
        t = np.asarray(texture, np.float32).reshape(-1, self.channels)
        return ((t - photometric[:, 1]) / photometric[:, 0]).reshape(-1).astype(np.float32)

    def texture_params(self, texture: np.ndarray, photometric: np.ndarray | None = None) -> np.ndarray:
        """Appearance parameters of a raw texture (normalised first where the model is, by its
        :meth:`photometric_params` unless they are given)."""
        return self.texture_modes @ (self.normalise(texture, photometric) - self.texture_mean)

    def encode(self, p: np.ndarray, b_a: np.ndarray) -> np.ndarray:
        """AAM vector c from shape and appearance parameters."""
        return self.combined_modes @ (np.concatenate([self.shape_weight * p, b_a]) - self.combined_mean)

    def decode(self, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(shape parameters p, appearance parameters b_a) of an AAM vector (or of rows of them)."""
        x = self.combined_mean + c @ self.combined_modes
        return x[..., : self.num_shape] / self.shape_weight, x[..., self.num_shape :]

    def texture_from_params(self, b_a: np.ndarray, photometric: np.ndarray | None = None) -> np.ndarray:
        """The texture of appearance parameters, in the model's photometric frame, or under a
        frame's (C, 2) gain and bias where given."""
        # In the modes' float32: a float64 b_a would copy the whole (n, P * C) matrix to float64.
        t = self.texture_mean + np.asarray(b_a, np.float32) @ self.texture_modes
        if photometric is None:
            return t
        t = t.reshape(-1, self.channels) * photometric[:, 0] + photometric[:, 1]
        return t.reshape(-1)

    # --- persistence ------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        arrays = {k: v for k, v in self.__dict__.items() if isinstance(v, np.ndarray) and k != "_sampler_rows"}
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(
                    f,
                    shape_weight=self.shape_weight,
                    channels=self.channels,
                    photometric=self.photometric,
                    variance_kept=np.array(sorted(self.variance_kept.items()), dtype=object),
                    **arrays,
                )

    @classmethod
    def load(cls, path: str | os.PathLike) -> "AAM":
        if not Path(path).is_file():
            raise FileNotFoundError(f"{path}: no AAM model (run stage 2)")
        z = np.load(path, allow_pickle=True)
        scalars = ("shape_weight", "channels", "variance_kept", "photometric")
        if not set(scalars) <= set(z.files) or "mean_pose" not in z.files:
            raise ValueError(f"{path}: an AAM saved by an older vsynth; rerun stage 2 (./run.sh --stage 2)")
        kwargs = {k: z[k] for k in z.files if k not in scalars}
        return cls(
            shape_weight=float(z["shape_weight"]),
            channels=int(z["channels"]),
            photometric=str(z["photometric"]),
            variance_kept=dict(z["variance_kept"].tolist()),
            **kwargs,
        )


PHOTOMETRIC = ("none", "gain_bias")


def gain_bias(textures: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per channel, the (gain, bias) of the least-squares fit texture ~ gain * reference + bias:
    textures (P, C) -> (C, 2), or (N, P, C) -> (N, C, 2). A gain is kept from falling under 1e-3
    (a blank frame)."""
    t = np.asarray(textures, float)
    r = reference - reference.mean(0)  # (P, C)
    gain = np.einsum("...pc,pc->...c", t, r) / (r * r).sum(0)
    bias = t.mean(-2) - gain * reference.mean(0)
    return np.stack([np.maximum(gain, 1e-3), bias], -1).astype(np.float32)


def photometric_frame(textures: np.ndarray, iterations: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Normalise textures (N, P, C) photometrically to a common frame, as AAMs do (Cootes et al.
    2001, section 3): the reference starts as the raw mean; each texture is mapped onto it by its
    inverse gain and bias; the reference becomes the mean of the normalised textures, brought back
    to the raw mean's overall level and contrast (per channel) so that the frame stays in grey
    levels. Returns (normalised textures, the final reference)."""
    raw_mean = textures.mean(0)
    level, contrast = raw_mean.mean(0), raw_mean.std(0)
    reference = raw_mean
    for _ in range(iterations):
        gb = gain_bias(textures, reference)  # (N, C, 2)
        normed = (textures - gb[:, None, :, 1]) / gb[:, None, :, 0]
        mean = normed.mean(0)
        reference = (mean - mean.mean(0)) / np.maximum(mean.std(0), 1e-12) * contrast + level
    gb = gain_bias(textures, reference)
    return (textures - gb[:, None, :, 1]) / gb[:, None, :, 0], reference


def build_aam(
    images: list[np.ndarray],
    shapes: list[np.ndarray],
    *,
    colour: bool,
    photometric: str,
    shape_variance: float,
    texture_variance: float,
    dim: int,
    margin: float,
) -> AAM:
    """Build an AAM from annotated BGR frames; ``dim`` is the size of the AAM vector. The settings
    have no defaults here: conf/aam.yaml (:class:`~vsynth.aam.config.AamConfig`) states them."""
    import cv2

    shapes = np.asarray(shapes, float)
    if len(shapes) < 3:
        raise ValueError(f"an AAM needs at least 3 annotated frames, got {len(shapes)}")
    aligned, mean_unit = procrustes(shapes)
    sizes = np.array([_centre_scale(s)[2] for s in shapes])
    size = float(sizes.mean())
    # Reference frame: mean shape at the mean size, with room for the margin.
    ref = mean_unit * size
    op = margin_operator(ref, margin)
    verts = op @ ref
    ref = ref - verts.min(0) + 2.0
    op = margin_operator(ref, margin)
    _, modes, eig, kept_shape = pca((aligned * size).reshape(len(shapes), -1), shape_variance)
    mean_shape = ref
    # Shape modes must not contain similarity motion: project it out and re-orthonormalise.
    centred = (mean_shape - mean_shape.mean(0)).ravel()
    rot = np.column_stack([-centred.reshape(-1, 2)[:, 1], centred.reshape(-1, 2)[:, 0]]).ravel()
    tx = np.tile([1.0, 0.0], len(mean_shape))
    ty = np.tile([0.0, 1.0], len(mean_shape))
    sim, _ = np.linalg.qr(np.column_stack([centred, rot, tx, ty]))
    modes = modes - (modes @ sim) @ sim.T
    q, r = np.linalg.qr(modes.T)
    modes = (q * np.sign(np.diag(r))).T
    from scipy.spatial import Delaunay

    triangles = Delaunay(op @ mean_shape).simplices
    model = AAM(
        mean_shape=mean_shape,
        shape_modes=modes,
        shape_eigenvalues=eig,
        margin=op,
        triangles=triangles,
        texture_mean=np.zeros(1),
        texture_modes=np.zeros((0, 1)),
        texture_eigenvalues=np.zeros(0),
        grey_mean=np.zeros(1),
        grey_modes=np.zeros((0, 1)),
        shape_weight=1.0,
        combined_mean=np.zeros(1),
        combined_modes=np.zeros((0, 1)),
        combined_eigenvalues=np.zeros(0),
        channels=3 if colour else 1,
        photometric=photometric,
    )
    if photometric not in PHOTOMETRIC:
        raise ValueError(f"photometric must be one of {', '.join(PHOTOMETRIC)}, got {photometric!r}")
    warp = model.warp
    textures, greys, ps = [], [], []
    for img, s in zip(images, shapes):
        v = model.vertices(s)
        textures.append(warp.warp_to_reference(img if colour else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), v).ravel())
        greys.append(warp.warp_to_reference(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), v).ravel())
        ps.append(model.params_from_shape(s)[0])
    textures, greys, ps = np.array(textures), np.array(greys), np.array(ps)
    if photometric == "gain_bias":
        # The fitter's grey model stays raw: its fit projects out gain and bias already.
        normed, reference = photometric_frame(textures.reshape(len(textures), -1, model.channels))
        textures, model.photometric_reference = normed.reshape(len(textures), -1), reference.reshape(-1)
    t_mean, t_modes, t_eig, kept_tex = pca(textures, texture_variance)
    g_mean, g_modes, _, _ = pca(greys, texture_variance)
    model.texture_mean, model.texture_modes, model.texture_eigenvalues = t_mean, t_modes, t_eig
    model.grey_mean, model.grey_modes = g_mean, g_modes
    b_a = (textures - t_mean) @ t_modes.T
    shape_weight = float(np.sqrt(t_eig.sum() / max(eig.sum(), 1e-12)))
    combined = np.hstack([shape_weight * ps, b_a])
    if dim > min(combined.shape) - 1:
        raise ValueError(
            f"an AAM vector of {dim} dimensions needs more annotated frames or modes "
            f"({len(shapes)} frames, {combined.shape[1]} shape+appearance modes)"
        )
    c_mean, c_modes, c_eig, kept_comb = pca(combined, max_modes=dim)
    model.shape_weight = shape_weight
    model.combined_mean, model.combined_modes, model.combined_eigenvalues = c_mean, c_modes, c_eig
    model.variance_kept = {"shape": kept_shape, "texture": kept_tex, "combined": kept_comb}
    model.mean_pose = np.array([model.params_from_shape(s)[1] for s in shapes]).mean(0)
    return model
