"""The bad-input and fault suite (issue 18): every case checks that the message names the culprit,
that the documented rule holds (skip and name under the 95% rule, or stop), and that nothing
already written is lost or marked done when it is not.

Most cases run on a copy of one small synthetic recipe built through stage 7, the feature archives
(12 utterances, the tiny AAM, DV and DV predictor settings); each test gets the recipe back as it
was built, at the same path, so that the completion markers (which record paths) still hold.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, link_recipe, run

from vsynth.utils.fileio import read_table

PY = str(ROOT / ".venv/bin/python")
TINY = {"aam": "aam_tiny.yaml", "dv": "dv_tiny.yaml", "dvpred": "dvpred_tiny.yaml", "dnn": "dnn_tiny.yaml"}


def _env(recipe: Path) -> dict:
    return {
        "GRID": "",  # unset: the default downloads/grid, absent in a fresh recipe dir
        "GRID_DOWNLOAD": "false",  # and not fetched (this machine is offline: no 3 s attempt per run)
        "GRID_MIRROR": str(recipe / "no-mirror"),
        "SYNTHETIC_CACHE": str(recipe / "cache"),
    }


def _stage_args() -> list[str]:
    return ["--nj", "2", "--synthetic-num-utts", "12", "--aam-conf", "my/aam.yaml", "--dv-conf", "my/dv.yaml",
            "--dvpred-conf", "my/dvpred.yaml"]


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("reliability")
    recipe = link_recipe(base / "recipe")
    (recipe / "my").mkdir()
    for name, tiny in TINY.items():  # copies the tests may edit, on the shipped configs
        text = (ROOT / "tests/data" / tiny).read_text().replace("base: ../../conf/", f"base: {ROOT}/conf/")
        (recipe / "my" / f"{name}.yaml").write_text(text)
    run(["./run.sh", "--stop-stage", "7", *_stage_args()], recipe, env=_env(recipe))
    pristine = base / "pristine"
    shutil.copytree(recipe, pristine, symlinks=True)
    return recipe, pristine


@pytest.fixture
def r6(built) -> Path:
    """The recipe through stage 7, as built (same path, same file times)."""
    recipe, pristine = built
    shutil.rmtree(recipe)
    shutil.copytree(pristine, recipe, symlinks=True)
    return recipe


def sh(recipe: Path, cmd, check: bool = False, **kw) -> subprocess.CompletedProcess:
    return run(cmd, recipe, check=check, env=_env(recipe), **kw)


def one_line_error(proc: subprocess.CompletedProcess, *culprits: str) -> str:
    """The run failed with a message naming every culprit, and no traceback reached the user."""
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out
    for c in culprits:
        assert c in out, f"{c!r} not named in:\n{out}"
    assert "Traceback (most recent call last)" not in out, out
    return out


def refused(proc: subprocess.CompletedProcess, *culprits: str) -> str:
    """A step refused (exit 3) with one line naming the culprits, before any work (the chain of stamps)."""
    out = one_line_error(proc, "refusing to run", *culprits)
    assert proc.returncode == 3, out
    return out


def adopt(recipe: Path, *paths: str) -> None:
    """Take files made in place of a stage's outputs as sources (python -m vsynth.bin.stamp forget)."""
    out = sh(recipe, [PY, "-m", "vsynth.bin.stamp", "forget", *paths], check=True).stdout
    assert out.count("forgotten") == len(paths), out


def unchained(recipe: Path, cmd, **kw) -> subprocess.CompletedProcess:
    """One step tried on inputs made by hand, its own marker checked alone (VSYNTH_CHECK_CHAIN=false):
    what the stages before it say about those inputs is the chain's business, tested apart."""
    return run(cmd, recipe, env=_env(recipe) | {"VSYNTH_CHECK_CHAIN": "false"}, **kw)


def _bytes(paths) -> dict:
    """Each file's SHA-256: equal dicts are equal bytes, and a failing comparison prints hashes, not a
    byte diff that pytest would take minutes to compute."""
    return {str(p): _sha(p) for p in paths}


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _utts(data: Path) -> list[str]:
    return [k for k, _ in read_table(data / "utt2spk")]


def _write_raw_ark(path: Path, items) -> None:
    """An archive written around vsynth's checks (as a foreign tool or a bug would)."""
    import kaldiio

    with kaldiio.WriteHelper(f"ark,scp:{path}.ark,{path}.scp") as w:
        for utt, mat in items:
            w(utt, mat)


# ---------------------------------------------------------------------------------------------
# Settings files


def test_yaml_scientific_notation_types_ranges_and_syntax(tmp_path):
    from vsynth.dnn.train import load_dnn_config
    from vsynth.utils.config import ConfigError

    base = f"base: {ROOT}/conf/dnn/default.yaml\n"
    sci = tmp_path / "sci.yaml"
    sci.write_text(base + "learning_rate: 5e-2\nmin_delta: 1E-4\n")
    c = load_dnn_config(sci)
    assert c.learning_rate == 0.05 and c.min_delta == 1e-4  # YAML 1.1 would give the strings
    cases = {
        "hidden_units: many\n": "setting 'hidden_units' must be of type int, got 'many' (str)",
        "dropout: 1.5\n": "setting 'dropout' must lie in [0, 1), got 1.5",
        "learning_rate: -0.1\n": "setting 'learning_rate' must lie in (0, inf), got -0.1",
        "batch_size: true\n": "setting 'batch_size' must be of type int, got True (bool)",
        "hidden_unit: 64\n": "unknown setting(s) hidden_unit",
        "dropout: [0.1\n": "line 3 not valid YAML",
    }
    for text, message in cases.items():
        bad = tmp_path / "bad.yaml"
        bad.write_text(base + text)
        with pytest.raises(ConfigError) as e:
            load_dnn_config(bad)
        assert str(e.value).startswith(f"{bad}:") and message in str(e.value), str(e.value)


def test_a_bad_config_stops_a_tool_before_any_work_with_one_line(r6):
    bad = r6 / "my/bad_dnn.yaml"
    bad.write_text(f"base: {ROOT}/conf/dnn/default.yaml\nmomentum: 1.2\n")
    proc = sh(r6, ["steps/train_dnn.sh", "D", str(bad), "dump", "exp/dv", "exp/dnn_bad"])
    one_line_error(proc, str(bad), "'momentum' must lie in [0, 1), got 1.2")
    assert not (r6 / "exp/dnn_bad/.done").exists() and not list((r6 / "exp/dnn_bad").glob("*.pt"))


