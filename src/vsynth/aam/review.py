"""Stage 2's landmark review: hand-made overrides of training landmarks, a contact sheet of the
annotated frames, and the frames where dlib and the fitted AAM disagree.

The review loop (docs/porting.md, steps 4-5):

1. stage 2 writes ``<exp>/review/landmarks.png`` (every annotated training frame with its 34 points,
   named ``<utt>_<frame>``) and ``<exp>/review/disagreements.{txt,png}`` (frames where the AAM fitted
   from dlib's points ends more than a threshold away from them, with both point sets drawn);
2. the user corrects or adds frames as iBUG ``.pts`` files (68 iBUG points, or vsynth's 34) named
   ``<utt>_<frame>.pts`` in a folder of their own (starting points: ``<exp>/landmarks/*.pts`` and
   ``<exp>/review/pts/*.pts``);
3. ``./run.sh --stage 2 --landmark-overrides <folder>`` applies them and rebuilds the model; stages
   3 on redo because the model changed. Removing an override restores the landmarks it replaced.
"""

from __future__ import annotations

import json
import os
import random
from pathlib import Path

import cv2
import numpy as np

from vsynth.aam.bootstrap import PTS_NAME, annotations_by_utt, existing_annotations, pts_path
from vsynth.aam.detect import inter_ocular, landmarks68, to34
from vsynth.landmarks import JAW, LIPS, NOSTRILS, NUM_POINTS, PtsError, read_pts, write_pts
from vsynth.media import read_video, tile_grid, write_png
from vsynth.utils.fileio import atomic_write

APPLIED = "overrides.txt"  # in the landmarks dir: the overrides applied by the last build
REPLACED = "replaced"  # in the landmarks dir: the landmarks the overrides replaced, to restore them
COLOURS = {"lips": (60, 60, 255), "jaw": (60, 220, 60), "nostrils": (255, 160, 40)}  # BGR
DLIB_COLOURS = {g: (60, 220, 60) for g in COLOURS}  # green: dlib's points in the disagreement sheet
AAM_COLOURS = {g: (60, 60, 255) for g in COLOURS}  # red: the fitted AAM's
SOURCE_COLOURS = {"override": (0, 215, 255), "shipped": (255, 255, 255), "dlib": (150, 150, 150)}


def read_override(path: Path) -> np.ndarray:
    """An override's 34 points: an iBUG file of 68 points is mapped to vsynth's 34."""
    pts = read_pts(path)
    if len(pts) == 68:
        pts = to34(pts)
    if len(pts) != NUM_POINTS or not np.isfinite(pts).all():
        raise PtsError(f"{path}: expected 68 iBUG points or vsynth's {NUM_POINTS} (conf/landmarks.txt), got {len(pts)}")
    return pts


def apply_overrides(override_dir: str | os.PathLike | None, landmark_dir: str | os.PathLike, utts: set[str]) -> dict:
    """Make ``landmark_dir`` hold the overrides of ``override_dir`` (training utterances only) in
    place of the landmarks they replace, which are kept aside and restored once their override
    is gone. Returns counts: applied, restored, removed (added frames whose override is gone),
    ignored (overrides of utterances not in training)."""
    landmark_dir = Path(landmark_dir)
    landmark_dir.mkdir(parents=True, exist_ok=True)
    replaced = landmark_dir / REPLACED
    record = landmark_dir / APPLIED
    previous = set(record.read_text(encoding="utf-8").split()) if record.is_file() else set()
    current: dict[str, Path] = {}
    ignored = 0
    if override_dir:
        override_dir = Path(override_dir)
        if not override_dir.is_dir():
            raise FileNotFoundError(f"{override_dir}: the landmark overrides directory does not exist")
        for p in sorted(override_dir.iterdir()):
            m = PTS_NAME.match(p.name)
            if not m:
                continue
            if m.group("utt") in utts:
                current[p.name] = p
            else:
                ignored += 1
    counts = {"applied": 0, "restored": 0, "removed": 0, "ignored": ignored}
    for name in sorted(previous - set(current)):
        dst = landmark_dir / name
        if (replaced / name).exists() or (replaced / name).is_symlink():
            os.replace(replaced / name, dst)
            counts["restored"] += 1
        elif dst.exists():
            dst.unlink()
            counts["removed"] += 1
    for name, src in current.items():
        pts = read_override(src)
        dst = landmark_dir / name
        if name not in previous and (dst.exists() or dst.is_symlink()):
            replaced.mkdir(exist_ok=True)
            os.replace(dst, replaced / name)
        elif dst.is_symlink():
            dst.unlink()
        write_pts(dst, pts)
        counts["applied"] += 1

    with atomic_write(record) as f:
        f.writelines(f"{name}\n" for name in sorted(current))
    return counts


