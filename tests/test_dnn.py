"""Stages 8-12: the sparse first layer, training, resuming, MLPG, scoring."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from conftest import ROOT, run

from vsynth.dnn.data import FrameSet
from vsynth.dnn.infer import load_trained
from vsynth.dnn.model import DNN
from vsynth.dnn.train import evaluate, load_dnn_config, optimisers, train
from vsynth.features.frames import NUMERIC_NAMES, Compact, active_indices, dimension, expand
from vsynth.features.outputs import DELTA_WINDOWS, with_deltas
from vsynth.mlpg import gv_statistics, mlpg, mlpg_gv
from vsynth.scoring.score import system_scores, utterance_scores

WINDOW = 16  # frames each side at 100 fps: the seed's K = 33
GROUPS = ["ph_window", "ph_context", "ph_acoustic", "ph_position", "ph_span", "dv_window", "syl_ph", "word"]
NUM_DVS = 5


def _random_compact(n, rng):
    ids = np.zeros((n, 12), np.int32)
    ph = np.repeat(rng.integers(0, 41, n // 5 + 1), 5)[:n]
    dv = np.repeat(rng.integers(1, NUM_DVS + 1, n // 7 + 1), 7)[:n]
    ids[:, 0], ids[:, 6] = ph, dv
    ids[:, 1:6] = rng.integers(0, 41, (n, 5))
    ids[:, 7:12] = rng.integers(0, NUM_DVS + 1, (n, 5))
    return Compact(ids, rng.normal(size=(n, len(NUMERIC_NAMES))).astype(np.float32))


def test_sparse_first_layer_equals_dense_one_hot_layer():
    rng = np.random.default_rng(0)
    c = _random_compact(60, rng)
    act, dense, pos = active_indices(c, GROUPS, NUM_DVS, WINDOW)
    x = expand(c, GROUPS, NUM_DVS, WINDOW)
    torch.manual_seed(0)
    model = DNN(dimension(GROUPS, NUM_DVS, WINDOW), pos, 9, hidden_layers=2, hidden_units=32, dropout=0.0).eval()
    lin = model.dense_first_layer()
    with torch.no_grad():
        sparse_out = model.first_layer(torch.from_numpy(act), torch.from_numpy(dense))
        dense_out = lin(torch.from_numpy(x))
        assert torch.allclose(sparse_out, dense_out, atol=1e-5)
        full = model.body(dense_out)
        assert torch.allclose(model(torch.from_numpy(act), torch.from_numpy(dense)), full, atol=1e-5)


def test_lazy_sgd_trains_exactly_like_sgd_on_the_dense_one_hot_network():
    import copy

    rng = np.random.default_rng(3)
    c = _random_compact(400, rng)
    act, dense, pos = active_indices(c, GROUPS, NUM_DVS, WINDOW)
    act, dense, x = torch.from_numpy(act), torch.from_numpy(dense), torch.from_numpy(expand(c, GROUPS, NUM_DVS, WINDOW))
    y = torch.from_numpy(rng.normal(size=(400, 6)).astype(np.float32))
    torch.manual_seed(0)
    model = DNN(x.shape[1], pos, 6, hidden_layers=2, hidden_units=24, dropout=0.0)
    reference = torch.nn.Sequential(model.dense_first_layer(), *copy.deepcopy(model.body))
    opt, lazy = optimisers(model, 0.1, 0.9)
    ref_opt = torch.optim.SGD(reference.parameters(), lr=0.1, momentum=0.9)
    for step in range(60):  # batches of 20: rows go unused for many steps, then are used again
        s = slice(20 * (step % 20), 20 * (step % 20 + 1))
        loss = ((model(act[s], dense[s]) - y[s]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        lazy.step()
        ref_loss = ((reference(x[s]) - y[s]) ** 2).mean()
        ref_opt.zero_grad()
        ref_loss.backward()
        ref_opt.step()
        assert abs(float(loss.detach()) - float(ref_loss.detach())) < 1e-5 * max(1.0, float(ref_loss.detach()))
    model.eval()
    with torch.no_grad():
        assert torch.allclose(model(act, dense), reference(x), atol=1e-5)
    first = model.dense_first_layer()
    assert torch.allclose(first.weight, reference[0].weight, atol=1e-5)
    momentum = lazy.state_dict()["momentum_buffer"].T.clone()
    momentum[:, model.dense_positions] = opt.state[model.dense.weight]["momentum_buffer"]
    assert torch.allclose(momentum, ref_opt.state[reference[0].weight]["momentum_buffer"], atol=1e-6)


def _frame_set(n, rng, w):
    c = _random_compact(n, rng)
    act, dense, pos = active_indices(c, GROUPS, NUM_DVS, WINDOW)
    x = expand(c, GROUPS, NUM_DVS, WINDOW)
    y = np.tanh(x @ w).astype(np.float32)  # a learnable mapping
    return FrameSet(["u"], np.array([0, n]), act, dense, y, x.shape[1], WINDOW), pos


def test_numpy_forward_passes_match_the_torch_modules_and_need_no_torch(tmp_path):
    """Synthesis runs the trained networks in numpy (vsynth.dnn.infer), reading torch's files
    without torch (vsynth.utils.torchfile): the same outputs as the modules, the same objects as
    torch.load, and the synthesis tools' imports leave torch out."""
    import collections
    import subprocess
    import sys

    from vsynth.dnn.infer import Mlp, SparseNetwork, log_softmax, numpy_state
    from vsynth.duration.model import DurationConfig, _mlp
    from vsynth.utils import torchfile
    from vsynth.utils.fileio import save_torch

    rng = np.random.default_rng(3)
    torch.manual_seed(3)
    dim, positions = 60, np.array([50, 52, 55, 57])
    for layers in (1, 3):
        m = DNN(dim, positions, 7, layers, 16, 0.5)
        with torch.no_grad():
            for p in m.parameters():
                p.uniform_(-0.5, 0.5)
        m.eval()
        active = rng.integers(0, 50, (40, 5))
        dense = rng.normal(size=(40, 4)).astype(np.float32)
        with torch.no_grad():
            ref = m(torch.from_numpy(active), torch.from_numpy(dense))
        net = SparseNetwork(numpy_state(m))
        assert np.abs(net(active, dense) - ref.numpy()).max() < 1e-5
        assert np.abs(log_softmax(net(active, dense)) - torch.log_softmax(ref, 1).numpy()).max() < 1e-5
    config = DurationConfig(2, 8, 0.3, 1e-3, 4, 1, 1, 0, 1, 100.0, 1, [])
    mlp = _mlp(config, 6)
    mlp.eval()
    x = rng.normal(size=(9, 6)).astype(np.float32)
    with torch.no_grad():
        assert np.abs(Mlp(numpy_state(mlp))(x) - mlp(torch.from_numpy(x)).numpy()).max() < 1e-6
    # The file reader: what torch.load gives, tensors as arrays.
    obj = {"model": m.state_dict(), "mean": np.arange(3.0), "config": {"a": [1, "b"]}, "n": 5,
           "od": collections.OrderedDict(x=torch.tensor([[1, 2], [3, 4]]).T, y=torch.tensor(2.5))}
    save_torch(obj, tmp_path / "m.pt")
    back = torchfile.load(tmp_path / "m.pt")
    assert set(back) == set(obj) and back["config"] == obj["config"] and back["n"] == 5
    assert all(np.array_equal(back["model"][k], v.numpy()) for k, v in obj["model"].items())
    assert back["model"]["dense_positions"].dtype == np.int64 and np.array_equal(back["mean"], obj["mean"])
    assert np.array_equal(back["od"]["x"], [[1, 3], [2, 4]]) and back["od"]["y"] == np.float32(2.5)
    (tmp_path / "cut.pt").write_bytes((tmp_path / "m.pt").read_bytes()[:300])
    with pytest.raises(ValueError, match="cut.pt: not a readable model file"):
        torchfile.load(tmp_path / "cut.pt")
    torch.save({"f": torch.nn.Linear(2, 2)}, tmp_path / "module.pt")  # a whole module: a global it refuses
    with pytest.raises(ValueError, match="module.pt: holds a torch.nn"):
        torchfile.load(tmp_path / "module.pt")
    code = "import sys, vsynth.bin.dnn_synth, vsynth.bin.dv_predict, vsynth.bin.duration; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_tiny_training_lowers_dev_loss_and_resumes(tmp_path):
    rng = np.random.default_rng(1)
    w = rng.normal(0, 0.3, (dimension(GROUPS, NUM_DVS, WINDOW), 4))
    tr, pos = _frame_set(600, rng, w)
    dev, _ = _frame_set(200, rng, w)
    config = load_dnn_config(ROOT / "tests/data/dnn_tiny.yaml")
    torch.manual_seed(config.seed)
    untrained = DNN(tr.dim, pos, 4, 2, 16, 0.0)
    start = evaluate(untrained, dev)
    history = train(config, tr, dev, pos, tmp_path / "full", log=lambda *_: None)
    assert history["dev"][-1] < 0.7 * start
    assert (tmp_path / "full" / "curve.png").is_file() and (tmp_path / "full" / "best.pt").is_file()
    # "Killed" after two epochs, then resumed: the same history and weights as the full run.
    two = dataclasses.replace(config, max_epochs=2)
    train(two, tr, dev, pos, tmp_path / "resumed", log=lambda *_: None)
    messages = []
    resumed = train(config, tr, dev, pos, tmp_path / "resumed", resume=True, log=messages.append)
    assert any("resuming from" in m and "epoch 2" in m for m in messages)
    assert np.allclose(resumed["dev"], history["dev"], atol=1e-7)
    a = torch.load(tmp_path / "full" / "epoch-4.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "resumed" / "epoch-4.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match="does not fit inputs of 99"):
        load_trained(tmp_path / "full" / "best.pt", 99, pos, 4)


