"""Shared fixtures: the repository root, the GRID corpus (skipped where absent), media makers and
a scratch recipe directory that links to the project's scripts."""

from __future__ import annotations

import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# The longest test files, run first: tests/run.sh spreads the files over two processes
# (pytest-xdist, --dist loadfile), each file's tests in one of them, in this order, so that the
# two longest start at once instead of one of them last. The rest keep their order.
FIRST = ["test_recipe.py", "test_reliability.py", "test_porting.py", "test_viewing.py", "test_ddp.py",
         "test_acoustic.py", "test_abtest.py", "test_aam.py", "test_asr.py"]


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(FIRST)))


def grid_root() -> Path | None:
    """GRID s1 as the recipe finds it: $GRID, else the mirror db.sh names."""
    for candidate in (
        os.environ.get("GRID"),
        os.environ.get("GRID_MIRROR"),
        ROOT / "downloads" / "grid",
        ROOT.parent / "shared" / "corpora" / "grid_s1",
    ):
        if candidate and (Path(candidate) / "video").is_dir() and (Path(candidate) / "align").is_dir():
            return Path(candidate).resolve()
    return None


@pytest.fixture(scope="session")
def grid() -> Path:
    root = grid_root()
    if root is None:
        pytest.skip("GRID s1 corpus not found ($GRID, $GRID_MIRROR, downloads/grid or ../shared/corpora/grid_s1)")
    return root


def synthetic_renders(num: int, seed: int = 11) -> list:
    """``num`` sentences of the synthetic corpus' lexicon rendered by its renderer (its own face, exact
    landmarks): [(utterance, rendered)], each utterance with its phone timings, each rendering with
    its frames and landmarks."""
    import random

    from vsynth.synthetic.corpus import load_config, render_frames
    from vsynth.synthetic.text import Lexicon, assign_durations, make_sentences

    config = load_config(num_utts=num, seed=seed)
    rng = random.Random(seed + 1)
    out = []
    for i, u in enumerate(make_sentences(num, seed=seed, lexicon=Lexicon())):
        assign_durations(u, rng)
        out.append((u, render_frames(u.phones, config, index=i)))
    return out


def make_video(path: Path, seconds: float = 1.0, fps: int = 25, with_audio: bool = True, seed: int = 0) -> Path:
    """A small H.264 mp4 with moving noise and (optionally) a 44.1 kHz AAC tone."""
    import av

    rng = np.random.default_rng(seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w", format="mp4") as c:
        v = c.add_stream("libx264", rate=fps)
        v.width, v.height, v.pix_fmt = 96, 64, "yuv420p"
        a = None
        if with_audio:
            a = c.add_stream("aac", rate=44100)
            a.layout = "mono"
        n = int(seconds * fps)
        for k in range(n):
            img = rng.integers(0, 255, (64, 96, 3), dtype=np.uint8)
            frame = av.VideoFrame.from_ndarray(img, format="bgr24")
            frame.pts = k
            for p in v.encode(frame):
                c.mux(p)
        for p in v.encode():
            c.mux(p)
        if a is not None:
            t = np.arange(int(seconds * 44100)) / 44100
            samples = (0.2 * np.sin(2 * np.pi * 220 * t)).astype(np.float32)
            for i in range(0, len(samples), 1024):
                chunk = samples[i : i + 1024]
                af = av.AudioFrame.from_ndarray(chunk[None, :], format="fltp", layout="mono")
                af.sample_rate = 44100
                af.pts = i
                af.time_base = Fraction(1, 44100)
                for p in a.encode(af):
                    c.mux(p)
            for p in a.encode():
                c.mux(p)
    return path


@pytest.fixture
def recipe(tmp_path: Path) -> Path:
    """A recipe directory (like a Kaldi egs dir) whose scripts link to the project's."""
    return link_recipe(tmp_path / "recipe")


def link_recipe(d: Path) -> Path:
    d.mkdir(parents=True)
    for name in (
        "run.sh",
        "path.sh",
        "cmd.sh",
        "db.sh",
        "utils",
        "steps",
        "local",
        "conf",
        ".venv",
        "requirements.txt",
        "pyproject.toml",
        "src",
    ):
        if (ROOT / name).exists():
            os.symlink(ROOT / name, d / name)
    return d


def run(cmd, cwd: Path, check: bool = True, env: dict | None = None, timeout: int = 900) -> subprocess.CompletedProcess:
    """Run a command (list or shell string) and return it; on an unexpected status show its output."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    full_env.setdefault("PYTHONUNBUFFERED", "1")
    bin_dir = str(Path(sys.executable).parent)
    full_env["PATH"] = bin_dir + os.pathsep + full_env.get("PATH", "")
    proc = subprocess.run(
        cmd,
        cwd=cwd,
        shell=isinstance(cmd, str),
        capture_output=True,
        text=True,
        env=full_env,
        timeout=timeout,
        executable="/bin/bash" if isinstance(cmd, str) else None,
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"{cmd} failed ({proc.returncode}):\nSTDOUT:\n{proc.stdout}\nSTDERR:\n{proc.stderr}")
    return proc