def test_a_feature_system_file_is_checked(r6):
    (r6 / "myfeatures").mkdir()
    (r6 / "myfeatures/X.yaml").write_text("groups: [ph_window, no_such_group]\n")
    (r6 / "myfeatures/Y.yaml").write_text("group: [ph_window]\n")
    for system, message in (("X", "unknown feature group(s) no_such_group"), ("Y", "unknown setting(s) group")):
        proc = sh(r6, ["steps/train_dnn.sh", "--features-dir", "myfeatures", system, "my/dnn.yaml", "dump", "exp/dv",
                       f"exp/dnn_{system}"])
        one_line_error(proc, f"myfeatures/{system}.yaml", message)
        assert not (r6 / f"exp/dnn_{system}/.done").exists()


# ---------------------------------------------------------------------------------------------
# Archives and streams


def test_non_finite_features_are_skipped_and_named_under_the_95_percent_rule(r6):
    import kaldiio

    data = r6 / "data/train"
    feats = {k: np.asarray(v) for k, v in kaldiio.load_scp(str(data / "feats.scp")).items()}
    victim = sorted(feats)[1]
    feats[victim] = feats[victim].copy()
    feats[victim][5, 2] = np.nan
    _write_raw_ark(r6 / "nan_feats", sorted(feats.items()))
    shutil.copy(r6 / "nan_feats.scp", data / "feats.scp")
    dump = ["steps/dump_features.sh", "data/train", "exp/labels/train", "exp/dv", "dump/train"]
    refused(sh(r6, dump), "stage 3", "data/train/feats.scp", "./run.sh --stage 3")  # not what stage 3 wrote
    adopt(r6, "data/train/feats.scp")
    refused(sh(r6, dump), "stage 4", "data/train/feats.scp")  # the DV model was learnt on the old features
    proc = unchained(r6, dump, check=False)  # 1 of 10 bad: under 95%, the stage stops
    one_line_error(proc, f"skipping {victim}", "non-finite values (NaN or inf) at frame 5", "fewer than 95%")
    assert not (r6 / "dump/train/.done").exists()
    relaxed = unchained(r6, ["steps/dump_features.sh", "--min-fraction", "0.8", *dump[1:]], check=True)
    assert f"skipping {victim}" in relaxed.stdout + relaxed.stderr and (r6 / "dump/train/.done").is_file()
    assert victim not in dict(read_table(r6 / "dump/train/ids.scp"))


def test_non_finite_training_targets_stop_the_trainer_naming_the_frame(r6):
    import kaldiio

    outs = {k: np.array(v) for k, v in kaldiio.load_scp(str(r6 / "dump/train/outputs.scp")).items()}
    victim = sorted(outs)[0]
    outs[victim][7, 0] = np.inf
    _write_raw_ark(r6 / "dump/train/outputs_inf", sorted(outs.items()))
    shutil.copy(r6 / "dump/train/outputs_inf.scp", r6 / "dump/train/outputs.scp")
    train = ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_PH"]
    refused(sh(r6, train), "stage 7", "dump/train/outputs.scp")
    adopt(r6, "dump/train/outputs.scp")
    proc = unchained(r6, train, check=False)
    one_line_error(proc, "dump/train/outputs.scp", f"utterance {victim}", "at frame 7")
    assert not (r6 / "exp/dnn_PH/.done").exists() and not (r6 / "exp/dnn_PH/best.pt").exists()


def test_a_diverging_trainer_fails_and_keeps_no_model(r6):
    (r6 / "my/wild.yaml").write_text(f"base: {r6}/my/dnn.yaml\nlearning_rate: 1e12\nmomentum: 0.99\n")
    proc = sh(r6, ["steps/train_dnn.sh", "D", "my/wild.yaml", "dump", "exp/dv", "exp/dnn_wild"])
    one_line_error(proc, "exp/dnn_wild", "loss is")
    assert not (r6 / "exp/dnn_wild/.done").exists() and not (r6 / "exp/dnn_wild/best.pt").exists()


def test_a_truncated_archive_names_the_scp_the_utterance_and_the_file(r6):
    data = r6 / "data/train"
    rows = read_table(data / "feats.scp")
    ark = rows[-1][1].rsplit(":", 1)[0]
    short = r6 / "short.ark"
    shutil.copy(ark, short)
    with open(short, "r+b") as f:
        f.truncate(short.stat().st_size - 200)
    (data / "feats.scp").write_text("".join(f"{u} {v.replace(ark, str(short))}\n" for u, v in rows))
    dv = ["steps/dv_train.sh", "--dv-config", "my/dv.yaml", "data/train", "exp/dv", "data/dev", "data/test"]
    refused(sh(r6, dv), "stage 3", "data/train/feats.scp")
    adopt(r6, "data/train/feats.scp")
    proc = sh(r6, dv)
    one_line_error(proc, "data/train/feats.scp", f"utterance {rows[-1][0]}", str(short), "truncated or corrupt")
    assert not (r6 / "exp/dv/.done").exists()
    assert (r6 / "exp/dv/dv_model.npz").is_file()  # the model of the last good run is still there


def test_a_stream_of_the_wrong_dimension_is_refused_at_read_time(r6):
    data = r6 / "data/train"
    shutil.copy(r6 / "exp/aam/track/train/landmarks.scp", data / "feats.scp")  # 68 numbers a frame, not 10
    adopt(r6, "data/train/feats.scp")
    utt = _utts(data)[0]
    for cmd, done in (
        (["steps/dv_train.sh", "--dv-config", "my/dv.yaml", "data/train", "exp/dv"], "exp/dv/.done"),
        (["steps/dump_features.sh", "data/train", "exp/labels/train", "exp/dv", "dump/train"], "dump/train/.done"),
    ):
        (r6 / done).unlink()
        proc = unchained(r6, cmd, check=False)
        one_line_error(proc, "data/train/feats.scp", utt, "expected 10 dimensions per frame", "x68 matrix")
        assert not (r6 / done).exists()
    proc = sh(r6, ["utils/validate_data_dir.sh", "data/train"])
    one_line_error(proc, "expected 10 dimensions per frame")


def test_a_pose_of_the_wrong_dimension_is_refused_by_the_renderer(r6):
    import json

    js = r6 / "exp/aam/model/background.json"
    info = json.loads(js.read_text())
    info["pose"] = info["pose"][:3]
    js.write_text(json.dumps(info))
    render = ["steps/render.sh", "data/test", "data/test/feats.scp", "exp/aam/model", "exp/video"]
    refused(sh(r6, render), "stage 2", "exp/aam/model/background.json")
    adopt(r6, "exp/aam/model/background.json")
    proc = sh(r6, render)
    one_line_error(proc, str(js.relative_to(r6)), "'pose' must be 4 finite numbers")
    assert not (r6 / "exp/video/.done").exists() and not list((r6 / "exp/video").glob("*.mp4"))