class _Killed(Exception):
    pass


def test_training_killed_before_any_checkpoint_write_resumes_to_the_same_best(tmp_path, monkeypatch):
    """A kill between any two checkpoint writes (an epoch's checkpoint and best.pt) and a resume give
    the uninterrupted run's best model and history: the epoch's checkpoint is written last."""
    from vsynth.dnn import train as train_mod

    rng = np.random.default_rng(2)
    w = rng.normal(0, 0.3, (dimension(GROUPS, NUM_DVS, WINDOW), 4))
    tr, pos = _frame_set(300, rng, w)
    dev, _ = _frame_set(100, rng, w)
    config = load_dnn_config(ROOT / "tests/data/dnn_tiny.yaml")
    real = train_mod._save
    writes = []
    monkeypatch.setattr(train_mod, "_save", lambda state, path: (writes.append(path.name), real(state, path)))
    full = train(config, tr, dev, pos, tmp_path / "full", log=lambda *_: None)
    ref = torch.load(tmp_path / "full" / "best.pt", weights_only=False)
    assert "best.pt" in writes and len(writes) > len(full["dev"])
    for k in range(len(writes)):  # killed before the k-th write
        calls = []

        def dying(state, path, k=k, calls=calls):
            if len(calls) == k:
                raise _Killed(path)
            calls.append(path)
            real(state, path)

        out = tmp_path / f"killed{k}"
        monkeypatch.setattr(train_mod, "_save", dying)
        with pytest.raises(_Killed):
            train(config, tr, dev, pos, out, log=lambda *_: None)
        monkeypatch.setattr(train_mod, "_save", real)
        resumed = train(config, tr, dev, pos, out, resume=True, log=lambda *_: None)
        assert resumed["dev"] == full["dev"], k
        best = torch.load(out / "best.pt", weights_only=False)
        assert best["epoch"] == ref["epoch"], (k, best["epoch"], ref["epoch"])
        assert all(torch.equal(best["model"][n], ref["model"][n]) for n in ref["model"]), k


