"""The studies' tools (local/study_*.sh): resampling streams between modelling rates, and the report
that chooses on dev and shows test beside it."""

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from conftest import run

from vsynth.bin import resample_feats, study_report
from vsynth.utils.kaldi_io import load_scp, write_ark


def _stream(n: int, rate: float, seed: int = 0) -> np.ndarray:
    t = (np.arange(n) + 0.5) / rate
    rng = np.random.default_rng(seed)
    freqs, phases = rng.uniform(0.5, 3.0, 4), rng.uniform(0, 6, 4)
    return np.stack([np.sin(2 * np.pi * f * t + p) for f, p in zip(freqs, phases)], 1).astype(np.float32)


def test_resampling_to_another_rate_and_back_to_the_reference_frames(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    write_ark(src / "feats", [("a", _stream(300, 100.0)), ("b", _stream(171, 100.0, 1))])
    (src / "frame_rate").write_text("100\n")
    assert resample_feats.main(["--rate", "50", str(src / "feats.scp"), str(tmp_path / "r50")]) == 0
    half = load_scp(tmp_path / "r50/feats.scp")
    assert (tmp_path / "r50/frame_rate").read_text() == "50\n"
    assert half["a"].shape == (150, 4) and half["b"].shape == (86, 4)  # round(171 / 2)
    assert np.abs(half["a"] - _stream(150, 50.0)).max() < 1e-3  # the same curve at 50 fps
    # Back onto the reference's frames (its counts and rate), as the rate study scores.
    assert resample_feats.main(["--like", str(src / "feats.scp"), str(tmp_path / "r50/feats.scp"),
                                str(tmp_path / "back")]) == 0
    back = load_scp(tmp_path / "back/feats.scp")
    assert back["b"].shape == (171, 4) and (tmp_path / "back/frame_rate").read_text() == "100\n"
    assert np.abs(back["a"][5:-5] - _stream(300, 100.0)[5:-5]).max() < 1e-2
    assert resample_feats.main([str(src / "feats.scp"), str(tmp_path / "x")]) == 1  # neither --rate nor --like


def _network(tmp_path, system, dump, setting, dev_curve, dev_corr, test_corr, study="w"):
    """A trained network's history and its dev and test scores; its line of a study's list (tab-separated:
    the network's dir lies in a folder with a space)."""
    exp = tmp_path / "my study" / f"dnn_{system}_{study}{setting}"
    exp.mkdir(parents=True)
    history = {"train": dev_curve, "dev": dev_curve, "seconds": [1] * len(dev_curve)}
    (exp / "history.json").write_text(json.dumps(history))
    for x, corr in (("dev", dev_corr), ("test", test_corr)):
        d = tmp_path / f"scores_{x}"
        d.mkdir(exist_ok=True)
        scores = {"correlation": {"mean": corr}, "rmse": {"mean": 300 - 100 * corr}, "landmark_iod": {"mean": 1.9}}
        (d / f"{system}_{study}{setting}.json").write_text(json.dumps(scores))
    return "\t".join(map(str, (system, dump, "conf/features", "exp/dv", exp, f"{system}_{study}{setting}", setting)))


def _report(tmp_path, study, lines):
    """Write a study's list of networks and run study_report on it: (its arguments, the out dir,
    the RESULTS.md it wrote)."""
    (tmp_path / "networks.list").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    args = [study, "--frame-rate", "100", str(tmp_path / "networks.list"), str(tmp_path / "scores_dev"),
            str(tmp_path / "scores_test"), str(out)]
    assert study_report.main(args) == 0
    return args, out, (out / "RESULTS.md").read_text()


def test_the_window_report_chooses_on_dev_and_shows_test_beside_it(tmp_path):
    lines = [
        _network(tmp_path, "PH", "dump", 50, [0.9, 0.8, 0.85], 0.70, 0.80),
        _network(tmp_path, "PH", "dump", 160, [0.9, 0.7], 0.75, 0.71),  # best on dev, not on test
        _network(tmp_path, "PH", "dump", 270, [0.9, 0.8, 0.7, 0.75], 0.74, 0.79),
    ]
    _, out, table = _report(tmp_path, "window", lines)
    assert "| PH | - | 33 **(best on dev)** | 160 | 0.750 |" in table
    assert "| PH | - | 11 | 50 | 0.700 |" in table and "| 2 (3) |" in table and "| 3 (4) |" in table
    assert "best on dev K = 33" in table and "K = 33 frames at 100 fps" in table  # the seed's finding
    assert (out / "window.png").stat().st_size > 5000
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [r["x"] for r in rows] == [11, 33, 55]


def test_the_rate_report_and_a_missing_score_named(tmp_path):
    lines = [_network(tmp_path, "PH", f"r{r}/dump", r, [0.9, 0.8], c, c, study="r")
             for r, c in ((25, 0.70), (100, 0.78), (200, 0.76))]
    args, out, table = _report(tmp_path, "rate", lines)
    assert "| PH | - | 100 **(best on dev)** | 0.780 |" in table and "established highest accuracy" in table
    assert (out / "rate.png").is_file()
    (tmp_path / "scores_test/PH_r200.json").unlink()
    with pytest.raises(FileNotFoundError, match="PH_r200.json: no scores of PH_r200 on test"):
        study_report.main(args)


def test_the_dvs_report_keeps_the_oracle_rows_apart_and_chooses_n_on_dev_for_predicted_dvs(tmp_path):
    lines = []
    for n, oracle, predicted in ((40, (0.84, 0.83), (0.70, 0.74)), (160, (0.86, 0.85), (0.75, 0.71))):
        w = tmp_path / f"n{n}"
        (w / "dvpred").mkdir(parents=True)
        dev = {"predictor": {"frame_accuracy": 0.3 if n == 40 else 0.1, "boundary_f1": 0.5}}
        (w / "dvpred/scores.json").write_text(json.dumps({"dev": dev}))
        lines.append(_network(tmp_path, "PHDV", f"{w}/dump", n, [0.9, 0.8], *oracle, study="oracle_n"))
        lines.append(_network(tmp_path, "PHDV", f"{w}/dump_dvpred", n, [0.9, 0.8], *predicted, study="matched_n"))
    _, out, table = _report(tmp_path, "dvs", lines)
    predicted, oracle = table.split("## Oracle conditions")
    # Chosen on dev (0.75), though test (0.71 against 0.74) would have chosen N = 40.
    assert "| PHDV | predicted | 160 **(best on dev)** | 0.100 / 0.500 | 0.750 |" in predicted
    oracle_rows = oracle.split("## Against")[0]
    assert "| PHDV | oracle | 160 **(best on dev)** |" in oracle_rows and "| predicted |" not in oracle_rows
    assert "N = 160" in table and (out / "dvs.png").is_file()


def test_the_seeds_report_gives_each_systems_spread_and_chooses_no_seed(tmp_path):
    """The training-noise study: per system the mean, standard deviation (n - 1) and range over
    seeds, and what that makes of a difference between two single networks; no seed is marked best."""
    lines = []
    for seed, (ph, phdv) in enumerate(((0.770, 0.765), (0.774, 0.761), (0.766, 0.769))):
        lines.append(_network(tmp_path, "D", "dump", seed, [0.9, 0.8], ph + 0.01, ph, study="seed"))
        lines.append(_network(tmp_path, "PHDV", "dump_dvpred", seed, [0.9, 0.8], phdv, phdv, study="mseed"))
    _, out, table = _report(tmp_path, "seeds", lines)
    assert "best on dev" not in table and "| D | - | 1 | 0.784 |" in table
    spread = table.split("## Spread over seeds")[1]
    assert "| D | - | 3 | 0.7800 ± 0.0040 (0.7760-0.7840) | 0.7700 ± 0.0040 (0.7660-0.7740) |" in spread
    assert "| PHDV | predicted | 3 | 0.7650 ± 0.0040 (0.7610-0.7690) |" in spread
    assert "up to 0.0057" in spread and "under about 0.011" in spread  # 2 sqrt(2) x 0.004
    assert "no spread over training runs" in table and (out / "seeds.png").is_file()
    assert "(the DNN of conf/dnn/default.yaml: 3 x 256 tanh" in table  # no config kept: the shipped DNN's words
    # The network is named from the config its dir kept: here a BLSTM-MGE (local/study_seeds.sh --dnn-conf).
    from vsynth.dnn.seqconfig import SeqConfig

    shipped = SeqConfig(model="rnn", loss="mge", input_units=256, hidden_units=128, dropout=0.1, learning_rate=1e-3,
                        batch_utts=16, max_epochs=14, patience=3, min_delta=1e-4, seed=1, threads=1, mse_epochs=8,
                        mge_learning_rate=1e-4, cell="lstm", frames_per_step=4)
    config = "".join(f"{k}: {v}\n" for k, v in asdict(shipped).items())
    for line in lines:
        Path(line.split("\t")[4], "config.yaml").write_text(config)
    _, _, table = _report(tmp_path, "seeds", lines)
    assert "(a sequence model: 2 x 128 LSTM each way over 4-frame steps" in table
    assert "frame MSE for 8 epochs, then MGE" in table and "conf/dnn/default.yaml" not in table


def test_the_lookahead_report_sets_each_lookahead_against_offline(tmp_path):
    lines = [_network(tmp_path, "D", "dump", "offline", [0.9, 0.8], 0.780, 0.770, study="")]
    for ms, dev, test in ((40, 0.70, 0.69), (160, 0.776, 0.766), (320, 0.774, 0.768)):
        lines.append(_network(tmp_path, "D_stream", "dump", ms, [0.9, 0.8], dev, test, study="l"))
    _, out, table = _report(tmp_path, "lookahead", lines)
    assert "| D | - | offline (whole utterance) | 0.780 |" in table
    assert "| D_stream | - | 160 **(best on dev)** | 0.776 |" in table
    gap = table.split("## Against offline synthesis")[1]
    assert "| 40 | -0.0800 | -0.0800 |" in gap and "| 160 | -0.0040 | -0.0040 |" in gap
    assert "Websdale" in table and (out / "lookahead.png").stat().st_size > 5000


def test_the_study_scripts_refuse_to_run_before_the_build(recipe):
    for script in ("local/study_window.sh", "local/study_rate.sh", "local/study_dvs.sh", "local/study_layers.sh",
                   "local/study_data.sh", "local/study_seeds.sh", "local/study_lookahead.sh"):
        proc = run([script], recipe, check=False)
        assert proc.returncode == 1 and "expected file" in proc.stderr and "run ./run.sh" in proc.stderr, proc.stderr


def test_the_size_report_lays_the_grid_out_as_the_seeds_table_4_with_each_budget(tmp_path):
    lines = []
    for layers, units, curve, dev, test in ((5, 1024, [0.95], 0.74, 0.75), (1, 512, [0.9, 0.8, 0.82], 0.76, 0.74),
                                            (3, 512, [0.92, 0.85], 0.71, 0.79)):
        line = _network(tmp_path, "PHDV", "dump_dvpred", f"{layers}x{units}", curve, dev, test, study="")
        config = f"hidden_layers: {layers}\nhidden_units: {units}\nmax_epochs: {len(curve)}\n"
        (tmp_path / f"my study/dnn_PHDV_{layers}x{units}/config.yaml").write_text(config)
        lines.append(f"{line}\t{tmp_path}/my study/conf/{layers}x{units}.yaml")
    args, out, table = _report(tmp_path, "layers", lines)
    # One network is chosen over all sizes, on dev (test would have chosen 3 x 512); its epoch
    # budget, its dev loss after epoch 1 and its best are shown.
    assert "| PHDV | predicted | 1 **(best on dev)** | 512 | 3 | 0.9000 / 0.8000 | 1 | 0.760 |" in table
    assert table.count("(best on dev)") == 1 and "| 2 (3) |" in table
    grid = table.split("## As the seed's Table 4")[1].split("## Against")[0]
    assert "| layers | 512 units | 1024 units |" in grid
    assert "| 1 | 0.760 / 0.740 (3 ep.) [0.85] | - [0.86] |" in grid
    assert "| 5 | - [0.85] | 0.740 / 0.750 (1 ep.) [0.86] |" in grid
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [(r["x"], r["units"]) for r in rows] == [(1, 512), (3, 512), (5, 1024)]  # by size
    assert (out / "layers.png").is_file()
    (tmp_path / "my study/dnn_PHDV_3x512/config.yaml").unlink()
    with pytest.raises(ValueError, match="dnn_PHDV_3x512/config.yaml"):
        study_report.main(args)


def test_the_data_report_counts_each_shares_utterances_and_minutes(tmp_path):
    lines = []
    for share, utts, corr in ((0.25, 2, 0.70), (1, 8, 0.78)):
        dump = tmp_path / f"s{share}/dump"
        (dump / "train").mkdir(parents=True)
        (dump / "train/utt2num_frames").write_text("".join(f"u{k} 300\n" for k in range(utts)))
        lines.append(_network(tmp_path, "PH", str(dump), share, [0.9, 0.8], corr, corr, study="s"))
    args, out, table = _report(tmp_path, "data", lines)
    assert "| PH | - | 0.25 | 2 | 0.1 | 0.700 |" in table  # 2 x 300 frames at 100 fps: 0.1 minutes
    assert "| PH | - | 1 **(best on dev)** | 8 | 0.4 | 0.780 |" in table and "14 hours" in table
    (tmp_path / "s0.25/dump/train/utt2num_frames").unlink()
    with pytest.raises(FileNotFoundError, match="utt2num_frames: no frame counts"):
        study_report.main(args)


def test_the_builds_report_gives_each_systems_spread_over_builds(tmp_path):
    from vsynth.bin import builds_report

    def build(name, d_corr, hsmm_corr, dev=None):
        results = tmp_path / name / "exp/results"
        (results / "dev").mkdir(parents=True)
        for system, c in (("D", d_corr), ("HSMM", hsmm_corr)):
            s = {"correlation": {"mean": c}, "rmse": {"mean": 240.0}, "rmse_centred": {"mean": 120.0 + c}}
            (results / f"{system}.json").write_text(json.dumps(s))
        if dev is not None:
            (results / "dev/D.json").write_text(json.dumps({"correlation": {"mean": dev}}))
        return f"{name}={tmp_path / name}"

    builds = [build("a", 0.80, 0.76, 0.78), build("b", 0.82, 0.76), build("c", 0.81, 0.77, 0.79)]
    assert builds_report.main(["--systems", "D HSMM Nope", str(tmp_path / "out"), *builds]) == 0
    text = (tmp_path / "out/RESULTS.md").read_text()
    assert "| D | 0.800 | 0.820 | 0.810 | 0.810 | 0.010 | 0.020 |" in text
    assert "| HSMM | 0.760 | 0.760 | 0.770 | 0.763 | 0.006 | 0.010 |" in text
    assert "## dev: correlation" in text and "| D | 0.780 | - | 0.790 | 0.785 | 0.007 | 0.010 |" in text
    assert "Nope" not in text
    # Paired against D, build by build: the HSMM is below it in every build (-0.04, -0.06, -0.04).
    assert "## test: correlation, paired difference from D" in text
    assert "| HSMM | -0.040 | -0.060 | -0.040 | -0.047 | 0.012 | -0.060 | -0.040 | yes |" in text
    scores = json.loads((tmp_path / "out/results.json").read_text())["scores"]
    assert scores["test"]["D"]["b"]["correlation"] == 0.82
    assert builds_report.main(["--systems", "D", str(tmp_path / "out"), "x=" + str(tmp_path / "none")]) == 1
