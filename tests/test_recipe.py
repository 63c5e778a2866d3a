"""The recipe as a user runs it: help, shellcheck, and stage windows on the synthetic corpus."""

import atexit
import os
import re
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
import yaml
from conftest import ROOT, run

from vsynth.data.datadir import validate_data_dir
from vsynth.utils.fileio import read_table


def shell_scripts() -> list[Path]:
    files = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "*.sh", ".ci/run"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return [ROOT / f for f in files if (ROOT / f).is_file()]


def test_shellcheck_every_shell_script():
    scripts = shell_scripts()
    assert len(scripts) >= 15
    shellcheck = shutil.which("shellcheck") or str(ROOT / ".venv/bin/shellcheck")
    proc = subprocess.run([shellcheck, "-x", *map(str, scripts)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_help_lists_every_stage():
    proc = run(["./run.sh", "--help"], ROOT)
    lines = proc.stderr.splitlines()
    table = [line.split()[0] for line in lines[lines.index(next(x for x in lines if x.startswith("Stages"))) + 1 :]]
    assert [n for n in table if n.isdigit()] == [str(n) for n in range(16)]  # numbered in the order they run
    assert "--stop-stage <n>" in proc.stderr and "(100)" in proc.stderr
    cores = run(["nproc"], ROOT).stdout.strip()  # as run.sh sees them (nproc heeds OMP_NUM_THREADS, which
    assert f"parallel jobs ({cores}: the cores)" in proc.stderr  # importing vsynth.api sets in a test's process)


RATE = 50.0  # the modelling rate of test_synthetic_recipe_stages (tests/data/aam_tiny_50fps.yaml)

# One synthetic corpus per setting for this module's recipe tests, which only read it: each
# generation takes about 10 s. (The reliability tests, which change corpus files, keep their own.)
SYNTHETIC_CACHE = Path(tempfile.mkdtemp(prefix="vsynth-test-synthetic-"))
atexit.register(shutil.rmtree, SYNTHETIC_CACHE, True)
# The tiny configs of the synthetic build, copied to a folder with a space (issue 46: paths with spaces
# in every option), each base made absolute; "dnn tiny.yaml" bases on the file beside it.
CONFS = Path(tempfile.mkdtemp(prefix="vsynth-test-confs-")) / "my confs"
atexit.register(shutil.rmtree, CONFS.parent, True)


def _conf(name: str) -> str:
    if not CONFS.is_dir():
        CONFS.mkdir()
        for f in sorted((ROOT / "tests/data").glob("*.yaml")):
            text = re.sub(r"^base: (?!/)(.*)$", lambda m: f"base: {(f.parent / m.group(1)).resolve()}",
                          f.read_text(), flags=re.M)
            (CONFS / f.name).write_text(text)
        (CONFS / "dnn tiny.yaml").write_text("base: dnn_tiny.yaml\n")
    return str(CONFS / name)


def _no_grid(recipe: Path) -> dict:
    """The environment of a recipe dir where GRID can neither be found nor fetched."""
    return {
        "GRID": "",  # unset: the default downloads/grid, absent in a fresh recipe dir
        "GRID_DOWNLOAD": "false",  # and not fetched (this machine is offline: no 3 s attempt per run)
        "GRID_MIRROR": str(recipe / "no-mirror"),
        "SYNTHETIC_CACHE": str(SYNTHETIC_CACHE),
    }


def test_synthetic_recipe_stages_0_1_and_rerun(recipe):
    env = _no_grid(recipe)
    proc = run(["./run.sh", "--stop-stage", "1", "--nj", "2", "--synthetic-num-utts", "12"], recipe, env=env)
    assert "falling back to the embedded synthetic corpus" in proc.stderr
    assert "corpus: synthetic" in proc.stdout.splitlines()[1]
    assert "ships phone timings" in proc.stdout and "Successfully finished" in proc.stdout
    counts = {x: len(read_table(recipe / "data" / x / "utt2spk")) for x in ("train", "dev", "test")}
    assert sum(counts.values()) == 12 and all(counts.values())
    for x in counts:
        assert validate_data_dir(recipe / "data" / x).ok
        assert (recipe / "data" / x / "phones.ctm").is_file() and not (recipe / "data" / x / "wav.scp").exists()
    corpus = Path((recipe / "data/local/synthetic/corpus_root").read_text().strip())
    assert corpus.parent == SYNTHETIC_CACHE and (corpus / "preview.png").stat().st_size > 10000
    again = run(["./run.sh", "--stop-stage", "1", "--nj", "2", "--synthetic-num-utts", "12"], recipe, env=env)
    assert "already generated" in again.stdout and "nothing to do" in again.stdout
    # Asking for GRID while data/ holds the synthetic corpus stops, saying why.
    other = run(["./run.sh", "--stop-stage", "0", "--corpus", "grid"], recipe, env=env, check=False)
    assert other.returncode != 0 and "data/ holds the synthetic corpus" in other.stderr
    assert not (recipe / "data/test/wav.scp").exists()  # nothing of GRID was written over it


def _aam_stages(recipe: Path, env: dict, conf: str, corpus_args: list[str], rate: float) -> None:
    """Stages 0-3 on the synthetic corpus: the AAM is built from the corpus' own .pts files; the
    streams are at the AAM config's modelling ``rate``."""
    import kaldiio
    import numpy as np

    proc = run(["./run.sh", "--stop-stage", "3", "--nj", "2", *corpus_args, "--aam-conf", conf], recipe, env=env)
    assert f"Stage 3: AAM tracking at {rate:g} fps" in proc.stdout
    num_train = len(read_table(recipe / "data/train/utt2spk"))
    shipped = 3 * num_train  # three .pts per training utterance
    assert f"annotated {shipped}, selected 0, landmarked 0" in proc.stdout
    assert len(list((recipe / "exp/aam/landmarks").glob("*.pts"))) == shipped
    for x in ("train", "dev", "test"):
        d = recipe / "data" / x
        assert validate_data_dir(d).ok
        assert float((d / "frame_rate").read_text()) == rate
        feats = dict(kaldiio.load_scp(str(d / "feats.scp")))
        frames = dict(read_table(d / "utt2num_frames"))
        for utt, mat in feats.items():
            assert mat.shape == (int(frames[utt]), 10) and np.isfinite(mat).all()
    # The tracked landmarks follow the corpus' ground truth.
    corpus = Path((recipe / "data/local/synthetic/corpus_root").read_text().strip())
    video_rate = float(yaml.safe_load((corpus / "config.yaml").read_text())["frame_rate"])
    lms = dict(kaldiio.load_scp(str(recipe / "exp/aam/track/test/landmarks.scp")))
    for utt, mat in lms.items():
        truth = np.load(corpus / "landmarks" / f"{utt}.npy")
        # The stream's frame nearest each video frame's centre: (k + 0.5) / video_rate.
        nearest = np.floor((np.arange(len(truth)) + 0.5) * rate / video_rate).astype(int)
        nearest = nearest[nearest < len(mat)]
        at_video_frames = mat.reshape(-1, 34, 2)[nearest]
        assert np.linalg.norm(at_video_frames - truth[: len(nearest)], axis=2).mean() < 1.5
    assert (recipe / "exp/aam/report/test/RESULTS.md").is_file()
    again = run(["./run.sh", "--stage", "2", "--stop-stage", "3", "--nj", "2", "--aam-conf", conf], recipe, env=env)
    assert again.stdout.count("nothing to do") == 6  # model, face motion, three track sets, the report
    assert (recipe / "exp/aam/face_motion/face_motion.json").is_file()


def _aam_settings_invalidate_tracks(recipe: Path, env: dict, conf: str) -> None:
    """Other settings invalidate the cached per-utterance tracks (they are kept only to resume a
    killed run), but another modelling rate only resamples them. Last: the test set's track changes."""
    import kaldiio

    key = (recipe / "exp/aam/track/test/cache_key").read_text()
    cached = sorted((recipe / "exp/aam/track/test").glob("job.*/utt/*.npz"))
    before = {p: p.stat().st_mtime_ns for p in cached}
    frames = {u: m.shape[0] for u, m in kaldiio.load_scp(str(recipe / "data/test/feats.scp")).items()}
    faster = recipe / "faster.yaml"
    faster.write_text(f"base: {conf}\nframe_rate: {2 * RATE:g}\n")
    run(f"steps/aam_track.sh --nj 2 --aam-config {faster} data/test exp/aam/model exp/aam/track/test", recipe, env=env)
    assert (recipe / "exp/aam/track/test/cache_key").read_text() == key
    assert {p: p.stat().st_mtime_ns for p in cached} == before  # resampled from the cache, not tracked again
    assert float((recipe / "data/test/frame_rate").read_text()) == 2 * RATE
    again = {u: m.shape[0] for u, m in kaldiio.load_scp(str(recipe / "data/test/feats.scp")).items()}
    assert again.keys() == frames.keys() and all(again[u] == 2 * frames[u] for u in frames)
    other = recipe / "other.yaml"
    other.write_text(f"base: {conf}\ntolerance: 0.1\n")  # a variant of the tiny settings
    track = f"steps/aam_track.sh --nj 2 --aam-config {other} data/test exp/aam/model exp/aam/track/test"
    run(track, recipe, env=env)
    assert (recipe / "exp/aam/track/test/cache_key").read_text() != key
    assert cached and all(p.stat().st_mtime_ns > before[p] for p in cached)


def test_synthetic_recipe_stages(recipe):
    """Stages 0-3 (the AAM), then 4-7: DVs, the DV predictor, labels and feature archives fit
    together; then every model of the table of syntheses (8), its syntheses (9-11), scores and
    videos (12-13), the A/B test (14), the no-video path, and the tools that build on them. One build
    for all: stages 0-3 alone take 40 s.
    The corpus is filmed at 50 fps and every stage models it at 50 fps (the shipped rate is 100,
    which the other recipe tests run): the settings in ms, the windows, DV lengths, the figure's time
    axis and the renderer follow the rate, and no stage assumes 100 fps."""
    import json

    import kaldiio
    import numpy as np

    env = _no_grid(recipe)
    corpus_args = ["--synthetic-num-utts", "12", "--synthetic-conf", _conf("synthetic_50fps.yaml")]
    _aam_stages(recipe, env, _conf("aam_tiny_50fps.yaml"), corpus_args, RATE)
    args = [
        "--nj",
        "2",
        *corpus_args,
        "--aam-conf",
        _conf("aam_tiny_50fps.yaml"),
        "--dv-conf",
        _conf("dv_tiny.yaml"),
        "--dvpred-conf",
        _conf("dvpred_tiny.yaml"),
    ]
    first = run(["./run.sh", "--stop-stage", "7", *args], recipe, env=env)
    assert "| test | predictor |" in first.stdout  # stage 5's report
    for x in ("train", "dev", "test"):
        dv = (recipe / "data" / x / "dv.ctm").read_text().split("\n")
        assert all(line.split()[4].startswith("dv") for line in dv if line)
        labels = dict(read_table(recipe / "exp/labels" / x / "labels.scp"))
        utts = [k for k, _ in read_table(recipe / "data" / x / "utt2spk")]
        assert sorted(labels) == utts
        first_lines = Path(labels[utts[0]]).read_text().splitlines()
        assert "/A:" in first_lines[1] and "-dv" in first_lines[1].split("/A:")[1].split("/B:")[0]
        ids = dict(kaldiio.load_scp(str(recipe / "dump" / x / "ids.scp")))
        feats = dict(kaldiio.load_scp(str(recipe / "data" / x / "feats.scp")))
        if x == "test":  # inputs only, their frames from the labels: synthesis reads no AAM stream
            assert not (recipe / "dump/test/outputs.scp").exists()
            assert all(abs(ids[u].shape[0] - feats[u].shape[0]) <= 5 for u in utts)
            continue
        outs = dict(kaldiio.load_scp(str(recipe / "dump" / x / "outputs.scp")))
        for utt in utts:
            assert ids[utt].shape[0] == outs[utt].shape[0] == feats[utt].shape[0]
            assert outs[utt].shape[1] == 3 * feats[utt].shape[1]
            assert np.allclose(outs[utt][:, :10], feats[utt])
    stats = np.load(recipe / "dump/stats.npz")
    assert stats["outputs_mean"].shape == (30,) and (stats["outputs_std"] > 0).all()
    dims = json.loads((recipe / "exp/features/dims.json").read_text())
    assert dims["D"]["window"] == 8  # 160 ms at 50 fps: K = 17
    assert dims["D"]["dimension"] == 17 * 41 + 41 * 5 + 57 + 5 + 13
    assert dims["DV"]["dimension"] == 17 * 7 + 7 * 5 + 6 + 4 + 9
    assert float((recipe / "exp/dv/frame_rate").read_text()) == RATE
    # Stage 5: the DV predictor, its jackknife over the training set, dev and test predicted.
    for x in ("train", "dev", "test"):
        ctm = (recipe / "exp/dvpred" / x / "dv.ctm").read_text().splitlines()
        assert {line.split()[0] for line in ctm} == {k for k, _ in read_table(recipe / "data" / x / "utt2spk")}
    report = (recipe / "exp/dvpred/report.md").read_text()
    assert "| test | phone baseline |" in report and "jackknife" in report
    again = run(["./run.sh", "--stage", "4", "--stop-stage", "7", *args], recipe, env=env)
    # stage 4; stage 5: 3 phone label sets, the predictor, 2 predicted sets, its report; stage 6: 6 label
    # sets; stage 7: 6 archives and 2 statistics: all up to date
    assert again.stdout.count("nothing to do") == 1 + 7 + 6 + 8, again.stdout
    assert (recipe / "dump_dvpred/train/outputs.scp").is_file() and not (
        recipe / "dump_dvpred/test/outputs.scp"
    ).exists()
    # Stages 8-13 with tiny models: training (oracle and matched networks, the HSMM, the dominance
    # model), synthesis (aligned, from text; no audio here), scores, figure, videos, curves.
    dnn = [
        "--dnn-conf",
        _conf("dnn tiny.yaml"),
        "--dnn-systems",
        "D DV PHDV D_stream",
        "--seq-confs",
        shlex.quote(_conf("seq_tiny.yaml")),  # an item of a list, quoted
        "--seq-systems",
        "D PHDV",  # the default trains PH only; PH+DV on predicted DVs is the option's
        "--dominance-conf",
        _conf("dominance_tiny.yaml"),
        "--g2p-conf",
        _conf("g2p_tiny.yaml"),
        "--curve-fps",
        "25",
    ]
    proc = run(["./run.sh", "--stage", "8", "--stop-stage", "13", *args, *dnn], recipe, env=env)
    assert "hsmm: trained in" in proc.stdout and "hsmm: synthesised" in proc.stdout, proc.stdout[-3000:]
    assert "dominance: trained in" in proc.stdout and "dominance: synthesised" in proc.stdout, proc.stdout[-3000:]
    assert "Stage 11: skipped: the test set has no audio" in proc.stdout
    table = (recipe / "exp/systems.tsv").read_text().splitlines()
    assert table[0].split("\t")[:3] == ["name", "label", "family"] and "D\tPH\tdnn\tD\t" in table[1]
    hsmm = json.loads((recipe / "exp/hsmm/train.json").read_text())
    assert hsmm["total_state_leaves"] >= 5 and hsmm["leaves"]["duration"] >= 1
    passes = [h["loglik_per_frame"] for h in hsmm["history"] if h["stage"] == "monophone embedded"]
    assert passes == sorted(passes), passes
    rerun = run(["./run.sh", "--stage", "8", "--stop-stage", "9", *args, *dnn], recipe, env=env)
    for what in (
        "exp/hsmm is up to date",
        "exp/hsmm/synth/test is up to date",
        "exp/dominance is up to date",
        "exp/dnn_PHDV_matched_dnn_tiny is trained",
        "exp/dnn_PHDV_dnn_tiny/synth/test_dvpred is up to date",
    ):
        assert what in rerun.stdout, (what, rerun.stdout[-2000:])
    jobs = "".join(p.read_text() for p in (recipe / "exp/log").glob("train_systems.*.log"))
    assert "exp/dnn_D_seq_tiny/closures.npz is up to date" in jobs  # the closure filter, as its network
    # The networks learnt the mapping: each follows the reference far better than the training mean does.
    refs = dict(kaldiio.load_scp(str(recipe / "data/test/feats.scp")))
    mean_rmse = np.mean(
        [np.sqrt(((np.asarray(m)[:, :5] - stats["outputs_mean"][:5]) ** 2).mean(0)).mean() for m in refs.values()]
    )
    results = (recipe / "RESULTS.md").read_text()
    assert "## Protocol" in results and "synthetic corpus" in results and "## Oracle conditions" in results
    for name in (
        "D",
        "DV_oracle",
        "PHDV_oracle",
        "DV_pred",
        "DV_matched",
        "PHDV_pred",
        "PHDV_matched",
        "DVdecode_oracle",
        "DVdecode_pred",
        "HSMM",
        "D_seq_tiny",
        "PHDV_matched_seq_tiny",
    ):
        scores = json.loads((recipe / "exp/results" / f"{name}.json").read_text())
        assert scores["utterances"] == len(refs) and scores["coefficients"] == 5
        assert f" {scores['correlation']['mean']:.3f} (" in results  # the table shows these scores
        assert scores["landmark_px"]["mean"] >= 0 and "rmse_centred" in scores
        if name in ("D", "DV_oracle", "PHDV_oracle", "HSMM", "D_seq_tiny"):
            # At 50 fps two are weaker than at 100 (one test utterance): DV alone, 6 DVs, whose tiny network
            # gets half the updates per epoch (0.46 measured), and the HSMM, whose 5 states per phone get
            # half the frames (0.49).
            floor = 0.4 if name in ("DV_oracle", "HSMM") else 0.5
            assert scores["correlation"]["mean"] > floor, (name, scores["correlation"])
            assert scores["rmse"]["mean"] < 0.8 * mean_rmse, (name, scores["rmse"], mean_rmse)
    assert (recipe / "exp/dnn_PHDV_matched_dnn_tiny/curve.png").is_file()
    # the sequence model: trained on the phones (and on predicted DVs), named with its class in the table
    assert "| PH, blstm+mge | - | - | " in results
    assert "| PH-stream | - | - | " in results  # the streaming system, scored as its stream gives its frames
    assert "| PHDV, blstm+mge | predicted | predicted (jackknife) |" in results
    assert json.loads((recipe / "exp/dnn_D_seq_tiny/input.json").read_text())["model"] == "rnn"
    _closures(recipe)
    # the default of animate.sh and lipsync.sh, chosen on dev among the no-video networks
    chosen = (recipe / "exp/default_system").read_text().strip()
    dev_scores = {p.stem for p in (recipe / "exp/results/dev").glob("*.json")}
    assert dev_scores == {"D", "DV_matched", "PHDV_matched", "D_stream", "D_seq_tiny", "PHDV_matched_seq_tiny"}, \
        dev_scores
    dev_results = (recipe / "exp/results/dev/RESULTS.md").read_text()  # the header names the set it scores
    assert "Scored here: dev: " in dev_results and "data/dev (the recipe's dev set)." in dev_results
    assert "Scored here" not in results and "Models trained on" not in results
    # New clips scored by stage 12's own step beside them (issue 46's item 6; here the test clips
    # under a new name): the report names the set, and no model's or system's file changes.
    exp = {p: p.read_bytes() for p in sorted((recipe / "exp").glob("dnn_D_dnn_tiny/**/*")) if p.is_file()}
    run(["utils/copy_data_dir.sh", "data/test", "data/new"], recipe)
    for name in ("feats.scp", "frame_rate", "feat_dim", "utt2num_frames", "phones.ctm", "words.ctm"):
        if (recipe / "data/test" / name).is_file():
            shutil.copy(recipe / "data/test" / name, recipe / "data/new" / name)
    run(["steps/score.sh", "--aam-dir", "exp/aam/model", "data/new", "exp/results_new",
         "D=exp/dnn_D_dnn_tiny/synth/test/feats.scp"], recipe)
    new = (recipe / "exp/results_new/RESULTS.md").read_text()
    n_new = len(read_table(recipe / "data/new/utt2spk"))
    assert f"Scored here: new: {n_new} utterances, data/new (not in the recipe's split)." in new, new[:1500]
    scored = [json.loads((recipe / f"exp/{d}/D.json").read_text()) for d in ("results_new", "results")]
    assert all(scored[0][k] == scored[1][k] for k in ("correlation", "rmse", "landmark_iod"))  # the same clips
    assert {p: p.read_bytes() for p in sorted((recipe / "exp").glob("dnn_D_dnn_tiny/**/*")) if p.is_file()} == exp
    assert (recipe / f"exp/dnn_{chosen}/best.pt").is_file() and "has the highest correlation" in proc.stdout
    assert (recipe / "exp/dnn_PHDV_dnn_tiny/stats.npz").is_file()
    assert (recipe / "exp/results/figure1.png").stat().st_size > 10000
    videos = sorted((recipe / "exp/results/video").glob("*.mp4"))
    assert len(videos) == len(read_table(recipe / "data/test/utt2spk"))
    assert "| HSMM | - | - | " in results and "RMSE of PHDV over the HSMM's" in results
    assert len(list((recipe / "exp/hsmm/video").glob("*.mp4"))) == len(videos)  # the A/B test's other side
    assert (recipe / "exp/results/contact_sheet.png").is_file() and (recipe / "exp/results/phone_sheet.png").is_file()
    # Issue 41: what viewers see, for every row; dlib on the renders beside the rendered reconstruction
    assert "## What viewers see" in results and "| reference (tracked) | " in results
    renders = (recipe / "exp/results/renders/RESULTS.md").read_text()
    assert "| reconstruction | " in renders and "| HSMM | " in renders
    _abtest_package(recipe, env, args, dnn)
    _no_video_path(recipe, env)
    _dominance(recipe)
    _text_only(recipe, env, args, dnn)
    _animate(recipe, env)
    _lipsync(recipe, env)
    _package(recipe, env, args, dnn)
    _aam_settings_invalidate_tracks(recipe, env, _conf("aam_tiny_50fps.yaml"))


def _closures(recipe: Path) -> None:
    """Issue 41: the sequence model's closure filter (its config's, through seq_tiny.yaml's base), fitted
    beside the network and applied to its syntheses: the recipe's trajectories are the network's raw
    ones with the filter applied, the phones read off the dump's inputs."""
    import kaldiio
    import numpy as np

    from vsynth.aam.closures import Closures, phones_from_compact

    d = recipe / "exp/dnn_D_seq_tiny"
    closures = Closures.load(d / "closures.npz")
    # every synthetic bilabial shuts the lips: the gate is the prior, and every one closes
    assert closures.enabled and closures.summary["closed"] == closures.summary["bilabials"] > 0, closures.summary
    assert "training bilabials close; the gate picks" in (d / "log/closures.log").read_text()
    assert "bilabial closures committed" in (d / "synth/test/log/synth.log").read_text()
    raw = recipe / "exp/raw_seq"
    run(["python3", "-m", "vsynth.bin.dnn_synth", str(d.relative_to(recipe)), "dump", "test", "exp/dv/dv_model.npz",
         str(raw.relative_to(recipe))], recipe)
    a = dict(kaldiio.load_scp(str(raw / "feats.scp")))
    b = dict(kaldiio.load_scp(str(d / "synth/test/feats.scp")))
    ids, num = (dict(kaldiio.load_scp(str(recipe / f"dump/test/{f}.scp"))) for f in ("ids", "numerics"))
    rate = float((recipe / "dump/test/frame_rate").read_text())
    moved = 0
    for utt in b:
        phones = phones_from_compact(ids[utt], num[utt], rate)
        assert np.allclose(closures.apply(np.asarray(a[utt]), phones, rate), b[utt], atol=1e-5), utt
        moved += not np.allclose(a[utt], b[utt])
    assert moved, "the filter changed no utterance"
    shutil.rmtree(raw)


def _abtest_package(recipe: Path, env: dict, args: list[str], dnn: list[str]) -> None:
    """Stage 14: the A/B test of PHDV_matched against the HSMM and the MOS test with hidden
    reference, packaged from the table of syntheses and verified (the intelligibility test needs
    GRID's sentences: skipped here, with the reason); a rerun does nothing; the analysis runs once
    votes exist."""
    from vsynth.abtest import definition
    from vsynth.abtest.store import Store

    proc = run(["./run.sh", "--stage", "14", "--stop-stage", "14", *args, *dnn], recipe, env=env)
    assert "packaging the ab test of PHDV_matched HSMM" in proc.stdout, proc.stdout[-3000:]
    assert "packaging the mos test of PHDV_matched HSMM" in proc.stdout, proc.stdout[-3000:]
    assert "no intelligibility test to package: it needs the recordings' audio" in proc.stdout, proc.stdout[-3000:]
    assert "vsynth.bin.abtest_serve" in proc.stdout
    d = definition.load(recipe / "exp/abtest/test.json")  # every hash checked against its file
    utts = [k for k, _ in read_table(recipe / "data/test/utt2spk")]
    assert d.systems == ["PHDV_matched", "HSMM"] and d.pairs == [("PHDV_matched", "HSMM")] and d.has_reference
    assert d.utts == sorted(utts) and all(s.text for s in d.sentences)
    for s in d.sentences:
        assert len({v.sha256 for v in s.videos.values()}) == 3  # three different videos
        assert len({v.path.stat().st_size for v in s.videos.values()}) == 1  # of one size
        assert s.videos["HSMM"].path.parent == recipe / "exp/abtest/stimuli/HSMM"
        assert all(v.duration and v.duration > 0.3 for v in s.videos.values())
    mos = definition.load(recipe / "exp/mos/test.json")
    assert mos.mode == "mos" and mos.systems == ["PHDV_matched", "HSMM"] and mos.has_reference
    # the MOS test reuses the A/B test's renders
    assert sorted(p.name for p in (recipe / "exp/abtest/video").iterdir()) == ["HSMM", "PHDV_matched"]
    assert not (recipe / "exp/mos/video").exists()
    again = run(["./run.sh", "--stage", "14", "--stop-stage", "14", *args, *dnn], recipe, env=env)
    assert "exp/abtest/test.json is up to date; nothing to do" in again.stdout, again.stdout[-2000:]
    assert "exp/mos/test.json is up to date; nothing to do" in again.stdout, again.stdout[-2000:]
    store = Store(recipe / "exp/abtest/votes.sqlite", d, n_pairs=2)
    cast = 0
    for choice in ("left", "right"):
        viewer, _ = store.new_viewer()
        while (t := store.next_trial(viewer)[0]) is not None:
            store.vote(viewer, t["position"], choice)
            cast += 1
    assert cast == 2 * min(2, len(utts))
    analysed = run(["./run.sh", "--stage", "14", "--stop-stage", "14", *args, *dnn], recipe, env=env)
    assert "abtest_analyse: PHDV_matched vs HSMM:" in analysed.stdout, analysed.stdout[-2000:]
    assert "## Majority wins" in (recipe / "exp/abtest/results/RESULTS.md").read_text()
    assert (recipe / "exp/abtest/votes.csv").read_text().count("\n") == 1 + cast


def _lipsync(recipe: Path, env: dict) -> None:
    """local/lipsync.sh: a recording in (22.05 kHz, made here), an mp4 with its audio, the recognised
    transcript and timed phones out, with no transcript, no video and no network; a rerun does
    nothing; bad recordings are named and leave what was written alone; a long one goes in pieces; a
    real GRID clip in grammar mode gives its transcript, where the corpus is here."""
    import numpy as np
    from conftest import grid_root
    from test_asr import bursts

    from vsynth.media import probe_video, write_wav

    system = ["--system", "PHDV_matched_dnn_tiny"]
    speech = recipe / "speech.wav"
    pattern = [(0.4, False), (0.7, True), (0.3, False), (0.9, True), (0.5, False)]
    write_wav(speech, bursts(pattern, rate=22050), 22050)
    out = recipe / "out/lipsync"
    cmd = [*_offline(), "local/lipsync.sh", *system, str(speech), str(out)]
    proc = run(cmd, recipe, env=env)
    assert "recognition (lm)" in proc.stdout and "[2/2] rendering" in proc.stdout, proc.stdout
    info = probe_video(out / "synth-speech.mp4")
    assert info.has_audio and abs(info.num_frames / info.frame_rate - 2.8) < 0.1, info
    assert info.audio_rate == 22050  # the recording's own, not the recogniser's 16 kHz
    for f in ("text", "phones.ctm", "words.ctm", "aam.scp", "landmarks.scp", "recognition.tsv", "synth-speech.png"):
        assert (out / f).is_file(), f
    assert (out / "text").read_text().startswith("synth-speech ")
    phones = [ln.split() for ln in (out / "phones.ctm").read_text().splitlines()]
    assert phones[0][4] == "sil" and abs(float(phones[-1][2]) + float(phones[-1][3]) - 2.8) < 0.02
    before = {p: p.stat().st_mtime_ns for p in out.glob("*") if p.is_file()}
    run(cmd, recipe, env=env)
    assert {p: p.stat().st_mtime_ns for p in out.glob("*") if p.is_file()} == before
    # Bad recordings: each named, nothing written over the outputs.
    silence, notes, cut = recipe / "silence.wav", recipe / "notes.mp3", recipe / "cut.wav"
    write_wav(silence, np.zeros(3 * 16000, np.int16), 16000)
    notes.write_text("a shopping list, not a recording\n" * 50)
    cut.write_bytes(speech.read_bytes()[: speech.stat().st_size // 2])
    for path, message, extra in (
        (silence, "silence.wav: no speech found", []),
        (notes, "notes.mp3: cannot decode audio", []),
        (cut, "cut.wav: truncated", []),
        (speech, "speech.wav: 3 s of audio is longer than the 2 s accepted (--max-duration)", ["--max-duration", "2"]),
    ):
        fail = run(["local/lipsync.sh", *system, *extra, str(path), str(out)], recipe, env=env, check=False)
        assert fail.returncode != 0 and message in fail.stderr, (path, fail.stderr)
    fail = run(["local/lipsync.sh", *system, "missing.wav", str(out)], recipe, env=env, check=False)
    assert fail.returncode != 0 and "missing.wav does not exist" in fail.stderr
    assert {p: p.stat().st_mtime_ns for p in out.glob("*") if p.is_file()} == before
    # A long recording (16.3 s) goes in pieces of at most 8 s (3 or more), on one time axis.
    long = recipe / "long.wav"
    write_wav(long, bursts([(0.3, False)] + [(2.5, True), (0.7, False)] * 5, rate=16000), 16000)
    lout = recipe / "out/long"
    run(["local/lipsync.sh", *system, "--mode", "allphone", "--max-piece", "8", str(long), str(lout)], recipe, env=env)
    log = (lout / "work/lipsync/asr/log/recognise.1.log").read_text()
    pieces = re.search(r"synth-long: piece (\d+) of \1\b", log)
    assert pieces and int(pieces.group(1)) >= 3, log[-500:]
    long_video = probe_video(lout / "synth-long.mp4")
    assert abs(long_video.num_frames / long_video.frame_rate - 16.3) <= 0.12, long_video
    root = grid_root()
    if root is None:
        return
    gout = recipe / "out/grid"
    run(
        [
            "local/lipsync.sh",
            *system,
            "--mode",
            "grammar",
            "--grammar",
            "local/grid/grid.jsgf",
            str(root / "video/bbie8n.mp4"),  # a clip of the test set
            str(gout),
        ],
        recipe,
        env=env,
    )
    assert (gout / "text").read_text() == "synth-bbie8n bin blue in e eight now\n"
    assert probe_video(gout / "synth-bbie8n.mp4").has_audio
    # A transcript hint: forced alignment instead of recognition.
    hint = run(
        [
            "local/lipsync.sh",
            *system,
            "--transcript",
            "Bin blue at F 2 now.",
            str(root / "video/bbaf2n.mp4"),
            str(recipe / "out/hint"),
        ],
        recipe,
        env=env,
    )
    assert "aligned to the audio" in hint.stdout and "recognition (" not in hint.stdout
    assert (recipe / "out/hint/text").read_text() == "synth-bbaf2n bin blue at f two now\n"


def _offline() -> list[str]:
    """A command prefix that runs without any network (a new network namespace) where it can."""
    import subprocess

    if shutil.which("unshare") and subprocess.run(["unshare", "-n", "true"], capture_output=True).returncode == 0:
        return ["unshare", "-n"]
    return []


def _text_only(recipe: Path, env: dict, args: list[str], dnn: list[str]) -> None:
    """Stage 10 (run by the test above) and 12: letter to sound, durations, the test set synthesised
    from its text alone and scored after warping, next to its aligned-timing rows."""
    import json

    assert "g2p: held-out WER" in (recipe / "exp/tts/test/log/text_models.1.log").read_text()
    assert (recipe / "exp/g2p/g2p.npz").is_file() and (recipe / "exp/g2p/heldout.txt").is_file()
    durations = json.loads((recipe / "exp/duration/scores.json").read_text())
    assert durations["test"]["dnn"]["rmse_ms"] < durations["test"]["baseline"]["rmse_ms"], durations
    text = recipe / "data/test_text"
    assert not (text / "wav.scp").exists() and not (text / "video.scp").exists() and (text / "phones.ctm").is_file()
    again = run(["./run.sh", "--stage", "10", "--stop-stage", "10", *args, *dnn], recipe, env=env)
    assert "| without stress" in again.stdout and "| test | duration DNN |" in again.stdout
    assert again.stdout.count("nothing to do") >= 12, again.stdout
    # A set scored by the trained duration model (issue 46's item 6): the report beside it, naming the
    # set, and the model's dir left as it was, its own report included.
    model = {p: p.read_bytes() for p in sorted((recipe / "exp/duration").rglob("*")) if p.is_file()}
    score = ["steps/score_duration.sh", "exp/duration", "exp/duration_new", "new=exp/labels_ph/test"]
    run(score, recipe, env=env)
    report = (recipe / "exp/duration_new/report.md").read_text()
    assert "| new | duration DNN |" in report and "Models trained on: Corpus:" in report, report
    assert "Scored here: new: " in report and "labels exp/labels_ph/test" in report
    assert json.loads((recipe / "exp/duration_new/scores.json").read_text())["new"] == durations["test"]
    assert "nothing to do" in run(score, recipe, env=env).stdout
    assert {p: p.read_bytes() for p in sorted((recipe / "exp/duration").rglob("*")) if p.is_file()} == model
    into_model = run(["steps/score_duration.sh", "exp/duration", "exp/duration", "new=exp/labels_ph/test"], recipe,
                     env=env, check=False)
    assert into_model.returncode != 0 and "is the model's own dir" in into_model.stderr
    results = (recipe / "RESULTS.md").read_text()
    assert "## From text alone" in results and "text only, warped through the phone boundaries" in results
    dominance = json.loads((recipe / "exp/results/Dominance.json").read_text())
    assert f"| Dominance | - | - | {dominance['correlation']['mean']:.3f} (" in results
    for name in ("D_text", "D_text_ends", "PHDV_matched_text", "DV_matched_text_ends", "D_seq_tiny_text"):
        scores = json.loads((recipe / "exp/results" / f"{name}.json").read_text())
        assert f" {scores['correlation']['mean']:.3f} (" in results
        assert scores["utterances"] == len(read_table(recipe / "data/test/utt2spk"))
    aligned = json.loads((recipe / "exp/results/D.json").read_text())["correlation"]["mean"]
    warped = json.loads((recipe / "exp/results/D_text.json").read_text())["correlation"]["mean"]
    assert warped > aligned - 0.2, (warped, aligned)


def _dominance(recipe: Path) -> None:
    """Stages 8, 9 and 13 (run by the test above): the dominance model fitted by emcee (a tiny chain),
    its test synthesis, videos and animation curves of it and of PHDV_matched; a rerun does nothing."""
    import json

    import kaldiio

    fit = json.loads((recipe / "exp/dominance/fit.json").read_text())
    assert fit["walkers"] == 24 and len(fit["diagnostics"]["tau"]) == 11
    assert "## Sampler" in (recipe / "exp/dominance/report.md").read_text()
    assert (recipe / "exp/dominance/posterior.png").stat().st_size > 10000
    utts = [k for k, _ in read_table(recipe / "data/test/utt2spk")]
    syn = dict(kaldiio.load_scp(str(recipe / "exp/dominance/synth/test/feats.scp")))
    refs = dict(kaldiio.load_scp(str(recipe / "data/test/feats.scp")))
    assert sorted(syn) == sorted(utts) and all(abs(len(syn[u]) - len(refs[u])) <= 5 for u in utts)
    assert len(list((recipe / "exp/dominance/video").glob("*.mp4"))) == len(utts)
    for system in ("Dominance", "PHDV_matched"):
        out = recipe / "exp/curves" / system
        doc = json.loads((out / f"{utts[0]}.json").read_text())
        assert doc["fps"] == 25 and doc["num_frames"] == round(len(syn[utts[0]]) * 25 / RATE)
        assert len(doc["visemes"]["shape"]) == doc["num_frames"] and (out / f"{utts[0]}.rhubarb.tsv").is_file()
        assert (out / f"{utts[0]}_lip_opening.png").is_file() and (out / "reference" / f"{utts[0]}.csv").is_file()
    conf = _conf("dominance_tiny.yaml")
    again = run(["steps/train_dominance.sh", "--dominance-config", conf, "data/train", "exp/dominance"], recipe)
    assert "exp/dominance is up to date; nothing to do" in again.stdout  # (the run.sh rerun costs 4 s)
    again = run(["steps/synth_dominance.sh", "exp/dominance", "data/test", "exp/dominance/synth/test"], recipe)
    assert "is up to date; nothing to do" in again.stdout


def _animate(recipe: Path, env: dict) -> None:
    """local/animate.sh: typed text in, an mp4, AAM and landmark archives and a contact sheet out,
    with no video, no audio and no network; reruns do nothing; bad sentences are named and leave
    what was written alone. Given audio, timings come from aligning it (a real GRID clip's, where
    the corpus is here)."""
    import kaldiio
    import numpy as np
    from conftest import grid_root

    from vsynth.media import probe_video, read_audio, write_wav

    system = ["--system", "PHDV_matched_dnn_tiny"]
    say = recipe / "out/say"
    sentence = "Call me at 3 pm on May 5th, Mr. Snorblewick!"
    cmd = [*_offline(), "local/animate.sh", *system, "--utt", "synth-call", sentence, str(say)]
    proc = run(cmd, recipe, env=env)
    assert "[4/4] rendering" in proc.stdout and "phone timings predicted from the text" in proc.stdout
    assert (say / "text").read_text() == "synth-call call me at three p m on may fifth mister snorblewick\n"
    assert "snorblewick" in (say / "work/text/data/oov.txt").read_text()
    phones = (say / "phones.ctm").read_text().splitlines()
    assert "sp" in [ln.split()[4] for ln in phones]  # the comma's pause
    end = float(phones[-1].split()[2]) + float(phones[-1].split()[3])
    aam = dict(kaldiio.load_scp(str(say / "aam.scp")))["synth-call"]
    marks = dict(kaldiio.load_scp(str(say / "landmarks.scp")))["synth-call"]
    assert abs(aam.shape[0] - round(end * RATE)) <= 1 and marks.shape == (aam.shape[0], 68)
    info = probe_video(say / "synth-call.mp4")
    assert not info.has_audio and abs(info.num_frames / info.frame_rate - end) < 0.1, info
    assert (say / "synth-call.png").stat().st_size > 1000 and (say / "log/animate.log").is_file()
    before = {p: p.stat().st_mtime_ns for p in say.glob("*") if p.is_file()}
    log = (say / "log/animate.log").read_text()
    again = run(cmd, recipe, env=env)
    assert {p: p.stat().st_mtime_ns for p in say.glob("*") if p.is_file()} == before
    assert "is up to date; nothing to do" in again.stdout and "[1/4]" not in again.stdout, again.stdout
    assert (say / "log/animate.log").read_text() == log  # the log of the run that made the outputs, kept
    assert 0 < (say / "synth-call.mp4").read_bytes().find(b"moov") < (say / "synth-call.mp4").read_bytes().find(b"mdat")
    # Bad sentences: every bad line named with its file, line and id in one pass, nothing written,
    # what was there kept; blank lines are not bad.
    bad = recipe / "bad.txt"
    bad.write_text("synth-a Fine.\nsynth-b\n\nsynth-c ?!...\nsynth-d Привет мир\nsynth-a Again.\n\n")
    fail = run(
        ["local/animate.sh", *system, "--ids", "true", "--sentences", str(bad), str(say)], recipe, env=env, check=False
    )
    assert fail.returncode != 0, fail.stderr
    for message in (
        "bad.txt:2: sentence synth-b is empty",
        "bad.txt:4: sentence synth-c: no words to say",
        "bad.txt:5: sentence synth-d: unsupported character",
        "bad.txt:6: sentence synth-a: utterance id synth-a given twice (first on line 1)",
    ):
        assert message in fail.stderr, (message, fail.stderr)
    assert {p: p.stat().st_mtime_ns for p in say.glob("*") if p.is_file()} == before
    # A step that fails deep inside: its cause, not only the step's name, on the terminal.
    broken = recipe / "exp/duration_broken"
    broken.mkdir()
    (broken / "duration.pt").write_bytes(b"not a model")
    fail = run(["local/animate.sh", *system, "--duration", str(broken), "Hello there.", "out/b"], recipe, env=env,
               check=False)
    assert fail.returncode != 0 and "failed in steps/time_text.sh" in fail.stderr
    assert "duration_broken/duration.pt: not a readable model file" in fail.stderr, fail.stderr
    empty = run(["local/animate.sh", *system, "  ", str(recipe / "out/e")], recipe, env=env, check=False)
    assert empty.returncode != 0 and "the sentence is empty" in empty.stderr
    # A file of plain sentences, one of them very long: ids from the file name and line numbers.
    # A file name with a space in it, a blank line between the sentences: ids from the file name
    # (made of id characters) and the line numbers; the clipped inputs said once a sentence.
    long = recipe / "long text.txt"
    words = "and then the green bird sat by the old blue bin at nine"
    long.write_text(f"Hello there.\n\n{' '.join([words] * 3)}, which was 2 hours.\n")
    out = recipe / "out/long"
    proc = run(["local/animate.sh", *system, "--sentences", str(long), str(out)], recipe, env=env)
    assert sorted(p.name for p in out.glob("*.mp4")) == ["synth-long_text-0001.mp4", "synth-long_text-0003.mp4"]
    frames = [probe_video(out / f"synth-long_text-000{k}.mp4").num_frames for k in (1, 3)]
    assert frames[1] > 5 * frames[0]
    clipped = [ln for ln in proc.stderr.splitlines() if "synth-long_text-0003: inputs outside" in ln]
    assert len(clipped) == 1 and "AAM network: " in clipped[0] and " frames (" in clipped[0], proc.stderr
    # With audio: timings from forced alignment; its failures and a system without DVs are clear.
    noise = recipe / "noise.wav"
    write_wav(noise, np.random.default_rng(0).normal(0, 300, 4800).astype(np.int16), 16000)
    mismatch = run(
        ["local/animate.sh", *system, "--wav", str(noise), "bin blue at f two now lay green by z nine again", "out/m"],
        recipe,
        env=env,
        check=False,
    )
    assert mismatch.returncode != 0 and f"{noise}: no speech found" in mismatch.stderr, mismatch.stderr
    assert not list((recipe / "out/m").glob("*.mp4"))
    no_dvs = run(
        ["local/animate.sh", "--system", "D_dnn_tiny", "--dvs", "predicted", "bin", "out/o"],
        recipe,
        env=env,
        check=False,
    )
    assert no_dvs.returncode != 0 and "trained without DV inputs" in no_dvs.stderr
    # A system without DV inputs, and a sentence whose inputs all lie in the training range (a
    # training sentence's own text): both once ended in a silent exit 1 after rendering.
    # Spoken by eSpeak NG and timed by its events (where the setup installed it): the audio is in the mp4
    if _espeak():
        spoken = run(["local/animate.sh", *system, "--speak", "espeak", "--utt", "synth-speak", SPOKEN,
                      str(recipe / "out/speak")], recipe, env=env)
        assert "speech: eSpeak NG en-us, its phone timings" in spoken.stdout, spoken.stdout
        assert "phone timings eSpeak NG's own (en-us)" in spoken.stdout
        info = probe_video(recipe / "out/speak/synth-speak.mp4")
        wav = recipe / "out/speak/work/speak_events/speech/synth-speak.wav"
        assert info.has_audio and wav.is_file(), info
        speech_s = len(read_audio(wav, 16000)) / 16000
        assert abs(info.num_frames / info.frame_rate - speech_s) < 0.1, (info, speech_s)
        again = run(["local/animate.sh", *system, "--speak", "espeak", "--utt", "synth-speak", SPOKEN,
                     str(recipe / "out/speak")], recipe, env=env)
        assert "up to date; nothing to do" in again.stdout
        aligned = run(["local/animate.sh", *system, "--speak", "espeak", "--speak-timing", "align", "--utt",
                       "synth-speak", SPOKEN, str(recipe / "out/speak_align")], recipe, env=env)
        assert "[3/5] phone timings: forced alignment" in aligned.stdout and "aligned to its audio" in aligned.stdout
        assert probe_video(recipe / "out/speak_align/synth-speak.mp4").has_audio
    seen = (recipe / "data/train/text").read_text().splitlines()[0].split(maxsplit=1)[1]
    for sys_args, out_dir in ((["--system", "D_dnn_tiny"], "out/d"), (system, "out/seen")):
        ok = run(["local/animate.sh", *sys_args, seen, out_dir], recipe, env=env)
        assert len(list((recipe / out_dir).glob("*.mp4"))) == 1, ok.stdout
    assert "inputs outside" not in ok.stderr, ok.stderr  # the PH+DV network on a sentence it was trained on
    root = grid_root()
    if root is None:
        return
    clip = "bbaf2n"
    words = [w.split()[2] for w in (root / "align" / f"{clip}.align").read_text().splitlines() if w.strip()]
    text = " ".join(w for w in words if w not in ("sil", "sp"))
    # the recording as a user has one, at 44.1 kHz in stereo: aligned at 16 kHz mono, muxed as it is
    import wave

    from scipy.signal import resample_poly

    wav = recipe / f"{clip}.wav"
    mono = resample_poly(read_audio(root / "video" / f"{clip}.mp4").astype(float), 441, 160)
    with wave.open(str(wav), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(44100)
        w.writeframes(np.repeat(np.clip(mono, -32768, 32767).astype(np.int16)[:, None], 2, 1).tobytes())
    out = recipe / "out" / clip
    proc = run(
        ["local/animate.sh", *system, "--utt", f"synth-{clip}", "--wav", str(wav), text, str(out)], recipe, env=env
    )
    assert "DVs predicted" in proc.stdout and "aligned to the audio" in proc.stdout
    info = probe_video(out / f"synth-{clip}.mp4")
    assert info.has_audio and abs(info.num_frames / info.frame_rate - 3.0) <= 0.12, info  # GRID's 3 s
    assert info.audio_rate == 44100, info  # the recording muxed as given


SPOKEN = "Bob will buy a map, then fly home."


def _espeak() -> bool:
    import ctypes.util

    return ctypes.util.find_library("espeak-ng") is not None


# A fresh process that loads a package with the recipe dir out of sight: the API's trajectories of
# local/animate.sh's sentence (from the text, and from animate's own timings), an mp4, the JSON.
_API_PROBE = """
import json, sys
from vsynth.api import Synthesizer
import numpy as np
synth = Synthesizer.load(sys.argv[1], "PHDV_matched")
text = synth.from_text("Call me at 3 pm on May 5th, Mr. Snorblewick!", "synth-call")
timed = synth.from_phones(open("phones.ctm").read(), open("words.ctm").read(), utt="synth-call")
np.save("text.npy", text.aam)
np.save("timed.npy", timed.aam)
text.render("call.mp4", fps=25)
frames = list(text.frames(fps=10))
doc = text.to_dict(fps=25)
import os
if os.path.exists("grid.wav"):  # a GRID clip's audio and transcript: forced alignment, as animate.sh --wav
    np.save("audio.npy", synth.from_audio("grid.wav", "bin blue at f two now", "synth-bbaf2n").aam)
import ctypes.util
if ctypes.util.find_library("espeak-ng"):  # spoken by eSpeak NG, as local/animate.sh --speak espeak
    np.save("speak.npy", synth.speak("Bob will buy a map, then fly home.", "synth-speak").aam)
seq = Synthesizer.load(sys.argv[1], "D_seq_tiny")  # a system with a closure filter: applied, and only by it
assert seq.closures is not None and seq.closures.enabled and synth.closures is None
np.save("seq.npy", seq.from_phones(open("phones.ctm").read(), open("words.ctm").read(), utt="synth-call").aam)
seq.closures = None
np.save("seq_raw.npy", seq.from_phones(open("phones.ctm").read(), open("words.ctm").read(), utt="synth-call").aam)
json.dump({"phones": [[p.start, p.end, p.symbol] for p in text.phones], "frames": len(frames),
           "doc_frames": len(doc["landmarks"]), "keys": sorted(doc)}, open("out.json", "w"))
"""


def _package(recipe: Path, env: dict, args: list[str], dnn: list[str]) -> None:
    """Stage 15's model package: loaded in a fresh process that cannot see the recipe dir, it gives
    local/animate.sh's trajectories for the same sentence; a tampered file, or another format version,
    is refused naming it; the command and the HTTP service use it (the service's bad-input cases in
    tests/test_service.py)."""
    import json

    import kaldiio
    import numpy as np

    from vsynth.media import probe_video
    from vsynth.package import PackageError, open_package

    proc = run(["./run.sh", "--stage", "15", "--stop-stage", "15", *args, *dnn], recipe, env=env)
    assert "export_model: " in proc.stdout and "-> exp/package" in proc.stdout, proc.stdout[-2000:]
    again = run(["./run.sh", "--stage", "15", "--stop-stage", "15", *args, *dnn], recipe, env=env)
    assert "exp/package is up to date; nothing to do" in again.stdout, again.stdout[-2000:]
    with open(recipe / "exp/package/README.md", "a") as f:  # a package file changed: the stage redoes it
        f.write("edited\n")
    redo = run(["./run.sh", "--stage", "15", "--stop-stage", "15", *args, *dnn], recipe, env=env)
    assert "changed or damaged since" in redo.stdout and "export_model: " in redo.stdout, redo.stdout[-2000:]
    pkg = open_package(recipe / "exp/package")  # every hash checked
    m = pkg.manifest
    assert m["format_version"] == 1 and m["speaker"] == "synth" and "Apache-2.0" in m["licence"]
    assert set(m["systems"]) == {"D", "DV_matched", "PHDV_matched", "D_stream", "D_seq_tiny", "PHDV_matched_seq_tiny"}
    assert m["systems"]["D_stream"]["lookahead_ms"] == 160 and m["systems"]["D"]["lookahead_ms"] is None
    chosen = (recipe / "exp/default_system").read_text().strip()
    assert f"exp/dnn_{chosen}" == next(r.split("\t")[9] for r in (recipe / "exp/systems.tsv").read_text().splitlines()
                                       if r.split("\t")[0] == m["default_system"])
    assert m["systems"]["PHDV_matched"]["test_scores"]["aligned"]["correlation"] == round(
        json.loads((recipe / "exp/results/PHDV_matched.json").read_text())["correlation"]["mean"], 4)
    assert {"aam/aam.npz", "dvpred/predictor.pt", "duration/duration.pt", "g2p/g2p.npz", "curves/mouth_shapes.json",
            "systems/PHDV_matched/best.pt", "systems/D_seq_tiny/features.yaml", "systems/D_seq_tiny/closures.npz"} \
        <= set(m["files"])
    assert "systems/D/closures.npz" not in m["files"]  # the seed's DNN has no closure filter
    # A copy elsewhere, the recipe dir renamed away while a fresh process uses it.
    away = Path(tempfile.mkdtemp(prefix="vsynth-package-"))
    try:
        shutil.copytree(recipe / "exp/package", away / "pkg")
        for f in ("phones.ctm", "words.ctm"):
            shutil.copy(recipe / "out/say" / f, away / f)
        grid_wav = recipe / "bbaf2n.wav"  # written by _animate where GRID is here
        if grid_wav.is_file():
            shutil.copy(grid_wav, away / "grid.wav")
        hidden = recipe.with_name(recipe.name + ".hidden")
        recipe.rename(hidden)
        try:
            probe = subprocess.run([str(ROOT / ".venv/bin/python"), "-c", _API_PROBE, "pkg"], cwd=away,
                                   capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
        finally:
            hidden.rename(recipe)
        assert probe.returncode == 0, probe.stderr[-3000:]
        ref = dict(kaldiio.load_scp(str(recipe / "out/say/aam.scp")))["synth-call"]
        std = np.load(recipe / "exp/dnn_PHDV_matched_dnn_tiny/stats.npz")["outputs_std"][: ref.shape[1]]
        for name in ("text", "timed"):  # the recipe's trajectories, to 1e-3 of the training deviation
            got = np.load(away / f"{name}.npy")
            assert got.shape == ref.shape and np.abs((got - ref) / std).max() < 1e-3, (name, np.abs(got - ref).max())
        seq, seq_raw = np.load(away / "seq.npy"), np.load(away / "seq_raw.npy")  # "me", "pm", "May": bilabials
        assert seq.shape == seq_raw.shape and not np.allclose(seq, seq_raw) and np.isfinite(seq).all()
        if grid_wav.is_file():
            aligned = dict(kaldiio.load_scp(str(recipe / "out/bbaf2n/aam.scp")))["synth-bbaf2n"]
            got = np.load(away / "audio.npy")
            assert got.shape == aligned.shape and np.abs((got - aligned) / std).max() < 1e-3
        if _espeak():  # the API's eSpeak synthesis is the recipe's
            spoken = dict(kaldiio.load_scp(str(recipe / "out/speak/aam.scp")))["synth-speak"]
            got = np.load(away / "speak.npy")
            assert got.shape == spoken.shape and np.abs((got - spoken) / std).max() < 1e-3
        out = json.loads((away / "out.json").read_text())
        ctm = [ln.split() for ln in (recipe / "out/say/phones.ctm").read_text().splitlines()]
        assert [p[2] for p in out["phones"]] == [c[4] for c in ctm]
        assert abs(out["phones"][-1][1] - (float(ctm[-1][2]) + float(ctm[-1][3]))) < 1e-6
        info = probe_video(away / "call.mp4")
        assert info.frame_rate == 25 and abs(info.num_frames / 25 - len(ref) / RATE) < 0.05, info
        assert out["frames"] == round(len(ref) / RATE * 10) and out["doc_frames"] == info.num_frames
        assert {"phones", "words", "dvs", "landmarks", "curves", "visemes"} <= set(out["keys"])
        # The command, cold: one sentence to an mp4 and a JSON; a bad sentence named, nothing written.
        vsynth = str(ROOT / ".venv/bin/vsynth")
        pkg_dir = str(away / "pkg")
        say = run([vsynth, "say", "Hello there.", "-o", str(away / "hello.mp4"), "--json", "--model", pkg_dir], away)
        assert "hello there" in say.stdout and (away / "hello.json").is_file() and probe_video(away / "hello.mp4")
        bad = run([vsynth, "say", "😀", "-o", str(away / "bad.mp4"), "--model", str(away / "pkg")], away, check=False)
        assert bad.returncode == 1 and "unsupported character" in bad.stderr and not (away / "bad.mp4").exists()
        lines = away / "list.txt"
        lines.write_text("a1 Good morning.\na2 Good night.\na3 See you soon.\n")
        jobs = run([vsynth, "say", "--ids", "--sentences", str(lines), "--nj", "2", "-o", str(away / "many"),
                    "--model", str(away / "pkg"), "--cmd", str(ROOT / "utils/run_local.sh")], away)
        assert sorted(p.name for p in (away / "many").glob("*.mp4")) == ["a1.mp4", "a2.mp4", "a3.mp4"], jobs.stdout
        assert len(list((away / "many/log").glob("say.*.log"))) == 2
        info_out = run([vsynth, "info", str(away / "pkg")], away).stdout
        assert "every hash checked" in info_out and "system PHDV_matched" in info_out
        if grid_wav.is_file():  # a recording: aligned to its transcript (muxed), or recognised
            run([vsynth, "lipsync", str(grid_wav), "--transcript", "bin blue at f two now", "-o", str(away / "lip.mp4"),
                 "--model", pkg_dir], away)
            assert probe_video(away / "lip.mp4").has_audio
            rec = run([vsynth, "lipsync", str(grid_wav), "-o", str(away / "rec.json"), "--model", pkg_dir], away)
            assert json.loads((away / "rec.json").read_text())["timing"] == "recognised", rec.stdout
        bad = run([vsynth, "lipsync", str(away / "list.txt"), "-o", str(away / "x.mp4"), "--model", pkg_dir], away,
                  check=False)
        assert bad.returncode == 1 and "list.txt" in bad.stderr and not (away / "x.mp4").exists()
        # The HTTP service, for real on a free loopback port, with its bad-input cases; stopped.
        from service_cases import check_service

        check_service(vsynth, away / "pkg", away, (grid_wav, "bin blue at f two now") if grid_wav.is_file() else None)
        _live(recipe, away)
        _exports(away)
        # Refused: a tampered file (named), another format version, both before any work.
        stats = away / "pkg/systems/PHDV_matched/stats.npz"
        stats.write_bytes(stats.read_bytes()[:-1] + bytes([stats.read_bytes()[-1] ^ 1]))
        try:
            open_package(away / "pkg")
            raise AssertionError("a tampered package was opened")
        except PackageError as e:
            assert str(stats) in str(e) and "SHA-256" in str(e)
        serve = run([vsynth, "serve", "--model", str(away / "pkg"), "--port", "0"], away, check=False, timeout=60)
        assert serve.returncode == 1 and str(stats) in serve.stderr and "listening" not in serve.stdout
        manifest = json.loads((away / "pkg/manifest.json").read_text())
        (away / "pkg/manifest.json").write_text(json.dumps({**manifest, "format_version": 99}))
        old = run([vsynth, "say", "Hi.", "-o", str(away / "hi.mp4"), "--model", str(away / "pkg")], away, check=False)
        assert old.returncode == 1 and "format version 99" in old.stderr
    finally:
        shutil.rmtree(away, ignore_errors=True)


def _exports(away: Path) -> None:
    """Issue 44 through the command on the package: every export format, the glTF passed by the
    Khronos validator and imported by Blender (where the setup installed them), eSpeak NG's speech muxed,
    a TTS's wav with its text to the animation document and that document exported; bad input refused."""
    import json

    from test_exports import VALIDATOR, _read_papagayo, _validate

    from vsynth.exports import ARKIT_MOUTH, FORMATS, LIVE_LINK_COLUMNS
    from vsynth.media import probe_video

    vsynth, pkg = str(ROOT / ".venv/bin/vsynth"), str(away / "pkg")
    ex = away / "exports"
    names = {"openxr": "a.openxr.json", "arkit": "a.csv", "gltf": "a.glb", "moho": "a.dat", "papagayo": "a.pg2",
             "rhubarb": "a.rhubarb.json", "rhubarb-tsv": "a.tsv", "json": "a.json"}
    assert set(names) == set(FORMATS)
    for fmt, name in names.items():
        out = run([vsynth, "export", "--format", fmt, "--fps", "30", "-o", str(ex / name), "--model", pkg, SPOKEN],
                  away)
        assert f"-> {ex / name} ({fmt})" in out.stdout, out.stdout
    header = (ex / "a.csv").read_text().splitlines()[0].split(",")
    assert header == ["Timecode", "BlendShapeCount", *LIVE_LINK_COLUMNS]
    assert json.loads((ex / "a.rhubarb.json").read_text())["mouthCues"][0]["start"] == 0
    assert (ex / "a.dat").read_text().startswith("MohoSwitch1\n1 ")
    _read_papagayo(json.loads((ex / "a.pg2").read_text()))
    doc = json.loads((ex / "a.json").read_text())
    assert doc["schema"] == {"name": "vsynth.animation", "version": 1} and doc["fps"] == 30
    if shutil.which("node") and VALIDATOR.is_dir():
        issues = _validate(ex / "a.glb")
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    if shutil.which("blender"):
        from vsynth.bin.export_examples import blender

        got = blender(ex / "a.glb", ex / "blender.json")
        assert got["meshes"][0]["shape_keys"] == list(ARKIT_MOUTH)
        assert got["meshes"][0]["keyframes"] == int(len(doc["aam"]) / doc["rate"] * 30 + 1e-9) + 1
    # the animation document back, to another format: the same cues as from the sentence
    back = run([vsynth, "export", "--animation", str(ex / "a.json"), "-o", str(ex / "b.tsv"), "--model", pkg], away)
    assert "(rhubarb-tsv)" in back.stdout and (ex / "b.tsv").read_text() == (ex / "a.tsv").read_text()
    for bad, msg in ((["--format", "fbx", "-o", str(ex / "x.fbx")], "unknown export format 'fbx'"),
                     (["--format", "arkit", "--fps", "0", "-o", str(ex / "x.csv")], "fps must be above 0"),
                     (["-o", str(ex / "x.glb"), "--targets", "jawOpen,mouthGrin"], "'mouthGrin' is not one of"),
                     (["-o", str(ex / "x.csv")], "give the format")):
        proc = run([vsynth, "export", *bad, "--model", pkg, SPOKEN], away, check=False)
        assert proc.returncode == 1 and msg in proc.stderr, (bad, proc.stderr[-500:])
    assert not list(ex.glob("x.*"))
    if not _espeak():
        proc = run([vsynth, "say", "--speak", "espeak", "-o", str(ex / "s.mp4"), "--model", pkg, SPOKEN], away,
                   check=False)
        assert proc.returncode == 1 and "espeak-ng" in proc.stderr
        return
    for timing in ("events", "align"):  # eSpeak NG's voice, muxed; its own timings or its audio aligned
        run([vsynth, "say", "--speak", "espeak", "--voice", "en-gb", "--speak-timing", timing, "-o",
             str(ex / f"s_{timing}.mp4"), "--json", "--model", pkg, SPOKEN], away)
        assert probe_video(ex / f"s_{timing}.mp4").has_audio
        assert json.loads((ex / f"s_{timing}.json").read_text())["timing"].startswith("espeak en-gb")
    # a TTS's wav and its text -> phone, word and viseme timings and the curves in one document
    from vsynth.speak import Voice, speak, write_wav

    sp = speak(["bob", "will", "buy", "a", "map"], voice=Voice("en-us"))
    write_wav(ex / "tts.wav", sp.samples, sp.rate)
    run([vsynth, "lipsync", str(ex / "tts.wav"), "--transcript", "Bob will buy a map.", "--tts", "-o",
         str(ex / "tts.json"), "--model", pkg], away)
    tts = json.loads((ex / "tts.json").read_text())
    assert tts["schema"]["name"] == "vsynth.animation" and [w["symbol"] for w in tts["words"]] == [
        "bob", "will", "buy", "a", "map"]
    assert tts["openxr_visemes"][0]["symbol"].startswith("XR_FACE_TRACKING_VISEME_") and tts["visemes"]["cues"]
    bob = next(w for w in tts["words"] if w["symbol"] == "bob")
    assert abs(bob["start"] - sp.words[0].start) < 0.1  # the aligned word is where eSpeak said it
    bad = run([vsynth, "say", "--speak", "espeak", "--voice", "xx-none", "-o", str(ex / "n.mp4"), "--model", pkg,
               SPOKEN], away, check=False)
    assert bad.returncode == 1 and "no voice 'xx-none'" in bad.stderr and not (ex / "n.mp4").exists()


def _live(recipe: Path, away: Path) -> None:
    """Streaming synthesis (issue 43): the package's streaming system given a test utterance's phones one
    arrival unit at a time gives stage 9's synthesis of it, frame for frame; then the live endpoint and
    page for real (tests/live_cases.py)."""
    import kaldiio
    import numpy as np

    from vsynth.api import InputError, Synthesizer
    from vsynth.data.ctm import read_ctm

    synth = Synthesizer.load(away / "pkg", "D_stream")
    timings = recipe / "exp/align/test"  # stage 1's alignment, where the corpus has audio (else the corpus' own)
    timings = timings if (timings / "phones.ctm").is_file() else recipe / "data/test"
    phones, words = read_ctm(timings / "phones.ctm"), read_ctm(timings / "words.ctm")
    stage9 = dict(kaldiio.load_scp(str(recipe / "exp/dnn_D_stream_dnn_tiny/synth/test/feats.scp")))
    std = np.load(recipe / "exp/dnn_D_stream_dnn_tiny/stats.npz")["outputs_std"][:10]
    from live_cases import check_live, units

    for utt in sorted(phones)[:3]:
        rows = {k: [[s.start, s.end, s.symbol] for s in x[utt]] for k, x in (("phones", phones), ("words", words))}
        stream, got = synth.stream(utt), []
        pieces = units(rows["phones"], rows["words"])
        for ph, wd in pieces:
            got.append(stream.push(ph, wd))
        before_end = sum(len(g) for g in got)
        got.append(stream.finish())
        got = np.vstack(got)
        ref = stage9[utt]
        assert got.shape == ref.shape and np.abs((got - ref) / std).max() < 1e-4, (utt, np.abs(got - ref).max())
        # before the end was said: every block whose first frame lies 160 ms (8 frames) or more before the last
        # unit's (the final silence's) first frame
        first = int(np.ceil(pieces[-1][0][0][0] * RATE - 0.5))
        block = synth.trained.system.mlpg(RATE)["block"]
        assert before_end == -(-(first - 8) // block) * block, (utt, before_end, first)
    with pytest.raises(InputError, match="not a streaming system"):
        Synthesizer.load(away / "pkg", "D").stream()
    timed = {k: [[s.start, s.end, s.symbol] for s in x[utt]] for k, x in (("phones", phones), ("words", words))}
    long = "and then the green bird sat by the old blue bin at nine " * 17  # live_cases' slow reader's sentence
    expected = {"timed": stage9[utt], "long": len(synth.from_text(long, "live").aam),
                "from_timing": lambda p, w: synth.from_phones(p, w, utt="live").aam}
    grid = away / "grid.wav"  # a GRID clip, where the corpus is here: the page aligns and plays it
    recording = (grid, "bin blue at f two now") if grid.is_file() else None
    figures = check_live(str(ROOT / ".venv/bin/vsynth"), away / "pkg", away, timed, std, expected, recording)
    print("live figures:", figures)
    _live_audio(away)


def _live_audio(away: Path) -> None:
    """The sound itself over the live WebSocket (issue 45). The synthetic corpus has no audio, so a
    tiny live acoustic model is trained at its rate on the sounds tests/test_acoustic.py makes (by
    the recipe's own steps), added to a copy of the package with its hashes, and served for real."""
    import hashlib
    import json
    import shutil

    import numpy as np
    import test_acoustic as ta
    from live_cases import check_live_audio

    from vsynth.acoustic.model import AcousticModel
    from vsynth.media import read_audio

    work = away / "acoustic"
    for name in ("steps", "utils", "local", "conf", "path.sh", "cmd.sh"):
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        if not (work / name).exists():
            (work / name).symlink_to(ROOT / name)
    ta._made_corpus(work, frame_rate=RATE, sizes=(16, 3, 1))
    ta._steps(work, ta.LIVE, "live")
    model_dir = work / "exp/acoustic_live"
    pkg = away / "pkg_audio"
    shutil.rmtree(pkg, ignore_errors=True)
    shutil.copytree(away / "pkg", pkg)
    manifest = json.loads((pkg / "manifest.json").read_text())
    (pkg / "acoustic/live").mkdir(parents=True)
    for f in ("best.pt", "stats.npz", "acoustic.json"):
        shutil.copyfile(model_dir / f, pkg / "acoustic/live" / f)
        manifest["files"][f"acoustic/live/{f}"] = hashlib.sha256((pkg / "acoustic/live" / f).read_bytes()).hexdigest()
    model = AcousticModel(model_dir)
    manifest["acoustic"] = {"live": {"live": True, "lookahead_ms": model.acoustic.total_lookahead_ms(
        model.net_config, model.rate)}}
    (pkg / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    samples = read_audio(sorted((work / "data/test/my wavs").glob("*.wav"))[0])
    std = np.sqrt(model.variances[: len(model.variances) // 3])
    figures = check_live_audio(str(ROOT / ".venv/bin/vsynth"), pkg, away, samples, model.trajectory(samples), std)
    print("live audio figures:", figures)


def _no_video_path(recipe: Path, env: dict) -> None:
    """A data dir of the test utterances with only text and phone timings (no video, no AAM track):
    labels, predicted DVs, inputs and synthesis give exactly the recipe's outputs, and render."""
    import kaldiio
    import numpy as np

    from vsynth.features.frames import ID_COLUMNS, NUMERIC_NAMES

    nv = recipe / "data/novideo"
    nv.mkdir()
    for f in ("text", "utt2spk", "spk2utt", "phones.ctm", "words.ctm"):
        shutil.copy(recipe / "data/test" / f, nv / f)
    for x in ("video", "feats"):  # the test set's own video and track are gone too
        (recipe / f"data/test/{x}.scp").rename(recipe / f"data/test/{x}.scp.hidden")
    steps = [
        "steps/make_labels.sh --dv-ctm none data/novideo exp/align/novideo exp/nv/labels_ph",
        "steps/predict_dvs.sh exp/nv/labels_ph exp/dvpred exp/nv/dvpred",
        "steps/make_labels.sh --dv-ctm exp/nv/dvpred/dv.ctm data/novideo exp/align/novideo exp/nv/labels",
        "steps/dump_features.sh data/novideo exp/nv/labels exp/dv exp/nv/dump/novideo",
        "steps/synth_dnn.sh --require-dvs true --name novideo exp/dnn_PHDV_matched_dnn_tiny exp/nv/dump novideo exp/dv",
        "steps/synth_dnn.sh --name novideo exp/dnn_D_dnn_tiny exp/nv/dump novideo exp/dv",
        "steps/render.sh data/novideo exp/dnn_PHDV_matched_dnn_tiny/synth/novideo/feats.scp exp/aam/model exp/nv/video",
    ]
    try:
        for cmd in steps:
            run(cmd, recipe, env=env)
        # The same inputs (checked bit for bit) and the same model give the same trajectories. Two
        # processes' float32 forward passes once differed by 6e-5 of the training deviation (one CI run
        # in three; not reproduced since), so the check allows 1e-3 of it: a wrong input moves a
        # trajectory by tenths of a deviation.
        for system, dump in (("PHDV_matched", "dump_dvpred"), ("D", "dump")):
            for f in ("ids", "numerics"):
                x = dict(kaldiio.load_scp(str(recipe / f"exp/nv/dump/novideo/{f}.scp")))
                y = dict(kaldiio.load_scp(str(recipe / f"{dump}/test/{f}.scp")))
                if system == "D":  # the PH inputs alone: oracle and predicted DVs differ
                    names = ID_COLUMNS if f == "ids" else NUMERIC_NAMES
                    keep = [i for i, n in enumerate(names) if not n.startswith(("dv", "syl_dv"))]
                    x, y = ({u: v[:, keep] for u, v in z.items()} for z in (x, y))
                assert sorted(x) == sorted(y) and all(np.array_equal(x[u], y[u]) for u in x), (system, f)
            a = dict(kaldiio.load_scp(str(recipe / f"exp/dnn_{system}_dnn_tiny/synth/novideo/feats.scp")))
            b = dict(kaldiio.load_scp(str(recipe / f"exp/dnn_{system}_dnn_tiny/synth/test/feats.scp")))
            assert sorted(a) == sorted(b)
            std = np.load(recipe / f"exp/dnn_{system}_dnn_tiny/stats.npz")["outputs_std"][:10]
            for utt in a:
                gap = np.abs(np.asarray(a[utt]) - np.asarray(b[utt])).max(0) / std
                assert gap.max() <= 1e-3, (system, utt, gap)
        assert len(list((recipe / "exp/nv/video").glob("*.mp4"))) == len(read_table(nv / "utt2spk"))
        # A phone-only and a DV system on the same phones in one work dir (stage 11 does this per
        # recognition mode): each keeps its own inputs, so that a rerun of either does nothing.
        sfp = "steps/synth_from_phones.sh --name nv data/novideo exp/align/novideo exp/nv/sfp"
        ph = f"{sfp.replace('--name', '--dvs none --name')} exp/dnn_D_seq_tiny"
        dv = f"{sfp} exp/dnn_PHDV_matched_dnn_tiny"
        for cmd in (ph, dv):
            run(cmd, recipe, env=env)
        for cmd in (ph, dv):
            again = run(cmd, recipe, env=env).stdout
            assert "redoing" not in again and "up to date" in again, (cmd, again[-1500:])
        assert (recipe / "exp/nv/sfp/dump_ph/nv/.done").is_file() and (recipe / "exp/nv/sfp/dump/nv/.done").is_file()
        # New data synthesised by trained systems with their trajectories kept apart (--synth-root):
        # each system under its own name there, nothing written into the systems' dirs.
        systems = ["exp/dnn_PHDV_matched_dnn_tiny", "exp/dnn_D_dnn_tiny"]
        before = {p for e in systems for p in (recipe / e).rglob("*")}
        run(f"{sfp.replace('--name nv ', '--synth-root exp/nv/systems --name nv2 ', 1)} {' '.join(systems)}", recipe,
            env=env)
        for e in systems:
            kept = dict(kaldiio.load_scp(str(recipe / f"exp/nv/systems/{e[8:]}/feats.scp")))
            there = dict(kaldiio.load_scp(str(recipe / f"{e}/synth/novideo/feats.scp")))
            std = np.load(recipe / f"{e}/stats.npz")["outputs_std"][:10]
            assert sorted(kept) == sorted(there), e
            assert max((np.abs(np.asarray(kept[u]) - there[u]).max(0) / std).max() for u in kept) <= 1e-3, e
        assert {p for e in systems for p in (recipe / e).rglob("*")} == before
        # A system trained without DVs asked for predicted DVs: a clear error, nothing written.
        bad = run(
            "steps/synth_dnn.sh --require-dvs true --name x exp/dnn_D_dnn_tiny exp/nv/dump novideo exp/dv",
            recipe,
            env=env,
            check=False,
        )
        assert bad.returncode != 0 and "trained without DV inputs" in bad.stderr + bad.stdout
        assert not (recipe / "exp/dnn_D_dnn_tiny/synth/x/.done").exists()
        # A phone sequence with no DV path (one frame, under the shortest DV's 40 ms): named, and the DVs
        # already written stay.
        short = recipe / "data/short"
        short.mkdir()
        utt = read_table(nv / "utt2spk")[0][0]
        (short / "text").write_text(f"{utt} a\n")
        (short / "utt2spk").write_text(f"{utt} {utt.split('-')[0]}\n")
        (short / "spk2utt").write_text(f"{utt.split('-')[0]} {utt}\n")
        (short / "phones.ctm").write_text(f"{utt} 1 0.00 {1 / RATE:.2f} ah\n")
        (short / "words.ctm").write_text(f"{utt} 1 0.00 {1 / RATE:.2f} a\n")
        run("steps/make_labels.sh --dv-ctm none data/short exp/align/short exp/nv/labels_short", recipe, env=env)
        before = (recipe / "exp/nv/dvpred/dv.ctm").read_text()
        fail = run("steps/predict_dvs.sh exp/nv/labels_short exp/dvpred exp/nv/dvpred", recipe, env=env, check=False)
        assert fail.returncode != 0
        assert f"utterance {utt}: no DV sequence covers its 1 frames" in fail.stdout + fail.stderr
        assert (recipe / "exp/nv/dvpred/dv.ctm").read_text() == before
    finally:
        for x in ("video", "feats"):
            (recipe / f"data/test/{x}.scp.hidden").rename(recipe / f"data/test/{x}.scp")


def test_python_lint():
    ruff = shutil.which("ruff") or str(ROOT / ".venv/bin/ruff")
    proc = subprocess.run([ruff, "check", "src", "tests"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_tools_set_their_thread_count_before_numpy_loads():
    """A tool that pins OMP_NUM_THREADS does so before anything that loads numpy: OpenBLAS reads it
    once, and another thread count sums in another order (the DV decoder then places a few
    boundaries elsewhere). Only standard-library imports may come before the setting."""
    import ast
    import sys

    pinned = 0
    for path in sorted((ROOT / "src/vsynth/bin").glob("*.py")):
        tree = ast.parse(path.read_text())
        for k, node in enumerate(tree.body):
            if "os.environ.setdefault(\"OMP_NUM_THREADS\"" in ast.unparse(node).replace("'", '"'):
                pinned += 1
                before = [n for n in tree.body[:k] if isinstance(n, (ast.Import, ast.ImportFrom))]
                names = [a.name for n in before if isinstance(n, ast.Import) for a in n.names]
                names += [n.module for n in before if isinstance(n, ast.ImportFrom)]
                assert all(m.split(".")[0] in sys.stdlib_module_names for m in names), (path.name, names)
    assert pinned >= 5