def test_mlpg_recovers_the_static_path():
    t = np.arange(120) / 100
    static = np.stack([np.sin(2 * np.pi * 1.5 * t), 0.3 * np.cos(2 * np.pi * 0.8 * t) + t], 1)
    means = with_deltas(static)
    out = mlpg(means, np.ones(6))
    assert np.abs(out - static).max() < 1e-6
    # With noisy statics but exact deltas, MLPG follows the deltas: the result is smoother.
    noisy = means.copy()
    noisy[:, :2] += np.random.default_rng(0).normal(0, 0.2, (120, 2))
    smooth = mlpg(noisy, np.array([1.0, 1.0, 0.01, 0.01, 0.01, 0.01]))
    assert np.abs(smooth - static).mean() < 0.5 * np.abs(noisy[:, :2] - static).mean()


def test_mlpg_solves_the_normal_equations_of_all_three_windows():
    """Against an independent dense solve of (W' P W) c = W' P mu, with W stacking the static, delta
    and delta-delta windows of the paper's setup, on random means and frame-varying variances, for
    utterances of 40 frames and of 1, 2 and 3 (bands wider than the system)."""
    for t in (40, 1, 2, 3):
        _check_mlpg_against_a_dense_solve(t, 2, np.random.default_rng(4 + t))