def sources(landmark_dir: Path) -> dict[str, str]:
    """Where each annotation of ``landmark_dir`` came from: override, shipped (a link to the
    corpus' own) or dlib (the bootstrap)."""
    record = landmark_dir / APPLIED
    overrides = set(record.read_text(encoding="utf-8").split()) if record.is_file() else set()
    out = {}
    for p in landmark_dir.iterdir():
        if PTS_NAME.match(p.name):
            out[p.name] = "override" if p.name in overrides else "shipped" if p.is_symlink() else "dlib"
    return out


def draw_points(image: np.ndarray, pts: np.ndarray, scale: float = 1.0, colours=None, radius: int = 2) -> None:
    colours = colours or COLOURS
    for group, part in (("lips", LIPS), ("jaw", JAW), ("nostrils", NOSTRILS)):
        for x, y in pts[part] * scale:
            cv2.circle(image, (int(round(x)), int(round(y))), radius, colours[group], -1, cv2.LINE_AA)


def tile(frame: np.ndarray, point_sets: list[tuple[np.ndarray, dict | None]], title: str, border, size=(200, 160)):
    """A crop around the points (all sets), scaled to ``size``, with the points drawn and a title."""
    allpts = np.vstack([p for p, _ in point_sets])
    lo, hi = allpts.min(0), allpts.max(0)
    c, half = (lo + hi) / 2, np.maximum((hi - lo) / 2 * 1.35, 20)
    aspect = size[0] / size[1]
    half = np.array([max(half[0], half[1] * aspect), max(half[1], half[0] / aspect)])
    x0, y0 = (c - half).astype(int)
    x1, y1 = (c + half).astype(int)
    h, w = frame.shape[:2]
    padded = cv2.copyMakeBorder(frame, max(0, -y0), max(0, y1 - h), max(0, -x0), max(0, x1 - w), cv2.BORDER_CONSTANT)
    ox, oy = max(0, -x0), max(0, -y0)
    crop = padded[y0 + oy : y1 + oy, x0 + ox : x1 + ox]
    scale = size[0] / crop.shape[1]
    out = cv2.resize(crop, size, interpolation=cv2.INTER_AREA)
    for pts, colours in point_sets:
        draw_points(out, (pts - [x0, y0]), scale, colours)
    cv2.rectangle(out, (0, 0), (size[0] - 1, size[1] - 1), border, 2)
    cv2.rectangle(out, (0, 0), (size[0], 16), (0, 0, 0), -1)
    cv2.putText(out, title, (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def contact_sheet(videos: dict[str, str], landmark_dir: str | os.PathLike, png: str | os.PathLike, columns: int = 8):
    """Every annotated training frame with its 34 points, titled ``<utt>_<frame> (source)`` and
    framed by source (yellow: override, white: shipped, grey: dlib). Returns the number of tiles."""

    landmark_dir = Path(landmark_dir)
    where = sources(landmark_dir)
    tiles = []
    for utt, ks in annotations_by_utt(landmark_dir, set(videos)).items():
        decoded = read_video(videos[utt])
        for k in ks:
            path = pts_path(landmark_dir, utt, k)
            if k >= len(decoded):
                continue
            src = where.get(path.name, "dlib")
            tiles.append(tile(decoded[k], [(read_pts(path), None)], f"{path.stem} ({src})", SOURCE_COLOURS[src]))
    if tiles:
        write_png(png, tile_grid(tiles, min(columns, len(tiles))))
    return len(tiles)


def disagreements(
    model,
    fitter,
    videos: dict[str, str],
    landmark_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    threshold: float = 0.05,
    extra_videos: int = 20,
    extra_step: int = 25,
    seed: int = 0,
) -> dict:
    """Fit the AAM, from dlib's points, to every annotated training frame and to every
    ``extra_step``-th frame of ``extra_videos`` other training videos; list the frames where the
    fit ends more than ``threshold`` (a share of dlib's inter-ocular distance, mean over the 34
    points) from dlib's points. Writes ``<out>/disagreements.{txt,png,json}`` and, for each listed
    frame, ``<out>/pts/<utt>_<frame>.{dlib,aam}.pts`` as starting points of an override."""

    landmark_dir, out = Path(landmark_dir), Path(out_dir)
    where = sources(landmark_dir)
    annotated = existing_annotations(landmark_dir, set(videos))
    wanted: dict[str, set[int]] = {}
    for utt, k in annotated:
        wanted.setdefault(utt, set()).add(k)
    others = sorted(set(videos) - set(wanted))
    for utt in sorted(random.Random(seed).sample(others, min(extra_videos, len(others)))):
        wanted.setdefault(utt, set())
        wanted[utt] |= {-1}  # every extra_step-th frame, once the length is known
    rows, flagged_tiles = [], []
    (out / "pts").mkdir(parents=True, exist_ok=True)
    for old in (out / "pts").glob("*.pts"):
        old.unlink()
    for utt in sorted(wanted):
        decoded = read_video(videos[utt])
        ks = sorted(k for k in wanted[utt] if 0 <= k < len(decoded))
        if -1 in wanted[utt]:
            ks = sorted(set(ks) | set(range(extra_step // 2, len(decoded), extra_step)))
        for k in ks:
            pts68 = landmarks68(decoded[k])
            if pts68 is None:
                continue
            dlib34 = to34(pts68)
            grey = cv2.cvtColor(decoded[k], cv2.COLOR_BGR2GRAY)
            fit = fitter.fit(grey, dlib34)
            iod = inter_ocular(pts68)
            err = float(np.linalg.norm(fit.shape - dlib34, axis=1).mean() / iod) if np.isfinite(fit.error) else 1.0
            name = pts_path(landmark_dir, utt, k).name
            src = where.get(name, "unannotated")
            rows.append({"utt": utt, "frame": k, "error_iod": err, "fit_error": float(fit.error), "source": src})
            if err > threshold:
                stem = Path(name).stem
                write_pts(out / "pts" / f"{stem}.dlib.pts", dlib34)
                write_pts(out / "pts" / f"{stem}.aam.pts", fit.shape)
                flagged_tiles.append(
                    (
                        err,
                        tile(
                            decoded[k],
                            [(dlib34, DLIB_COLOURS), (fit.shape, AAM_COLOURS)],
                            f"{stem} {100 * err:.1f}% ({src})",
                            SOURCE_COLOURS.get(src, (150, 150, 150)),
                        ),
                    )
                )
    rows.sort(key=lambda r: -r["error_iod"])
    flagged = [r for r in rows if r["error_iod"] > threshold]
    with atomic_write(out / "disagreements.txt") as f:
        f.write(
            f"# Frames where the AAM fitted from dlib's points ends more than {100 * threshold:g}% of the "
            "inter-ocular\n# distance from them (mean over the 34 points): "
            f"{len(flagged)} of {len(rows)} frames checked.\n"
            "# Check each on disagreements.png (green: dlib, red: the AAM); override a wrong one with\n"
            "# <utt>_<frame>.pts in your overrides folder (pts/ has both point sets to start from).\n"
            "# utt frame error_%iod source\n"
        )
        f.writelines(f"{r['utt']} {r['frame']} {100 * r['error_iod']:.2f} {r['source']}\n" for r in flagged)
    summary = {
        "threshold_iod": threshold,
        "frames": len(rows),
        "flagged": len(flagged),
        "annotated_frames": sum(r["source"] != "unannotated" for r in rows),
        "median_error_iod": float(np.median([r["error_iod"] for r in rows])) if rows else None,
        "rows": rows,
    }
    with atomic_write(out / "disagreements.json") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")
    png = out / "disagreements.png"
    if flagged_tiles:
        flagged_tiles.sort(key=lambda t: -t[0])
        write_png(png, tile_grid([t for _, t in flagged_tiles[:48]], min(8, len(flagged_tiles))))
    elif png.exists():
        png.unlink()
    return summary
