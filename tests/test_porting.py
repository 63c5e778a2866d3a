"""A port as a user makes one: a corpus in the generic layout (synthetic faces at 30 fps with
TextGrid alignments) in a recipe dir of its own (utils/new_recipe.sh) through stages 0-6; a .pts
override that rebuilds the model; a second speaker beside it that collides with nothing."""

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, link_recipe, run

from vsynth.data.ctm import read_ctm
from vsynth.landmarks import read_pts, write_pts
from vsynth.utils.fileio import read_dict, read_table

PY = str(ROOT / ".venv/bin/python")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _tree(d: Path) -> dict[str, str]:
    """Every file under ``d`` by its hash (the run lock, which names the last run's process, left out)."""
    files = [p for p in sorted(d.rglob("*")) if p.is_file() and not p.is_symlink() and p.name != ".lock"]
    return {str(p.relative_to(d)): _sha(p) for p in files}


def _overrides(shipped: Path, dest: Path, speaker: str) -> None:
    """The synthetic corpus' own landmarks as the speaker's overrides (<speaker>-<id>_<frame>.pts)."""
    dest.mkdir(parents=True)
    for p in shipped.glob("*.pts"):
        shutil.copyfile(p, dest / p.name.replace("synth-", f"{speaker}-", 1))


def test_generic_corpus_30fps_textgrid_stages_0_7_override_and_two_speakers(tmp_path):
    env = {"GRID": "", "GRID_MIRROR": str(tmp_path / "no-mirror"), "GRID_DOWNLOAD": "false"}
    env["SYNTHETIC_CACHE"] = str(tmp_path / "cache")
    # The synthetic corpus at 30 fps, written out in the generic layout with TextGrids.
    maker = link_recipe(tmp_path / "maker")
    conf = tmp_path / "synthetic30.yaml"
    conf.write_text(f"base: {ROOT}/conf/synthetic.yaml\nframe_rate: 30\n")
    run(
        ["./run.sh", "--corpus", "synthetic", "--stop-stage", "0", "--nj", "2", "--synthetic-num-utts", "10",
         "--synthetic-conf", str(conf)],
        maker,
        env=env,
    )
    corpus = tmp_path / "my corpus"  # a path with a space (issue 46): in video.scp, wav.scp, corpus.json
    for x in ("train", "dev", "test"):
        run([PY, "-m", "vsynth.bin.export_generic", "--textgrid", f"data/{x}", str(corpus)], maker)
    assert len(list(corpus.glob("*.TextGrid"))) == len(list(corpus.glob("*.txt"))) == 10
    shipped = Path((maker / "data/local/synthetic/corpus_root").read_text().strip()) / "pts"

    # A recipe dir of its own; the speaker's landmarks in its conf/landmarks, the default overrides.
    anna = tmp_path / "anna"
    run([str(ROOT / "utils/new_recipe.sh"), str(anna)], ROOT)
    _overrides(shipped, anna / "conf/landmarks", "anna")
    tiny = ["--aam-conf", str(ROOT / "tests/data/aam_tiny.yaml"), "--dv-conf", str(ROOT / "tests/data/dv_tiny.yaml"),
            "--dvpred-conf", str(ROOT / "tests/data/dvpred_tiny.yaml")]
    args = ["--nj", "2", "--corpus-dir", str(corpus), "--speaker", "anna", *tiny]
    proc = run(["./run.sh", "--stop-stage", "7", *args], anna, env=env)
    assert "corpus: generic" in proc.stdout and "ships phone timings" in proc.stdout, proc.stdout[-3000:]
    info = json.loads((anna / "data/corpus.json").read_text())
    assert info["corpus"] == "generic" and info["speaker"] == "anna" and info["video"]["frame_rate"] == 30
    assert info["phone_timings"] == "shipped with the corpus" and info["root"] == str(corpus)
    assert "30 fps" in proc.stdout and "split: test: 0.1 of the utterances, seed 0" in proc.stdout
    # The TextGrids' phones are the corpus' phone timings, under the new speaker's ids.
    truth = {}
    for x in ("train", "dev", "test"):
        truth.update(read_ctm(maker / "data" / x / "phones.ctm"))
    for x in ("train", "dev", "test"):
        for utt, segs in read_ctm(anna / "data" / x / "phones.ctm").items():
            ref = truth[utt.replace("anna-", "synth-", 1)]
            assert [s.symbol for s in segs] == [s.symbol for s in ref]
            assert max(abs(a.start - b.start) for a, b in zip(segs, ref)) < 0.002
    # 30 fps video, 100 fps AAM streams.
    frames = dict(read_table(anna / "data/test/utt2num_frames"))
    for utt, path in read_dict(anna / "data/test/video.scp").items():
        from vsynth.media import probe_video

        n = probe_video(path).num_frames
        assert abs(int(frames[utt]) - n * 100 / 30) <= 4, (utt, frames[utt], n)
    assert (anna / "dump/train/outputs.scp").is_file() and (anna / "dump/test/ids.scp").is_file()
    # Every report names the corpus, the speaker and the protocol.
    for report in ("exp/dv/report.md", "exp/aam/report/test/RESULTS.md"):
        lines = (anna / report).read_text().splitlines()
        assert lines[2].startswith("Corpus: a corpus in the generic layout (local/generic), speaker anna"), lines[:3]
        assert "30 fps" in lines[2] and "split: test: 0.1 of the utterances, seed 0" in lines[2]
    train = set(read_dict(anna / "data/train/utt2spk"))
    n = sum(p.name.rsplit("_", 1)[0] in train for p in (anna / "conf/landmarks").glob("*.pts"))
    assert n == 3 * len(train) and f"overrides: applied {n}," in proc.stdout
    assert f"annotated {n}, selected 0" in proc.stdout
    assert (anna / "exp/aam/review/landmarks.png").stat().st_size > 10000
    assert (anna / "exp/aam/review/disagreements.txt").read_text().startswith("# Frames where the AAM")
    model = anna / "exp/aam/model/aam.npz"
    first = _sha(model)

    # An override rebuilds the model.
    fix = sorted((anna / "conf/landmarks").glob("*.pts"))[0]
    pts = read_pts(fix)
    pts[0:12] += [0.0, 3.0]  # the outer lip 3 px lower
    write_pts(fix, pts)
    rerun = ["./run.sh", "--stage", "2", "--stop-stage", "2", "--nj", "2", *tiny]  # the dir knows its corpus now
    again = run(rerun, anna, env=env)
    assert "redoing" in again.stdout and f"overrides: applied {n}," in again.stdout, again.stdout[-2000:]
    assert _sha(model) != first

    # A second speaker in its own recipe dir: nothing of the first one changes.
    before = {d: _tree(anna / d) for d in ("data", "exp", "dump")}
    bob = tmp_path / "bob"
    run([str(ROOT / "utils/new_recipe.sh"), str(bob)], ROOT)
    _overrides(shipped, bob / "conf/landmarks", "bob")
    run(["./run.sh", "--stop-stage", "1", *args[:4], "--speaker", "bob", *tiny], bob, env=env)
    assert all(u.startswith("bob-") for u in read_dict(bob / "data/train/utt2spk"))
    assert (bob / "data/train/phones.ctm").is_file() and (bob / "data/corpus.json").is_file()
    assert {d: _tree(anna / d) for d in ("data", "exp", "dump")} == before
    # And the first recipe dir refuses the second speaker rather than mixing the two.
    mixed = run(["./run.sh", "--stop-stage", "0", *args[:4], "--speaker", "bob"], anna, env=env, check=False)
    assert mixed.returncode != 0 and "data/ holds speaker anna" in mixed.stderr
    assert {d: _tree(anna / d) for d in ("data", "exp", "dump")} == before
    assert np.load(anna / "dump/stats.npz")["outputs_mean"].shape == (30,)