def _check_mlpg_against_a_dense_solve(t: int, d: int, rng) -> None:
    means = rng.normal(size=(t, 3 * d))
    variances = rng.uniform(0.2, 2.0, size=(t, 3 * d))
    out = mlpg(means, variances)
    assert out.shape == (t, d)
    windows = {"static": [0.0, 1.0, 0.0], "delta": [-0.5, 0.0, 0.5], "delta-delta": [1.0, -2.0, 1.0]}
    for j in range(d):
        rows, mu, prec = [], [], []
        for k, w in enumerate(windows.values()):
            for n in range(t):
                row = np.zeros(t)
                for off, c in zip((-1, 0, 1), w):
                    if 0 <= n + off < t:
                        row[n + off] = c
                rows.append(row)
                mu.append(means[n, k * d + j])
                edge = k > 0 and n in (0, t - 1)  # the delta windows run off the utterance there
                prec.append(0.0 if edge else 1.0 / variances[n, k * d + j])
        w_mat, p = np.array(rows), np.diag(prec)
        expected = np.linalg.solve(w_mat.T @ p @ w_mat, w_mat.T @ p @ np.array(mu))
        assert np.allclose(out[:, j], expected, atol=1e-6)
    assert [list(w) for w in DELTA_WINDOWS] == list(windows.values())


def test_mlpg_with_global_variance_trades_the_model_for_the_training_variance():
    """Toda & Tokuda 2007: a vanishing GV weight gives plain MLPG; a dominant one gives a trajectory whose
    variance is the GV mean; in between the variance lies between the two; and the optimum is a stationary
    point of the objective (checked by finite differences of the objective written out here)."""
    rng = np.random.default_rng(7)
    t, d = 150, 3
    static = np.cumsum(rng.normal(size=(t, d)), 0) * 200.0
    means = 0.5 * with_deltas(static) + 20.0 * rng.normal(size=(t, 3 * d))  # over-smoothed, noisy
    variances = np.full(3 * d, 200.0**2)
    plain = mlpg(means, variances)
    target = static.var(0)
    gv_var = (0.2 * target) ** 2
    assert np.abs(mlpg_gv(means, variances, target, gv_var, gv_weight=1e-6) - plain).max() < 1e-2 * plain.std()
    strong = mlpg_gv(means, variances, target, gv_var, gv_weight=1e4)
    assert np.allclose(strong.var(0), target, rtol=1e-3)
    mid = mlpg_gv(means, variances, target, gv_var, gv_weight=1.0)
    assert np.all(plain.var(0) < mid.var(0)) and np.all(mid.var(0) < target)

    def objective(c):  # the HTS objective (to maximise), with the model term's weight 1 / (3T)
        total = 0.0
        for j in range(d):
            x = c[:, j]
            o = np.stack([x, 0.5 * (np.r_[x[1:], 0] - np.r_[0, x[:-1]]), np.r_[x[1:], 0] - 2 * x + np.r_[0, x[:-1]]])
            for k in range(3):
                keep = slice(None) if k == 0 else slice(1, -1)  # the delta windows run off the ends
                total -= 0.5 / (3 * t) * np.sum((o[k][keep] - means[keep, k * d + j]) ** 2 / variances[k * d + j])
            total -= 0.5 * (x.var() - target[j]) ** 2 / gv_var[j]
        return total

    best = objective(mid)
    for _ in range(5):
        step = rng.normal(size=mid.shape) * 0.01 * mid.std()
        assert objective(mid + step) <= best + 1e-9 * abs(best) and objective(mid - step) <= best + 1e-9 * abs(best)
    assert best > objective(plain)


