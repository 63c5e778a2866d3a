"""The recipe as a user runs it: help, shellcheck, and stage windows on the synthetic corpus."""

import shutil
import subprocess
from pathlib import Path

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
    for n in range(12):
        assert any(line.strip().startswith(f"{n} ") for line in proc.stderr.splitlines()), n
    assert "--stop-stage <n>" in proc.stderr and "(100)" in proc.stderr


def _no_grid(recipe: Path) -> dict:
    """The environment of a recipe dir where GRID can neither be found nor fetched."""
    return {
        "GRID": str(recipe / "no-grid"),
        "GRID_MIRROR": str(recipe / "no-mirror"),
        "SYNTHETIC_CACHE": str(recipe / "cache"),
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
    previews = list((recipe / "cache").glob("*/preview.png"))
    assert len(previews) == 1 and previews[0].stat().st_size > 10000
    again = run(["./run.sh", "--stop-stage", "1", "--nj", "2", "--synthetic-num-utts", "12"], recipe, env=env)
    assert "already generated" in again.stdout and "nothing to do" in again.stdout
    # Asking for GRID while data/ holds the synthetic corpus stops, saying why.
    other = run(["./run.sh", "--stop-stage", "0", "--corpus", "grid"], recipe, env=env, check=False)
    assert other.returncode != 0 and "data/ holds the synthetic corpus" in other.stderr
    assert not (recipe / "data/test/wav.scp").exists()  # nothing of GRID was written over it
    # The corpus' old name is still accepted, with a deprecation message.
    old = run(["./run.sh", "--stop-stage", "0", "--corpus", "synth", "--synthetic-num-utts", "12"], recipe, env=env)
    assert "--corpus synth is deprecated" in old.stderr and "corpus: synthetic" in old.stdout


def test_synthetic_recipe_aam_stages(recipe):
    """Stages 0-3 on the synthetic corpus: the AAM is built from the corpus' own .pts files."""
    import kaldiio
    import numpy as np

    env = _no_grid(recipe)
    conf = str(ROOT / "tests/data/aam_tiny.yaml")
    proc = run(
        ["./run.sh", "--stop-stage", "3", "--nj", "2", "--synthetic-num-utts", "12", "--aam-conf", conf],
        recipe,
        env=env,
    )
    num_train = len(read_table(recipe / "data/train/utt2spk"))
    shipped = 3 * num_train  # three .pts per training utterance
    assert f"annotated {shipped}, selected 0, landmarked 0" in proc.stdout
    assert len(list((recipe / "exp/aam/landmarks").glob("*.pts"))) == shipped
    for x in ("train", "dev", "test"):
        d = recipe / "data" / x
        assert validate_data_dir(d).ok
        assert (d / "frame_rate").read_text().strip() == "100.0"
        feats = dict(kaldiio.load_scp(str(d / "feats.scp")))
        frames = dict(read_table(d / "utt2num_frames"))
        for utt, mat in feats.items():
            assert mat.shape == (int(frames[utt]), 10) and np.isfinite(mat).all()
    # The tracked landmarks follow the corpus' ground truth.
    corpus = Path((recipe / "data/local/synthetic/corpus_root").read_text().strip())
    lms = dict(kaldiio.load_scp(str(recipe / "exp/aam/track/test/landmarks.scp")))
    for utt, mat in lms.items():
        truth = np.load(corpus / "landmarks" / f"{utt}.npy")
        at_video_frames = mat.reshape(-1, 34, 2)[2::4][: len(truth)]  # 100 fps frame 4k + 2 ~ video frame k
        assert np.linalg.norm(at_video_frames - truth[: len(at_video_frames)], axis=2).mean() < 1.5
    assert (recipe / "exp/aam/report/test/RESULTS.md").is_file()
    again = run(["./run.sh", "--stage", "2", "--stop-stage", "3", "--nj", "2", "--aam-conf", conf], recipe, env=env)
    assert again.stdout.count("nothing to do") == 5  # model, three track sets, report
    # Other settings invalidate the cached per-utterance tracks (they are kept only to resume a killed run).
    key = (recipe / "exp/aam/track/test/cache_key").read_text()
    cached = sorted((recipe / "exp/aam/track/test").glob("job.*/utt/*.npz"))
    before = {p: p.stat().st_mtime_ns for p in cached}
    other = recipe / "other.yaml"
    other.write_text(f"base: {conf}\ntolerance: 0.05\n")  # a variant of the tiny settings
    run(["./run.sh", "--stage", "3", "--stop-stage", "3", "--nj", "2", "--aam-conf", str(other)], recipe, env=env)
    assert (recipe / "exp/aam/track/test/cache_key").read_text() != key
    assert all(p.stat().st_mtime_ns > before[p] for p in cached)


def test_synthetic_recipe_dv_label_feature_stages(recipe):
    """Stages 0-6 on the synthetic corpus: DVs, labels and feature archives fit together."""
    import json

    import kaldiio
    import numpy as np

    env = _no_grid(recipe)
    args = [
        "--nj",
        "2",
        "--synthetic-num-utts",
        "12",
        "--aam-conf",
        str(ROOT / "tests/data/aam_tiny.yaml"),
        "--dv-conf",
        str(ROOT / "tests/data/dv_tiny.yaml"),
    ]
    run(["./run.sh", "--stop-stage", "6", *args], recipe, env=env)
    for x in ("train", "dev", "test"):
        dv = (recipe / "data" / x / "dv.ctm").read_text().split("\n")
        assert all(line.split()[4].startswith("dv") for line in dv if line)
        labels = dict(read_table(recipe / "exp/labels" / x / "labels.scp"))
        utts = [k for k, _ in read_table(recipe / "data" / x / "utt2spk")]
        assert sorted(labels) == utts
        first = Path(labels[utts[0]]).read_text().splitlines()
        assert "/A:" in first[1] and "-dv" in first[1].split("/A:")[1].split("/B:")[0]
        ids = dict(kaldiio.load_scp(str(recipe / "dump" / x / "ids.scp")))
        outs = dict(kaldiio.load_scp(str(recipe / "dump" / x / "outputs.scp")))
        feats = dict(kaldiio.load_scp(str(recipe / "data" / x / "feats.scp")))
        for utt in utts:
            assert ids[utt].shape[0] == outs[utt].shape[0] == feats[utt].shape[0]
            assert outs[utt].shape[1] == 3 * feats[utt].shape[1]
            assert np.allclose(outs[utt][:, :10], feats[utt])
    stats = np.load(recipe / "dump/stats.npz")
    assert stats["outputs_mean"].shape == (30,) and (stats["outputs_std"] > 0).all()
    dims = json.loads((recipe / "exp/features/dims.json").read_text())
    assert dims["PH"]["dimension"] == 33 * 41 + 41 * 5 + 57 + 5 + 13
    assert dims["DV"]["dimension"] == 33 * 7 + 7 * 5 + 6 + 4 + 9
    again = run(["./run.sh", "--stage", "4", "--stop-stage", "6", *args], recipe, env=env)
    assert again.stdout.count("nothing to do") == 1 + 3 + 3 + 1
    # Stages 7-11 with tiny networks: training, synthesis, scores, figure, videos.
    dnn = ["--dnn-conf", str(ROOT / "tests/data/dnn_tiny.yaml"), "--dnn-systems", "PH DV PHDV"]
    proc = run(["./run.sh", "--stage", "7", "--stop-stage", "11", *args, *dnn], recipe, env=env)
    assert "HSMM baseline is not implemented yet" in proc.stdout
    # The networks learnt the mapping: each follows the reference far better than the training mean does.
    refs = dict(kaldiio.load_scp(str(recipe / "data/test/feats.scp")))
    mean_rmse = np.mean(
        [np.sqrt(((np.asarray(m)[:, :5] - stats["outputs_mean"][:5]) ** 2).mean(0)).mean() for m in refs.values()]
    )
    results = (recipe / "RESULTS.md").read_text()
    for system in ("PH", "DV", "PHDV"):
        scores = json.loads((recipe / "exp/results" / f"{system}.json").read_text())
        assert scores["utterances"] == len(refs) and scores["coefficients"] == 5
        assert scores["correlation"]["mean"] > 0.5, (system, scores["correlation"])
        assert scores["rmse"]["mean"] < 0.8 * mean_rmse, (system, scores["rmse"], mean_rmse)
        assert f"| {system} | {scores['correlation']['mean']:.3f} (" in results  # the table shows these scores
        assert (recipe / f"exp/dnn_{system}_dnn_tiny/curve.png").is_file()
    assert (recipe / "exp/results/figure1.png").stat().st_size > 10000
    videos = sorted((recipe / "exp/results/video").glob("*.mp4"))
    assert len(videos) == len(read_table(recipe / "data/test/utt2spk"))
    assert (recipe / "exp/results/contact_sheet.png").is_file()


def test_python_lint():
    ruff = shutil.which("ruff") or str(ROOT / ".venv/bin/ruff")
    proc = subprocess.run([ruff, "check", "src", "tests"], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