def test_overrides_replace_add_and_give_back_landmarks(tmp_path):
    """The override bookkeeping alone: an override replaces a landmark file (kept aside) or adds a
    frame; once it is gone the replaced file comes back and the added frame goes; 68 iBUG points
    become vsynth's 34; a file of another size is refused, naming it."""
    from vsynth.aam.detect import to34
    from vsynth.aam.review import apply_overrides, sources
    from vsynth.landmarks import PtsError

    lm, ov = tmp_path / "landmarks", tmp_path / "overrides"
    lm.mkdir()
    ov.mkdir()
    dlib = np.arange(68, dtype=float).reshape(34, 2)
    write_pts(lm / "u1_0005.pts", dlib)
    mine = np.arange(136, dtype=float).reshape(68, 2) + 0.5
    write_pts(ov / "u1_0005.pts", mine)  # replaces dlib's, given as 68 iBUG points
    write_pts(ov / "u2_0010.pts", dlib + 1)  # adds a frame
    write_pts(ov / "test-u9_0001.pts", dlib)  # not a training utterance
    counts = apply_overrides(ov, lm, {"u1", "u2"})
    assert counts == {"applied": 2, "restored": 0, "removed": 0, "ignored": 1}
    assert np.allclose(read_pts(lm / "u1_0005.pts"), to34(mine)) and (lm / "u2_0010.pts").is_file()
    assert sources(lm) == {"u1_0005.pts": "override", "u2_0010.pts": "override"}
    assert apply_overrides(ov, lm, {"u1", "u2"})["applied"] == 2  # again: the same state
    (ov / "u1_0005.pts").unlink()
    (ov / "u2_0010.pts").unlink()
    assert apply_overrides(ov, lm, {"u1", "u2"}) == {"applied": 0, "restored": 1, "removed": 1, "ignored": 1}
    assert np.allclose(read_pts(lm / "u1_0005.pts"), dlib) and not (lm / "u2_0010.pts").exists()
    assert sources(lm) == {"u1_0005.pts": "dlib"}
    write_pts(ov / "u1_0007.pts", dlib[:20])
    with pytest.raises(PtsError, match="u1_0007.pts: expected 68 iBUG points or vsynth's 34 .*got 20"):
        apply_overrides(ov, lm, {"u1"})