def test_gv_objective_gradient_matches_finite_differences():
    """The gradient L-BFGS follows in mlpg_gv is the derivative of its objective: central differences
    in random directions agree with it to 1e-6 of its size, and the objective is the HTS one (its model
    term the MLPG quadratic: at zero GV weight its minimiser is plain MLPG's trajectory)."""
    from vsynth.mlpg import gv_objective

    rng = np.random.default_rng(3)
    t, d = 40, 2
    means = with_deltas(np.cumsum(rng.normal(size=(t, d)), 0) * 50.0) + 5.0 * rng.normal(size=(t, 3 * d))
    variances = rng.uniform(20.0, 80.0, size=3 * d) ** 2
    gv_mean, gv_var = np.array([900.0, 400.0]), np.array([1e4, 4e3])
    f, scale = gv_objective(means, variances, gv_mean, gv_var, gv_weight=0.7)
    z = rng.normal(size=d * t) * 3.0
    _, grad = f(z)
    for _ in range(6):
        u = rng.normal(size=z.shape)
        h = 1e-4
        numeric = (f(z + h * u)[0] - f(z - h * u)[0]) / (2 * h)
        assert numeric == pytest.approx(grad @ u, rel=1e-6, abs=1e-6 * np.abs(grad).sum())
    f0, scale0 = gv_objective(means, variances, gv_mean, gv_var, gv_weight=0.0)
    z_mlpg = mlpg(means, variances).T.ravel() / scale0
    assert np.abs(f0(z_mlpg)[1]).max() < 1e-6 * np.abs(f0(np.zeros_like(z_mlpg))[1]).max()


def test_gv_statistics_are_the_moments_of_the_utterance_variances():
    utts = [np.array([[0.0, 1.0], [2.0, 1.0]]), np.array([[0.0, 0.0], [4.0, 2.0]]), np.array([[5.0, 5.0]])]
    mean, var = gv_statistics(utts)  # the one-frame utterance has no variance and is left out
    assert np.allclose(mean, [(1.0 + 4.0) / 2, (0.0 + 1.0) / 2]) and np.allclose(var, [2.25, 0.25])
    with pytest.raises(ValueError, match="at least two utterances"):
        gv_statistics(utts[:1])


def test_a_numeric_constant_in_training_does_not_blow_up_at_test_time(tmp_path):
    """A numeric that is 6 in every training sentence (as phrase_words is on GRID) and 8 in a test one
    was a z-score of 2e6 under the old floor of 1e-6 on the standard deviation. Now it is clipped to
    the training range and normalised to 0, as in training; it is not counted as outside (a column
    constant in training taught the model nothing of its values), one that varied is."""
    from vsynth.dnn.data import load_frames, load_stats
    from vsynth.dnn.systems import FeatureSystem
    from vsynth.features.dump import compute_stats
    from vsynth.features.frames import NUM_INDEX
    from vsynth.utils.kaldi_io import write_ark

    rng = np.random.default_rng(0)
    col, varied = NUM_INDEX["phrase_words"], NUM_INDEX["phrase_syls"]
    for name, value, utts in (("train", 6.0, ["a", "b", "c"]), ("test", 8.0, ["t", "u"])):
        d = tmp_path / name
        d.mkdir()
        items = [(u, _random_compact(30, rng)) for u in utts]
        for k, (u, c) in enumerate(items):
            c.numerics[:, col] = value
            c.numerics[:, varied] = np.arange(30) % 5 + 1 if name == "train" else 6 + 4 * (u == "u")
        write_ark(d / "ids", [(u, c.ids.astype(np.float32)) for u, c in items])
        write_ark(d / "numerics", [(u, c.numerics) for u, c in items])
        write_ark(d / "outputs", [(u, rng.normal(size=(30, 6)).astype(np.float32)) for u, _ in items])
        (d / "frame_rate").write_text("100\n")
    compute_stats(tmp_path / "train", tmp_path / "stats.npz")
    stats = load_stats(tmp_path / "stats.npz")
    assert stats["numerics_std"][col] == 1.0 and stats["numerics_min"][col] == stats["numerics_max"][col] == 6.0
    groups = FeatureSystem(["phrase"])  # phrase_syl_rel, phrase_syls, phrase_word_rel, phrase_words
    test = load_frames(tmp_path / "test", groups, NUM_DVS, stats, outputs=False)
    assert np.all(np.isfinite(test.dense)) and np.all(test.dense[:, 3] == 0.0)
    assert "phrase_syls 10 > 5" in test.outside["u"] and "phrase_syls 6 > 5" in test.outside["t"]
    assert "phrase_words" not in test.outside["t"] + test.outside["u"]
    assert np.allclose(test.dense[:30, 1], test.dense[30:, 1])  # 6 and 10 syllables both read as 5
    train = load_frames(tmp_path / "train", groups, NUM_DVS, stats)
    assert train.clipped == {} and np.all(train.dense[:, 3] == 0.0)