def test_non_utf8_text_is_named_by_file_and_line(r6):
    text = r6 / "data/train/text"
    lines = text.read_bytes().splitlines(keepends=True)
    lines[1] = lines[1].replace(b" ", b" \xff", 1)
    text.write_bytes(b"".join(lines))
    for cmd in (["utils/validate_data_dir.sh", "data/train"], ["utils/fix_data_dir.sh", "data/train"]):
        one_line_error(sh(r6, cmd), "data/train/text:2: not UTF-8 text")
    assert text.read_bytes() == b"".join(lines)  # fix_data_dir stopped before writing


def test_fix_data_dir_removes_what_it_reports(tmp_path):
    from vsynth.data.datadir import fix_data_dir, validate_data_dir

    d = tmp_path / "d"
    d.mkdir()
    (d / "utt2spk").write_text("s1-a s1\ns1-b s1\ns1-b s1\ns1-c s1\n")  # s1-b twice, the same line
    (d / "text").write_text("s1-a one\ns1-b two\ns1-c three\ns1-c other\n")  # s1-c twice, two values
    (d / "video.scp").write_text("s1-a /a.mp4\ns1-b /b.mp4\ns1-c /c.mp4\n")
    (d / "spk2utt").write_text("s1 s1-a s1-b s1-c\n")
    said = []
    kept, removed = fix_data_dir(d, log=said.append)
    assert (kept, removed) == (2, 1)
    assert [k for k, _ in read_table(d / "utt2spk")] == ["s1-a", "s1-b"]  # the duplicate is gone
    assert "s1-c" in said[0] and "different values" in said[0]
    assert validate_data_dir(d, check_files=False).ok


# ---------------------------------------------------------------------------------------------
# Stale outputs: caches and up-to-date checks keyed on what the outputs depend on


def _track(recipe: Path, x: str = "train") -> subprocess.CompletedProcess:
    return sh(recipe, ["steps/aam_track.sh", "--nj", "2", "--aam-config", "my/aam.yaml", f"data/{x}", "exp/aam/model",
                       f"exp/aam/track/{x}"], check=True)


def _feats(recipe: Path, x: str = "train") -> dict:
    import kaldiio

    return {k: np.asarray(v) for k, v in kaldiio.load_scp(str(recipe / "data" / x / "feats.scp")).items()}


def test_the_track_cache_follows_the_video_not_the_utterance_id(r6):
    data = r6 / "data/train"
    utts = _utts(data)
    before = _feats(r6)
    videos = dict(read_table(data / "video.scp"))
    a, b = utts[0], utts[1]
    # Point the first utterance at the second's video; remove the marker as a killed run would.
    (data / "video.scp").write_text("".join(f"{u} {videos[b] if u == a else videos[u]}\n" for u in utts))
    caches = {p: p.stat().st_mtime_ns for p in (r6 / "exp/aam/track/train").glob("job.*/utt/*.npz")}
    proc = _track(r6)
    assert "redoing: input data/train/video.scp changed" in proc.stdout
    after = _feats(r6)
    assert np.array_equal(after[a], before[b]) and not np.array_equal(after[a], before[a])
    assert all(np.array_equal(after[u], before[u]) for u in utts[1:])
    retracked = [p for p, t in caches.items() if p.stat().st_mtime_ns != t]
    assert [p.stem for p in retracked] == [a]  # only the changed one was tracked again


def test_a_video_changed_in_place_after_a_finished_stage_is_tracked_again(r6):
    test, train = (_utts(r6 / "data" / x) for x in ("test", "train"))
    videos = dict(read_table(r6 / "data/test/video.scp")) | dict(read_table(r6 / "data/train/video.scp"))
    before = _feats(r6, "train")
    shutil.copyfile(videos[train[1]], videos[test[0]])  # same path, other content
    proc = sh(r6, ["steps/aam_track.sh", "--nj", "1", "--aam-config", "my/aam.yaml", "data/test", "exp/aam/model",
                   "exp/aam/track/test"], check=True)
    assert "redoing: input data/test/video.scp changed" in proc.stdout  # the scp's files count
    assert np.array_equal(_feats(r6, "test")[test[0]], before[train[1]])
    again = sh(r6, ["steps/aam_track.sh", "--nj", "1", "--aam-config", "my/aam.yaml", "data/test", "exp/aam/model",
                    "exp/aam/track/test"], check=True)
    assert "nothing to do" in again.stdout
    # A training video changed in place: the AAM was built from it, so tracking refuses until stage 2 is rerun.
    shutil.copyfile(videos[train[1]], videos[train[0]])
    refused(sh(r6, ["steps/aam_track.sh", "--nj", "2", "--aam-config", "my/aam.yaml", "data/train", "exp/aam/model",
                    "exp/aam/track/train"]), "stage 2", "exp/aam/model/video.scp", "./run.sh --stage 2")


def test_comments_in_a_config_do_not_count_its_values_do(r6):
    dv = ["steps/dv_train.sh", "--dv-config", "my/dv.yaml", "data/train", "exp/dv", "data/dev", "data/test"]
    conf = r6 / "my/dv.yaml"
    conf.write_text("# a new comment\n" + conf.read_text() + "# another\n")
    assert "nothing to do" in sh(r6, dv, check=True).stdout
    model = (r6 / "exp/dv/dv_model.npz").read_bytes()
    conf.write_text(conf.read_text() + "seed: 7\n")
    proc = sh(r6, dv, check=True)
    assert "redoing: input my/dv.yaml changed" in proc.stdout
    assert (r6 / "exp/dv/dv_model.npz").read_bytes() != model


