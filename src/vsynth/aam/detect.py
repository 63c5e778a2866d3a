"""Face detection and 68-point landmarking with dlib, mapped to vsynth's 34 points.

The detector is dlib's HOG frontal face detector, with OpenCV's Haar cascade as the fallback; the
landmarker is dlib's 68-point predictor from the face-recognition-models package, located on disk
without importing that package (its __init__ pulls in the deprecated pkg_resources).
"""

from __future__ import annotations

import importlib.util
import os
from functools import lru_cache

import numpy as np

from vsynth.landmarks import DLIB_INDICES


class NoFaceError(RuntimeError):
    """No face could be found; the message names the video or frame."""


def model_path(name: str = "shape_predictor_68_face_landmarks.dat") -> str:
    """Path of a model file shipped by face-recognition-models."""
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the face-recognition-models package is not installed (utils/setup_env.sh installs it)")
    path = os.path.join(list(spec.submodule_search_locations)[0], "models", name)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: dlib model file missing from face-recognition-models")
    return path


@lru_cache(maxsize=1)
def _dlib_models():
    import dlib

    return dlib.get_frontal_face_detector(), dlib.shape_predictor(model_path())


@lru_cache(maxsize=1)
def _cascade():
    import cv2

    return cv2.CascadeClassifier(os.path.join(cv2.data.haarcascades, "haarcascade_frontalface_default.xml"))


def detect_face(bgr: np.ndarray, upsample: int = 0):
    """The largest face as a dlib rectangle: dlib's detector first, then OpenCV's cascade; None if none."""
    import cv2
    import dlib

    detector, _ = _dlib_models()
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    faces = list(detector(rgb, upsample))
    if faces:
        return max(faces, key=lambda r: r.width() * r.height())
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    boxes = _cascade().detectMultiScale(grey, scaleFactor=1.1, minNeighbors=4, minSize=(40, 40))
    if len(boxes):
        x, y, w, h = max(boxes, key=lambda b: b[2] * b[3])
        # The cascade's boxes sit higher and larger than dlib's; shrink towards dlib's convention.
        return dlib.rectangle(int(x + 0.1 * w), int(y + 0.2 * h), int(x + 0.9 * w), int(y + h))
    return None


def landmarks68(bgr: np.ndarray, face=None) -> np.ndarray | None:
    """dlib's 68 landmarks (68, 2) of the largest face, or None where no face is found."""
    _, predictor = _dlib_models()
    face = face if face is not None else detect_face(bgr)
    if face is None:
        return None
    shape = predictor(np.ascontiguousarray(bgr[:, :, ::-1]), face)
    return np.array([[p.x, p.y] for p in shape.parts()], dtype=np.float64)


def to34(points68: np.ndarray) -> np.ndarray:
    """Map dlib's 68 points to the 34 of vsynth (conf/landmarks.txt)."""
    return np.asarray(points68)[list(DLIB_INDICES)]


def inter_ocular(points68: np.ndarray) -> float:
    """Distance between the eye centres (means of points 36-41 and 42-47)."""
    p = np.asarray(points68)
    return float(np.linalg.norm(p[36:42].mean(0) - p[42:48].mean(0)))