def test_the_papers_protocol_is_pinned():
    """Scores over the first five coefficients (the paper's), K = 33 frame windows at 100 fps."""
    from vsynth.dnn.systems import read_system

    rng = np.random.default_rng(2)
    ref = rng.normal(size=(60, 8))
    syn = ref.copy()
    syn[:, 5:] = rng.normal(size=(60, 3))  # coefficients 6-8 are wrong, 1-5 exact
    s = utterance_scores(ref, syn)
    assert s["correlation"] == pytest.approx(1.0) and s["rmse"] == pytest.approx(0.0)
    syn[:, 4] = -ref[:, 4]  # the fifth counts
    s = utterance_scores(ref, syn)
    assert s["correlation"] == pytest.approx(0.6) and s["rmse"] > 0
    assert system_scores({"u": ref}, {"u": syn})["coefficients"] == 5
    for name in ("C", "D", "E", "PHDV", "DV"):  # every shipped system with a window: 160 ms each side
        assert 2 * read_system(ROOT / f"conf/features/{name}.yaml").window(100.0) + 1 == 33


def test_a_constant_stream_scores_zero_correlation_and_stays_finite():
    """A coefficient that does not move (in the synthesis or in the reference) has no correlation:
    it scores 0, never NaN, and the GV ratio uses a floored reference variance."""
    ref = np.stack([np.linspace(0, 1, 30), np.sin(np.arange(30.0))], 1)
    flat_syn = ref.copy()
    flat_syn[:, 1] = 0.5
    s = utterance_scores(ref, flat_syn, num_coefficients=2)
    assert s["correlation"] == pytest.approx(0.5)  # (1 + 0) / 2
    flat_ref = ref.copy()
    flat_ref[:, 1] = 0.0
    s = utterance_scores(flat_ref, ref, num_coefficients=2)
    assert s["correlation"] == pytest.approx(0.5) and np.isfinite(s["gv_ratio"])
    both = utterance_scores(flat_ref[:, 1:], flat_ref[:, 1:], num_coefficients=1)
    assert both["correlation"] == 0.0 and both["gv_ratio"] == 0.0
    with pytest.raises(ValueError, match="no synthesis for 2 reference utterance\\(s\\), e.g. a$"):
        system_scores({"a": ref, "b": ref, "c": ref}, {"c": ref})


def test_scores_match_hand_computed_values():
    ref = np.zeros((4, 6))
    ref[:, 0] = [1, 2, 3, 4]
    ref[:, 1] = [1, 0, 1, 0]
    syn = ref.copy()
    syn[:, 0] = [2, 4, 6, 8]  # perfectly correlated, RMSE sqrt(mean([1,4,9,16])) = sqrt(7.5)
    syn[:, 1] = [0, 1, 0, 1]  # anti-correlated, RMSE 1
    s = utterance_scores(ref, syn, num_coefficients=2)
    assert s["correlation"] == pytest.approx(0.0)
    assert s["rmse"] == pytest.approx((np.sqrt(7.5) + 1) / 2)
    assert s["gv_ratio"] == pytest.approx((4.0 + 1.0) / 2)
    total = system_scores({"a": ref, "b": ref}, {"a": syn, "b": ref}, num_coefficients=2)
    assert total["rmse"]["mean"] == pytest.approx((np.sqrt(7.5) + 1) / 4)
    assert total["correlation"]["mean"] == pytest.approx(0.5) and total["correlation"]["std"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="no synthesis for 1 reference utterance"):
        system_scores({"a": ref, "c": ref}, {"a": syn})


