"""Reading a file that ``torch.save`` wrote, without torch: tensors come back as numpy arrays.

Synthesis only runs trained networks forwards (:mod:`vsynth.dnn.infer`), and ``import torch`` costs
1.7-1.9 s of every tool's start on this machine's cores, more than the forward passes of a whole
test set. torch's format is a zip archive: ``<name>/data.pkl``, a pickle whose tensors are
``torch._utils._rebuild_tensor_v2`` calls on storages kept as persistent ids ("storage", type, key,
location, numel), the bytes of storage ``key`` in ``<name>/data/<key>`` (little-endian here).
This unpickler rebuilds those as numpy arrays and admits no other global than the few that vsynth's
files hold (dicts, numpy arrays and scalars); anything else is a ValueError naming the file.
"""

from __future__ import annotations

import os
import pickle
import zipfile

import numpy as np

_STORAGES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "LongStorage": np.int64, "IntStorage": np.int32, "ShortStorage": np.int16,
    "CharStorage": np.int8, "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}
_ALLOWED = {
    ("collections", "OrderedDict"), ("builtins", "set"), ("builtins", "frozenset"), ("_codecs", "encode"),
    ("numpy", "dtype"), ("numpy", "ndarray"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
}


class _Storage:
    def __init__(self, data: np.ndarray):
        self.data = data


def _rebuild_tensor(storage: _Storage, offset: int, size, stride, *_ignored) -> np.ndarray:
    data = storage.data
    if not size:
        return data[offset].copy()
    item = data.itemsize
    return np.lib.stride_tricks.as_strided(data[offset:], tuple(size), tuple(s * item for s in stride)).copy()


class _Unpickler(pickle.Unpickler):
    def __init__(self, file, archive: zipfile.ZipFile, prefix: str, path: str):
        super().__init__(file)
        self._archive, self._prefix, self._path = archive, prefix, path

    def find_class(self, module: str, name: str):
        if module == "torch._utils" and name == "_rebuild_tensor_v2":
            return _rebuild_tensor
        if module == "torch" and name in _STORAGES:
            return _STORAGES[name]
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise ValueError(f"{self._path}: holds a {module}.{name}, which vsynth's torch-free reader does not read")

    def persistent_load(self, pid):
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise ValueError(f"{self._path}: an unknown persistent id {pid!r}")
        _, dtype, key, _location, numel = pid
        raw = self._archive.read(f"{self._prefix}/data/{key}")
        data = np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder("<"))
        if len(data) != numel:
            raise ValueError(f"{self._path}: storage {key} holds {len(data)} values, its record says {numel}")
        return _Storage(data)


def load(path: str | os.PathLike):
    """The object ``torch.save`` wrote to ``path``, every tensor a numpy array (a copy). A file that
    is not such an archive, or holds objects other than vsynth's, is a ValueError naming it."""
    path = str(path)
    try:
        with zipfile.ZipFile(path) as archive:
            pkl = [n for n in archive.namelist() if n.endswith("/data.pkl")]
            if len(pkl) != 1:
                raise ValueError(f"{path}: not a torch archive (no data.pkl)")
            prefix = pkl[0][: -len("/data.pkl")]
            if f"{prefix}/byteorder" in archive.namelist() and archive.read(f"{prefix}/byteorder") != b"little":
                raise ValueError(f"{path}: big-endian tensors, which this reader does not read")
            with archive.open(pkl[0]) as f:
                return _Unpickler(f, archive, prefix, path).load()
    except FileNotFoundError:
        raise
    except (zipfile.BadZipFile, pickle.UnpicklingError, EOFError, KeyError, OSError) as e:
        raise ValueError(f"{path}: not a readable model file ({type(e).__name__}: {e})") from None