def test_a_checkpoint_is_resumed_only_on_the_inputs_it_was_trained_on(r6):
    """The issue's case: new DV settings, stages 4-7 rerun, then stage 8 must not resume the old model."""
    train = ["steps/train_dnn.sh", "PHDV", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_PHDV"]
    sh(r6, train, check=True)
    old_best = (r6 / "exp/dnn_PHDV/best.pt").read_bytes()
    (r6 / "exp/dnn_PHDV/.done").unlink()  # as a killed run leaves it: checkpoints, no marker
    conf = r6 / "my/dv.yaml"
    conf.write_text(conf.read_text() + "seed: 3\n")
    sh(r6, ["./run.sh", "--stage", "4", "--stop-stage", "7", *_stage_args()], check=True)
    proc = sh(r6, train, check=True)
    log = (r6 / "exp/dnn_PHDV/log/train.log").read_text()
    assert "not resuming from" in log and "trained on other inputs" in log and "train/ids.scp" in log, log
    assert "resuming from" not in log.replace("not resuming from", "")
    assert (r6 / "exp/dnn_PHDV/best.pt").read_bytes() != old_best and proc.returncode == 0


def test_synthesis_depends_on_the_statistics_and_dv_model_it_reads(r6):
    sh(r6, ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_PH"], check=True)
    synth = ["steps/synth_dnn.sh", "exp/dnn_PH", "dump", "test", "exp/dv"]
    sh(r6, synth, check=True)
    assert "nothing to do" in sh(r6, synth, check=True).stdout
    stats = np.load(r6 / "exp/dnn_PH/stats.npz")
    changed = {k: stats[k] * (1.5 if k == "outputs_std" else 1) for k in stats.files}
    with open(r6 / "exp/dnn_PH/stats.npz", "wb") as f:
        np.savez(f, **changed)
    refused(sh(r6, synth), "exp/dnn_PH/stats.npz", "steps/train_dnn.sh D my/dnn.yaml dump exp/dv exp/dnn_PH")
    adopt(r6, "exp/dnn_PH/stats.npz")  # on purpose: synthesis takes it as it is now
    proc = sh(r6, synth, check=True)
    assert "redoing: input exp/dnn_PH/stats.npz changed" in proc.stdout


# ---------------------------------------------------------------------------------------------
# Killed runs resume to byte-identical outputs


def _start(recipe: Path, cmd: list[str]) -> subprocess.Popen:
    env = dict(os.environ, **_env(recipe))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env["PATH"]
    # SIGINT as from a terminal: a suite run in the background (nohup, &) has it ignored, which its
    # children inherit (Python then installs no handler for it, and a shell cannot trap it)
    return subprocess.Popen(cmd, cwd=recipe, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _kill_when(proc: subprocess.Popen, ready, timeout: float = 120, poll: float = 0.05, may_finish=False,
               sig=signal.SIGKILL) -> bool:
    """Kill the run (its whole process group, -9 or ``sig``) once ``ready()``; returns whether it was
    killed (False only where ``may_finish`` and the run ended first)."""
    t0 = time.time()
    while not ready():
        if proc.poll() is not None:
            assert may_finish, "the run ended before the kill point"
            return False
        assert time.time() - t0 < timeout, "kill point never reached"
        time.sleep(poll)
    os.killpg(proc.pid, sig)
    proc.wait()
    return True


def test_stage_3_killed_twice_resumes_to_the_same_bytes(r6):
    exp = r6 / "exp/aam/track/train"
    outputs = [*exp.glob("job.*/*.ark"), r6 / "data/train/feats.scp"]
    reference = _bytes(outputs)
    data_before = _bytes([r6 / "data/train/feats.scp", r6 / "data/train/frame_rate"])
    for job in exp.glob("job.*"):
        shutil.rmtree(job / "utt")
    cmd = ["steps/aam_track.sh", "--nj", "2", "--aam-config", "my/aam.yaml", "data/train", "exp/aam/model", str(exp)]
    (exp / ".done").unlink()
    for point in (1, 4):  # utterances tracked when the run is killed
        _kill_when(_start(r6, cmd), lambda: len(list(exp.glob("job.*/utt/*.npz"))) >= point)
        assert not (exp / ".done").exists()
        assert _bytes(data_before) == data_before  # the data dir is as it was
    sh(r6, cmd, check=True)
    assert _bytes(outputs) == reference and (exp / ".done").is_file()


def test_stage_6_killed_at_several_points_redoes_to_the_same_bytes(r6):
    d = r6 / "dump/train"
    outputs = [d / f"{n}.{e}" for n in ("ids", "numerics", "outputs") for e in ("ark", "scp")]
    reference = _bytes(outputs)
    cmd = ["steps/dump_features.sh", "data/train", "exp/labels/train", "exp/dv", "dump/train"]
    (d / ".done").unlink()
    t_ids = (d / "ids.scp").stat().st_mtime_ns
    points = (
        lambda: (d / "log/dump.log").is_file(),  # the dump has started, nothing written yet
        lambda: (d / "ids.scp").stat().st_mtime_ns != t_ids,  # the inputs written, the outputs not yet
    )
    killed = [_kill_when(_start(r6, cmd), point, poll=0.002, may_finish=k > 0) for k, point in enumerate(points)]
    assert killed[0] and not (d / ".done").exists()
    sh(r6, cmd, check=True)
    assert _bytes(outputs) == reference and (d / ".done").is_file()


def test_stage_7_killed_after_epochs_resumes_to_the_same_model(r6):
    ref = ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_ref"]
    sh(r6, ref, check=True)
    exp = r6 / "exp/dnn_k"
    cmd = ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", str(exp)]
    for epoch in (2, 4):
        _kill_when(_start(r6, cmd), lambda: (exp / f"epoch-{epoch}.pt").is_file())
        assert not (exp / ".done").exists()
    sh(r6, cmd, check=True)
    log = (exp / "log/train.log").read_text()
    assert "resuming from" in log and "not resuming" not in log
    ref_dir = r6 / "exp/dnn_ref"
    assert _sha(exp / "best.pt") == _sha(ref_dir / "best.pt")
    import json

    history, ref_history = (json.loads((e / "history.json").read_text()) for e in (exp, ref_dir))
    assert history["dev"] == ref_history["dev"] and history["train"] == ref_history["train"]


# ---------------------------------------------------------------------------------------------
# Faults of the machine: full disk, read-only dir, concurrent runs


def _small_fs(path: Path, size: str) -> bool:
    """Mount a small tmpfs at ``path`` (True), or False where mounting is not possible."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_a_full_disk_leaves_the_old_outputs_and_no_marker(r6):
    full = r6 / "full"
    mounted = _small_fs(full, "64k")
    try:
        # A data dir on the small disk, as stage 3 left it; the disk then fills up.
        data = full / "test"
        shutil.copytree(r6 / "data/test", data, ignore=shutil.ignore_patterns("split*", ".backup"))
        before = _bytes(p for p in data.iterdir() if p.is_file() and p.name != ".lock")
        if mounted:
            try:
                with open(full / "filler", "wb", buffering=0) as f:  # fill the disk
                    while True:
                        f.write(b"\0" * 4096)
            except OSError:
                pass
            prefix = []
        else:  # no mounting here: a file size limit makes the same write errors (EFBIG)
            prefix = ["bash", "-c", 'ulimit -f 1 && exec "$@"', "--"]
        (r6 / "exp/aam/track/test/.done").unlink()
        track = [*prefix, "steps/aam_track.sh", "--nj", "2", "--aam-config", "my/aam.yaml", str(data), "exp/aam/model",
                 "exp/aam/track/test"]
        proc = sh(r6, track)
        out = one_line_error(proc)
        assert "No space left on device" in out or "File too large" in out or "disk full" in out, out
        assert _bytes(before) == before  # feats.scp, frame_rate ... as they were: nothing half-written
        assert not (r6 / "exp/aam/track/test/.done").exists()
        assert not [p for p in data.iterdir() if ".tmp" in p.name]
    finally:
        if mounted:
            _umount(full)


def test_a_python_writer_on_a_full_disk_names_the_file(tmp_path):
    full = tmp_path / "full"
    mounted = _small_fs(full, "16k")
    try:
        scp = full / "x.scp"
        scp.write_text("old\n") if mounted else None
        code = (
            "import numpy as np; from vsynth.utils.kaldi_io import write_ark; "
            f"write_ark({str(full / 'x')!r}, [('s1-a', np.zeros((4000, 30), np.float32))])"
        )
        cmd = [PY, "-c", f"from vsynth.utils.cli import run_main; run_main(lambda argv=None: exec({code!r}))"]
        if not mounted:
            cmd = ["bash", "-c", 'ulimit -f 16 && exec "$@"', "--", *cmd]
        proc = run(cmd, tmp_path, check=False)
        out = one_line_error(proc, str(full / "x.ark"))
        assert "No space left on device writing" in out or "File too large writing" in out
        assert not [p for p in full.iterdir() if ".tmp" in p.name]
        if mounted:
            assert scp.read_text() == "old\n"
    finally:
        if mounted:
            _umount(full)


def test_a_read_only_output_dir_is_one_clear_line(r6):
    ro = r6 / "ro"
    ro.mkdir()
    shutil.copytree(r6 / "data/test", ro / "test")
    if os.geteuid() == 0:
        if subprocess.run(["mount", "--bind", "-o", "ro", str(ro), str(ro)], capture_output=True).returncode:
            pytest.skip("running as root where no read-only mount can be made")
        subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)], capture_output=True)
    else:
        for p in [ro, *ro.rglob("*")]:
            p.chmod(0o555 if p.is_dir() else 0o444)
    try:
        proc = sh(r6, ["steps/aam_track.sh", "--aam-config", "my/aam.yaml", "ro/test", "exp/aam/model", "exp/ro_track"])
        out = one_line_error(proc, "ro/test")
        assert "Read-only file system" in out or "Permission denied" in out or "read-only" in out
        assert not (r6 / "exp/ro_track/.done").exists()
    finally:
        if os.geteuid() == 0:
            _umount(ro)


def test_two_concurrent_runs_of_a_step_on_one_dir_refuse_cleanly(r6):
    (r6 / "exp/aam/track/train/.done").unlink()
    for job in (r6 / "exp/aam/track/train").glob("job.*"):
        shutil.rmtree(job / "utt")
    cmd = ["steps/aam_track.sh", "--nj", "2", "--aam-config", "my/aam.yaml", "data/train", "exp/aam/model",
           "exp/aam/track/train"]
    first = _start(r6, cmd)
    lock = r6 / "exp/aam/track/train/.lock"
    t0 = time.time()
    while not (lock.is_file() and lock.read_text().startswith(f"pid {first.pid}:")):  # the build's run left one
        assert time.time() - t0 < 60 and first.poll() is None
        time.sleep(0.05)
    second = sh(r6, cmd)
    assert first.poll() is None  # the two overlapped
    one_line_error(second, "exp/aam/track/train is in use by another run", "steps/aam_track.sh")
    assert first.wait(timeout=300) == 0
    keys = [k for k, _ in read_table(r6 / "data/train/feats.scp")]
    assert keys == sorted(set(keys)) == _utts(r6 / "data/train")  # no duplicate, nothing lost
    assert (r6 / "exp/aam/track/train/.done").is_file()


def test_two_concurrent_recipe_runs_refuse_cleanly(r6):
    (r6 / "exp/aam/track/train/.done").unlink()  # stage 3 tracks the training set again: a long run
    for job in (r6 / "exp/aam/track/train").glob("job.*"):
        shutil.rmtree(job / "utt")
    first = _start(r6, ["./run.sh", "--stage", "3", "--stop-stage", "3", *_stage_args()])
    lock = r6 / "exp/.lock"
    t0 = time.time()
    while not (lock.is_file() and lock.read_text().startswith(f"pid {first.pid}:")):  # the build's run left one
        assert time.time() - t0 < 60 and first.poll() is None
        time.sleep(0.05)
    second = sh(r6, ["./run.sh", "--stage", "5", "--stop-stage", "5", *_stage_args()])
    assert first.poll() is None  # the two overlapped
    one_line_error(second, "exp is in use by another run", "./run.sh")
    assert first.wait(timeout=300) == 0 and (r6 / "exp/aam/track/train/.done").is_file()


# ---------------------------------------------------------------------------------------------
# Missing and damaged files, verified markers, where tracebacks go


def test_a_missing_input_is_named_and_nothing_is_marked(r6):
    (r6 / "data/dev/phones.ctm").unlink()
    proc = sh(r6, ["steps/make_labels.sh", "data/dev", "exp/align/dev", "exp/labels/dev_again"])
    one_line_error(proc, "data/dev/phones.ctm")
    assert not (r6 / "exp/labels/dev_again/.done").exists()
    proc = sh(r6, [PY, "-m", "vsynth.bin.dnn_synth", "exp/none", "dump", "test", "none", "exp/none_out"])
    one_line_error(proc, "exp/none")


def test_an_empty_frame_rate_is_named(r6):
    (r6 / "data/train/frame_rate").write_text("")
    one_line_error(sh(r6, ["utils/validate_data_dir.sh", "data/train"]), "data/train/frame_rate")
    (r6 / "dump/train/.done").unlink()
    dump = ["steps/dump_features.sh", "data/train", "exp/labels/train", "exp/dv", "dump/train"]
    refused(sh(r6, dump), "stage 3", "data/train/frame_rate")
    adopt(r6, "data/train/frame_rate")
    proc = sh(r6, dump)
    one_line_error(proc, "data/train/frame_rate", "expected one positive number")
    assert not (r6 / "dump/train/.done").exists()


def test_a_marker_is_never_written_over_incomplete_outputs(r6):
    scp = r6 / "dump/train/ids.scp"
    ark = read_table(scp)[-1][1].rsplit(":", 1)[0]
    with open(ark, "r+b") as f:
        f.truncate(Path(ark).stat().st_size // 2)
    proc = sh(r6, ["utils/mark_done.sh", "--output", str(scp), "dump/train/.done2", "data/train/text"])
    one_line_error(proc, ark, str(scp), "is cut short")
    assert not (r6 / "dump/train/.done2").exists()
    ark = read_table(r6 / "dump/test/ids.scp")[-1][1].rsplit(":", 1)[0]
    # The finished stage itself notices its outputs are gone.
    Path(ark).unlink()
    dump = ["steps/dump_features.sh", "--outputs", "false", "data/test", "exp/labels/test", "exp/dv", "dump/test"]
    proc = sh(r6, dump)
    assert "redoing: it wrote dump/test/ids.scp, which was changed or damaged" in proc.stdout and proc.returncode == 0


def test_a_damaged_model_file_is_one_line(r6):
    sh(r6, ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_PH"], check=True)
    best = r6 / "exp/dnn_PH/best.pt"
    best.write_bytes(best.read_bytes()[:500])
    synth = ["steps/synth_dnn.sh", "exp/dnn_PH", "dump", "test", "exp/dv"]
    refused(sh(r6, synth), "exp/dnn_PH/best.pt", "damaged")
    adopt(r6, "exp/dnn_PH/best.pt")
    proc = sh(r6, synth)
    one_line_error(proc, "exp/dnn_PH/best.pt", "not a readable checkpoint")
    assert not (r6 / "exp/dnn_PH/synth/test/.done").exists()


def test_an_expected_failure_keeps_its_traceback_in_the_log_not_on_screen(r6):
    bad = r6 / "my/bad_aam.yaml"
    bad.write_text(f"base: {ROOT}/conf/aam.yaml\nmargin: [1]\n")
    proc = sh(r6, ["utils/run_local.sh", "JOB=1:1", "exp/log/bad.JOB.log", PY, "-m", "vsynth.bin.aam_track", "--config",
                   str(bad), "exp/aam/model/aam.npz", "data/test/video.scp", "exp/bad_track"])
    one_line_error(proc, "setting 'margin' must be of type float")
    log = (r6 / "exp/log/bad.1.log").read_text()
    assert "# traceback of the error below" in log and "# Traceback (most recent call last)" in log
    # A tool run by hand says where its traceback went.
    proc = sh(r6, [PY, "-m", "vsynth.bin.aam_track", "--config", str(bad), "exp/aam/model/aam.npz",
                   "data/test/video.scp", "exp/bad_track"])
    out = one_line_error(proc, "aam_track: ERROR:", "(traceback in ")
    kept = Path(out.split("(traceback in ")[1].split(")")[0])
    assert "Traceback (most recent call last)" in kept.read_text()


# ---------------------------------------------------------------------------------------------
# The chain of stamps (issue 46): every stage checks that what it reads is finished and current


def _markers(recipe: Path) -> dict:
    """Every completion marker's bytes (by digest): a rerun that does nothing rewrites none."""
    return _bytes(sorted(p for p in recipe.glob("**/.done") if "cache" not in p.parts))


def _run_stages(recipe: Path, first: int, last: int, check: bool = False, **kw) -> subprocess.CompletedProcess:
    return sh(recipe, ["./run.sh", "--stage", str(first), "--stop-stage", str(last), *_stage_args()], check=check, **kw)


def test_a_noop_rerun_of_every_stage_rewrites_nothing(r6):
    before = _markers(r6)
    outputs = _bytes([r6 / "data/train/feats.scp", r6 / "dump/train/outputs.scp", r6 / "exp/dv/dv_model.npz"])
    proc = _run_stages(r6, 0, 7, check=True)
    assert "redoing" not in proc.stdout, proc.stdout
    assert _markers(r6) == before and _bytes(outputs) == outputs


def test_aam_settings_changed_and_stage_2_rerun_refuse_a_later_stage_alone(r6):
    """The probe's case: the old trajectories were rendered through the new AAM."""
    conf = r6 / "my/aam.yaml"
    conf.write_text(conf.read_text().replace("dim: 10", "dim: 8"))
    _run_stages(r6, 2, 2, check=True)
    render = ["steps/render.sh", "data/test", "data/test/feats.scp", "exp/aam/model", "exp/video"]
    out = refused(sh(r6, render), "stage 3 (exp/aam/track/test/.done)", "an earlier run of stage 2",
                  "./run.sh --stage 3")
    assert len(out.strip().splitlines()) == 2  # the command echoed, then the one line
    assert not (r6 / "exp/video/.done").exists() and not list((r6 / "exp/video").glob("*.mp4"))
    # The same for every stage that reads stage 3's tracks, however far down.
    refused(sh(r6, ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_x"]), "stage 3")
    # Stage 3 rerun (./run.sh --stage 3 goes on through the later stages likewise), the render runs.
    proc = _run_stages(r6, 3, 3, check=True)
    assert "redoing: stage 2 (exp/aam/model/.done) was redone since" in proc.stdout, proc.stdout
    assert int((r6 / "data/test/feat_dim").read_text()) == 8
    sh(r6, render, check=True)


def test_a_settings_file_edited_and_its_stage_not_rerun_refuses_the_stages_after_it(r6):
    conf = r6 / "my/dv.yaml"
    conf.write_text(conf.read_text() + "seed: 5\n")
    before = _markers(r6)
    proc = _run_stages(r6, 5, 5)
    refused(proc, "stage 4 (exp/dv/.done)", "its input my/dv.yaml changed", "./run.sh --stage 4")
    assert _markers(r6) == before
    # the stage itself redoes on it
    assert "redoing: input my/dv.yaml changed" in _run_stages(r6, 4, 4, check=True).stdout


def test_a_network_retrained_refuses_the_old_synthesis_to_its_readers(r6):
    """The probe's case: RESULTS.md printed the new network's description beside the old network's scores."""
    train = ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_PH"]
    synth = ["steps/synth_dnn.sh", "exp/dnn_PH", "dump", "test", "exp/dv"]
    sh(r6, train, check=True)
    sh(r6, synth, check=True)
    render = ["steps/render.sh", "data/test", "exp/dnn_PH/synth/test/feats.scp", "exp/aam/model", "exp/dnn_PH/video"]
    sh(r6, render, check=True)
    conf = r6 / "my/dnn.yaml"
    conf.write_text(conf.read_text() + "seed: 9\n")
    sh(r6, train, check=True)
    out = refused(sh(r6, render), "exp/dnn_PH/synth/test/.done", "an earlier run of exp/dnn_PH/.done",
                  "rerun it: steps/synth_dnn.sh exp/dnn_PH dump test exp/dv")
    assert "redoing" not in out
    assert "redoing: exp/dnn_PH/.done was redone since" in sh(r6, synth, check=True).stdout
    assert "redoing" in sh(r6, render, check=True).stdout


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_synthesis_refuses_a_training_killed_mid_run(r6, sig):
    """The probe's case: a half-trained best.pt was synthesised and marked done."""
    exp = r6 / "exp/dnn_k"
    # epochs to spare after the kill point: the tiny network's 4 epochs could all end, and the step
    # mark itself done, before a SIGINT sent at epoch 2 was handled on a loaded machine
    (r6 / "my/dnn_long.yaml").write_text(f"base: {r6}/my/dnn.yaml\nmax_epochs: 60\npatience: 60\n")
    cmd = ["steps/train_dnn.sh", "D", "my/dnn_long.yaml", "dump", "exp/dv", str(exp)]
    _kill_when(_start(r6, cmd), lambda: (exp / "epoch-2.pt").is_file(), sig=sig)
    assert (exp / "best.pt").is_file() and not (exp / ".done").exists()
    out = refused(sh(r6, ["steps/synth_dnn.sh", str(exp), "dump", "test", "exp/dv"]), "exp/dnn_k/.done",
                  "has not finished", "steps/train_dnn.sh")
    assert not (exp / "synth/test/.done").exists() and not (exp / "synth/test/feats.scp").exists(), out


def test_stage_4_killed_halfway_refuses_stages_5_to_7(r6):
    """The probe's case: train labelled with the new DV inventory, dev and test with the old."""
    conf = r6 / "my/dv.yaml"
    conf.write_text(conf.read_text() + "seed: 11\n")
    before = _markers(r6)
    dv = ["steps/dv_train.sh", "--dv-config", "my/dv.yaml", "data/train", "exp/dv", "data/dev", "data/test"]
    t_model = (r6 / "exp/dv/dv_model.npz").stat().st_mtime_ns
    _kill_when(_start(r6, dv), lambda: (r6 / "exp/dv/dv_model.npz").stat().st_mtime_ns != t_model, poll=0.01,
               may_finish=True)
    if (r6 / "exp/dv/.done").exists():  # it finished before the kill: kill it at its start instead
        (r6 / "exp/dv/.done").unlink()
    dvpred = r6 / "exp/dvpred/.done"
    proc = _run_stages(r6, 5, 7)
    refused(proc, "stage 4 (exp/dv/.done)", "has not finished", "./run.sh --stage 4")
    assert _bytes([dvpred]) == {str(dvpred): before[str(dvpred)]}


def test_an_utterance_removed_from_train_is_a_change_for_what_depends_on_the_set(r6):
    """The probe's case: stages 3-7 said "nothing to do" and the models still included it."""
    data = r6 / "data/train"
    victim = _utts(data)[3]
    for name in ("text", "utt2spk", "video.scp", "phones.ctm", "feats.scp", "utt2num_frames", "words.ctm"):
        if (data / name).is_file():
            rows = (data / name).read_text().splitlines(keepends=True)
            (data / name).write_text("".join(r for r in rows if r.split(maxsplit=1)[0] != victim))
    sh(r6, ["utils/fix_data_dir.sh", "data/train"], check=True)  # by hand: no record of the recipe's
    # One stage alone refuses: the stages before it made their outputs from the old set.
    refused(_run_stages(r6, 7, 7), "lost 1 utterance", victim)
    model = _sha(r6 / "exp/dv/dv_model.npz")
    proc = _run_stages(r6, 1, 7, check=True)
    out = proc.stdout
    assert f"1 utterance(s) left its inputs ({victim}): dropped from its outputs, nothing redone" in out, out
    assert "exp/dv/.done: redoing" in out and "lost 1 utterance(s)" in out, out
    assert _sha(r6 / "exp/dv/dv_model.npz") != model
    for scp in ("dump/train/ids.scp", "dump/train/outputs.scp", "exp/labels/train/labels.scp"):
        assert victim not in dict(read_table(r6 / scp)), scp
    assert "redoing" not in _run_stages(r6, 1, 7, check=True).stdout  # and then it holds


def test_a_damaged_archive_of_a_finished_stage_is_named_not_up_to_date(r6):
    ark = read_table(r6 / "dump/train/outputs.scp")[-1][1].rsplit(":", 1)[0]
    with open(ark, "r+b") as f:
        f.truncate(Path(ark).stat().st_size - 64)
    refused(sh(r6, ["steps/train_dnn.sh", "D", "my/dnn.yaml", "dump", "exp/dv", "exp/dnn_x"]),
            "stage 7 (dump/train/.done)", "dump/train/outputs.scp", "damaged", "./run.sh --stage 7")
    proc = _run_stages(r6, 7, 7, check=True)
    assert "redoing: it wrote dump/train/outputs.scp, which was changed or damaged since (damaged)" in proc.stdout, (
        proc.stdout
    )
    read_all = "import sys, kaldiio; [v.shape for v in kaldiio.load_scp(sys.argv[1]).values()]"
    sh(r6, [PY, "-c", read_all, "dump/train/outputs.scp"], check=True)


def test_stage_3_interrupted_never_leaves_an_scp_on_another_runs_archive(r6):
    before = _feats(r6)
    scp = (r6 / "data/train/feats.scp").read_bytes()
    conf = r6 / "my/aam.yaml"
    conf.write_text(conf.read_text() + "max_iterations: 3\n")  # tracked anew, the model unchanged
    # Stage 3 alone refuses (the model's stage read the settings file); stage 2 rebuilds the same bytes.
    refused(_run_stages(r6, 3, 3), "stage 2", "my/aam.yaml changed")
    _run_stages(r6, 2, 2, check=True)
    exp = r6 / "exp/aam/track/train"
    arks = {p: p.stat().st_mtime_ns for p in exp.glob("job.*/feats.ark")}
    cmd = ["steps/aam_track.sh", "--nj", "2", "--aam-config", "my/aam.yaml", "data/train", "exp/aam/model", str(exp)]
    _kill_when(_start(r6, cmd), lambda: any(p.stat().st_mtime_ns != t for p, t in arks.items() if p.exists()),
               poll=0.005)
    assert (r6 / "data/train/feats.scp").read_bytes() == scp
    after = _feats(r6)  # the old scp reads the old archives, whole
    assert after.keys() == before.keys() and all(np.array_equal(after[u], before[u]) for u in before)
    refused(sh(r6, ["steps/dv_train.sh", "--dv-config", "my/dv.yaml", "data/train", "exp/dv"]), "stage 3",
            "has not finished")
    sh(r6, cmd, check=True)
    assert (r6 / "data/train/feats.scp").read_bytes() != scp


def test_a_bad_config_stops_the_stage_before_any_cleanup(r6):
    exp = r6 / "exp/aam/track/train"
    tracks = _bytes(sorted(exp.glob("job.*/utt/*.npz")) + sorted(exp.glob("job.*/*.ark")))
    conf = r6 / "my/aam.yaml"
    text = conf.read_text()
    for bad, culprits in (
        ("max_iteratoins: 3\n", ("my/aam.yaml", "unknown setting(s) max_iteratoins")),
        ("dim: 4\ndim: 5\n", ("my/aam.yaml", "setting 'dim' given twice")),
        ("photometric: sometimes\n", ("my/aam.yaml", "photometric must be none or gain_bias")),
        ("margin: [1]\n", ("my/aam.yaml", "setting 'margin' must be of type float")),
    ):
        conf.write_text(text + bad)
        for proc in (_run_stages(r6, 3, 3), sh(r6, ["steps/aam_track.sh", "--aam-config", "my/aam.yaml", "data/train",
                                                     "exp/aam/model", str(exp)])):
            out = one_line_error(proc, *culprits)
            assert "refusing" not in out
        assert _bytes(tracks) == tracks and (exp / ".done").is_file()


def test_labels_with_dvs_and_no_dv_model_are_named(r6):
    (r6 / "exp/dv/dv_model.npz").unlink()
    proc = sh(r6, ["steps/dump_features.sh", "data/dev", "exp/labels/dev", "exp/dv", "dump/dev_x"])
    one_line_error(proc, "exp/labels/dev", "its labels hold DVs", "no DV model was given", "stage 4")
    assert "KeyError" not in proc.stdout + proc.stderr


def test_a_list_item_with_a_space_unquoted_is_named_before_any_work(r6):
    """Paths with spaces work in every option (the synthetic build of tests/test_recipe.py runs every
    config from a folder with a space, tests/test_porting.py a corpus in one); in a list option an
    item with a space is quoted, and one left unquoted, or an unbalanced quote, is named in one line
    before any stage runs."""
    spaced = r6 / "my confs"
    spaced.mkdir()
    seq = spaced / "seq.yaml"
    shutil.copy(ROOT / "conf/dnn/blstm_mge.yaml", seq)
    seq.write_text(seq.read_text().replace("base: ", f"base: {ROOT}/conf/dnn/"))
    before = _bytes(sorted(p for p in (r6 / "exp").rglob("*") if p.is_file() and p.name != ".lock"))
    stage_7 = ["./run.sh", "--stage", "7", "--stop-stage", "7"]
    unquoted = sh(r6, [*stage_7, "--seq-confs", f"{seq} conf/dnn/blstm_mge.yaml", *_stage_args()])
    one_line_error(unquoted, f"--seq-confs: '{r6}/my' is not a file (quote an item with a space inside the list)")
    unbalanced = sh(r6, [*stage_7, "--acoustic-confs", f"'{seq}", *_stage_args()])  # checked, audio or not
    one_line_error(unbalanced, "--acoustic-confs", "No closing quotation", "quote an item with a space")
    assert "Stage 7" not in unquoted.stdout + unbalanced.stdout
    assert _bytes(sorted(p for p in (r6 / "exp").rglob("*") if p.is_file() and p.name != ".lock")) == before


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_a_recipe_run_stopped_at_a_stage_boundary_resumes_to_the_same_bytes(r6, sig):
    outputs = [*(r6 / "dump/train").glob("*.ark"), *(r6 / "dump_dvpred/train").glob("*.ark"), r6 / "data/dev/dv.ctm",
               r6 / "exp/dvpred/predictor.pt", r6 / "exp/labels/train/labels.scp"]
    reference = _bytes(outputs)
    later = _bytes([r6 / "exp/dvpred/.done", r6 / "dump/train/.done"])
    (r6 / "exp/dv/.done").unlink()  # stage 4 redone: to the same bytes, so the later stages stay done
    run_sh = ["./run.sh", "--stage", "4", "--stop-stage", "7", *_stage_args()]
    _kill_when(_start(r6, run_sh), lambda: (r6 / "exp/dv/.done").is_file(), poll=0.01, sig=sig)
    rerun = _run_stages(r6, 4, 7, check=True)
    assert "exp/dv/.done: redoing" not in rerun.stdout and "redoing" not in rerun.stdout, rerun.stdout
    assert _bytes(outputs) == reference and _bytes(later) == later


def test_a_new_set_is_labelled_and_scored_by_the_trained_models_leaving_them_unchanged(r6):
    """Issue 46's item 6: new clips of the speaker through the recipe's own steps, not workarounds."""
    models = sorted([*(r6 / "exp/dv").glob("*"), *(r6 / "exp/dvpred").glob("*")])
    models = _bytes([p for p in models if p.is_file()])
    new = r6 / "data/new"
    sh(r6, ["utils/copy_data_dir.sh", "data/dev", "data/new"], check=True)
    for name in ("feats.scp", "frame_rate", "feat_dim", "phones.ctm", "utt2num_frames"):
        shutil.copy(r6 / "data/dev" / name, new / name)
    (new / "dv.ctm").unlink(missing_ok=True)
    sh(r6, ["steps/dv_label.sh", "exp/dv", "data/new", "exp/dv_label/new"], check=True)
    assert (new / "dv.ctm").read_bytes() == (r6 / "data/dev/dv.ctm").read_bytes()  # the same model, the same DVs
    assert "nothing to do" in sh(r6, ["steps/dv_label.sh", "exp/dv", "data/new", "exp/dv_label/new"], check=True).stdout
    item = "new=data/new/dv.ctm,exp/dvpred/dev/dv.ctm,exp/labels_ph/dev"
    sh(r6, ["steps/score_dvs.sh", "--out-dir", "exp/dvpred_new", "exp/dvpred", item], check=True)
    report = (r6 / "exp/dvpred_new/report.md").read_text()
    assert "| new |" in report and "Models trained on: Corpus:" in report, report
    assert "Scored here: new: " in report and "labels exp/labels_ph/dev" in report
    assert _bytes(models) == models  # the trained models and their reports by digest