def test_scores_rmse_means_removed_and_landmark_error_match_hand_computed_values():
    """RMSE with the means removed, and the landmark error in pixels and % of the IOD, by hand: a
    two-mode AAM whose modes move every landmark by 1/sqrt(34) in x and in y, at a pose that doubles
    the size."""
    from vsynth.aam.model import AAM

    ref = np.zeros((4, 2))
    ref[:, 0] = [1, 2, 3, 4]
    ref[:, 1] = [1, 0, 1, 0]
    syn = np.stack([[2.0, 4, 6, 8], [0.0, 1, 0, 1]], 1)
    # centred: [-1.5, -0.5, 0.5, 1.5] against [-3, -1, 1, 3], and [.5, -.5, .5, -.5] against its negation
    s = utterance_scores(ref, syn, num_coefficients=2)
    assert s["rmse_centred"] == pytest.approx((np.sqrt(1.25) + 1.0) / 2)
    offset = utterance_scores(ref, ref + [3.0, -1.0], num_coefficients=2)
    assert offset["rmse_centred"] == pytest.approx(0.0, abs=1e-12) and offset["rmse"] == pytest.approx(2.0)
    modes = np.zeros((2, 68))
    modes[0, 0::2] = modes[1, 1::2] = 1 / np.sqrt(34)
    e = np.zeros(0)
    model = AAM(
        mean_shape=np.random.default_rng(0).normal(size=(34, 2)), shape_modes=modes, shape_eigenvalues=np.ones(2),
        margin=np.eye(34), triangles=np.zeros((0, 3), int), texture_mean=e, texture_modes=np.zeros((0, 0)),
        texture_eigenvalues=e, grey_mean=e, grey_modes=np.zeros((0, 0)), shape_weight=1.0,
        combined_mean=np.zeros(2), combined_modes=np.eye(2), combined_eigenvalues=np.ones(2), channels=1,
    )
    pose = np.array([1.0, 0.0, 5.0, -2.0])  # scale 2, a shift that cancels
    a = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    b = np.array([[3.0, 4.0], [1.0, 1.0], [2.0, 0.0]])  # the first frame 5 / sqrt(34) away, the rest on it
    s = utterance_scores(a, b, num_coefficients=2, shape_model=(model, pose), iod=40.0)
    px = (2 * 5 / np.sqrt(34) + 0 + 0) / 3
    assert s["landmark_px"] == pytest.approx(px) and s["landmark_iod"] == pytest.approx(100 * px / 40.0)
    assert "landmark_iod" not in utterance_scores(a, b, 2, shape_model=(model, pose))
    one = utterance_scores(a[:1], b[:1], 2, shape_model=(model, pose))  # a frame of more coefficients than frames
    assert one["landmark_px"] == pytest.approx(2 * 5 / np.sqrt(34))
    total = system_scores({"u": a, "v": a}, {"u": b, "v": a}, 2, shape_model=(model, pose), iod=40.0)
    assert total["landmark_px"] == {"mean": pytest.approx(px / 2), "std": pytest.approx(px / 2)}


def test_score_tool_writes_results(tmp_path):
    import kaldiio

    rng = np.random.default_rng(0)
    ref = {f"u{i}": rng.normal(size=(50, 6)).astype(np.float32) for i in range(3)}
    (tmp_path / "frame_rate").write_text("100\n")  # both streams' rate, in the dir beside them
    with kaldiio.WriteHelper(f"ark,scp:{tmp_path}/ref.ark,{tmp_path}/ref.scp") as w:
        for k, v in ref.items():
            w(k, v)
    with kaldiio.WriteHelper(f"ark,scp:{tmp_path}/syn.ark,{tmp_path}/syn.scp") as w:
        for k, v in ref.items():
            w(k, v + rng.normal(0, 0.1, v.shape).astype(np.float32))
    run(
        [
            str(ROOT / ".venv/bin/python"),
            "-m",
            "vsynth.bin.score",
            f"{tmp_path}/ref.scp",
            str(tmp_path / "out"),
            f"D={tmp_path}/syn.scp",
        ],
        tmp_path,
    )
    d = json.loads((tmp_path / "out" / "D.json").read_text())
    assert d["correlation"]["mean"] > 0.98 and d["utterances"] == 3
    assert "| D | - | - | 0.9" in (tmp_path / "out" / "RESULTS.md").read_text()  # Table 3
    assert "| PH | - | - | 0.9" in (tmp_path / "out" / "RESULTS.md").read_text()  # Table 5: PH is D


def test_dropout_keeps_about_half_scaled_and_is_identity_in_eval():
    from vsynth.dnn.model import Dropout

    drop = Dropout(0.5)
    x = torch.ones(200, 300)
    drop.seed(7)
    y = drop(x)
    assert set(torch.unique(y).tolist()) == {0.0, 2.0}
    assert abs(float((y > 0).float().mean()) - 0.5) < 0.01
    assert not torch.equal(drop(x), y)  # the next call draws another mask
    drop.seed(7)
    assert torch.equal(drop(x), y)  # deterministic given the seed
    drop.seed(8)
    assert abs(float(((drop(x) > 0) == (y > 0)).float().mean()) - 0.5) < 0.01  # another seed: independent
    assert abs(float((Dropout(0.2)(x) > 0).float().mean()) - 0.8) < 0.01
    # A share of a global batch draws that share's rows of the whole batch's mask.
    drop.seed(7)
    drop.rows = (50, 120, 200)
    assert torch.equal(drop(x[50:120]), y[50:120])
    assert torch.equal(drop.eval()(x), x)
    with pytest.raises(ValueError, match="dropout"):
        Dropout(1.0)


def test_results_put_oracle_rows_apart_from_the_headline(tmp_path):
    """Rows that read DVs off the test video are in their own labelled section, never the headline."""
    from vsynth.scoring.report import seed_systems, write_results

    def s(c):
        return {k: {"mean": c, "std": 0.01} for k in ("correlation", "rmse", "rmse_centred", "gv_ratio")}

    scores = {"D": s(0.70), "PHDV_oracle": s(0.90), "PHDV_matched": s(0.72), "DVdecode_oracle": s(0.60)}
    protocol = {"corpus": "GRID", "speaker": "s1", "utterances": {"train": 5, "dev": 1, "test": 2}}
    write_results(scores, tmp_path / "R.md", 2, protocol)
    text = (tmp_path / "R.md").read_text()
    head, oracle = text.split("## Oracle conditions")
    assert "| PH | - | - | 0.700" in head and "| PHDV | predicted | predicted (jackknife) | 0.720" in head
    assert "0.900" not in head and "| PHDV | oracle | oracle | 0.900" in oracle
    assert "| DV-decode | oracle | no DNN | 0.600" in oracle
    assert text.index("## Protocol") < text.index("## Speech units") and "5 train, 1 dev, 2 test" in text
    by_name = {s.name: s for s in seed_systems()}
    assert (by_name["DV_pred"].dvs_at_test, by_name["DV_pred"].dvs_in_training) == ("predicted", "oracle")
    assert "PHDV" not in by_name  # one name a condition: the oracle row is PHDV_oracle


def test_results_show_text_only_rows_beside_their_aligned_rows(tmp_path):
    """Text-only rows (timings predicted) sit in their own section, each after the same network on
    aligned timings, and are in no other table."""
    from vsynth.scoring.report import seed_systems, write_results

    def s(c):
        return {k: {"mean": c, "std": 0.01} for k in ("correlation", "rmse", "rmse_centred", "gv_ratio")}

    scores = {
        "D": s(0.70),
        "D_text": s(0.69),
        "D_text_ends": s(0.55),
        "PHDV_matched": s(0.72),
        "PHDV_matched_text": s(0.71),
        "B": s(0.6),
    }
    write_results(scores, tmp_path / "R.md", 2)
    text = (tmp_path / "R.md").read_text()
    section = text.split("## From text alone")[1].split("## ")[0]
    rows = [r for r in section.splitlines() if r.startswith("| PH")]
    assert [r.split(" | ")[1] for r in rows] == [
        "aligned",
        "text only, warped through the phone boundaries",
        "text only, stretched end to end",
        "aligned",
        "text only, warped through the phone boundaries",
    ]
    assert (
        "0.690" in rows[1]
        and "0.550" in rows[2]
        and "| PHDV | aligned | predicted | predicted (jackknife) | 0.720" in section
    )
    assert "0.690" not in text.replace(section, "") and "## Other systems" not in text
    table = seed_systems()
    by_name = {s.name: s for s in table}
    assert by_name["PHDV_matched_text_ends"].timing == "text_ends"
    assert by_name["PHDV_matched_text"].aligned_twin(table).name == "PHDV_matched"
