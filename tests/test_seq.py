"""Issue 40: the sequence models (sliding window, BLSTM/BGRU, Transformer), MGE training, their
numpy forward passes, checkpoints and configs."""

import dataclasses

import numpy as np
import pytest
import torch
from conftest import ROOT

from vsynth.dnn.data import FrameSet
from vsynth.dnn.mge import MlpgFunction, generation_terms, mlpg_transpose
from vsynth.dnn.seq import build_seq_model
from vsynth.dnn.seqconfig import SeqConfig, check_arch, load_seq_config
from vsynth.dnn.seqinfer import SeqNetwork, load_seq_trained
from vsynth.dnn.seqtrain import pad_batch, train_seq
from vsynth.features.frames import ID_COLUMNS, NUMERIC_NAMES, Compact, active_indices, dimension
from vsynth.features.outputs import with_deltas
from vsynth.mlpg import banded_normal_equations, mlpg
from vsynth.utils.config import ConfigError

NUM_DVS = 5
PH_GROUPS = ["ph_window", "ph_context", "ph_acoustic", "ph_position", "syl_ph", "word"]
WINDOW = 3
OUT = 6  # two static dimensions with their deltas
RATE = 100.0

BASE = dict(
    loss="mse", input_units=12, hidden_units=8, dropout=0.0, learning_rate=0.01, batch_utts=3, max_epochs=3,
    patience=5, min_delta=0.0, seed=0, threads=1,
)
MODELS = {
    "ffn": dict(model="ffn", hidden_layers=2),
    "window": dict(model="window", hidden_layers=2, input_window_ms=30.0, output_window_ms=20.0),
    "window_taps": dict(
        model="window", hidden_layers=1, input_window_ms=40.0, output_window_ms=10.0, input_step_ms=20.0
    ),
    "bgru": dict(model="rnn", cell="gru", layers=2, bidirectional=True),
    "blstm": dict(model="rnn", cell="lstm", layers=2, bidirectional=True),
    "lstm": dict(model="rnn", cell="lstm", layers=1, bidirectional=False),
    "blstm_r3": dict(model="rnn", cell="lstm", layers=1, bidirectional=True, frames_per_step=3),
    "transformer": dict(model="transformer", layers=2, heads=2, ff_units=16),
    "causal_tf": dict(model="transformer", layers=1, heads=2, ff_units=16, causal=True),
    "transformer_r2": dict(model="transformer", layers=1, heads=2, ff_units=16, frames_per_step=2),
}


def config(name: str, **changes) -> SeqConfig:
    return SeqConfig(**{**BASE, **MODELS[name], **changes})


def random_compact(n, rng):
    ids = np.zeros((n, len(ID_COLUMNS)), np.int32)
    ids[:, 0] = np.repeat(rng.integers(0, 41, n // 5 + 1), 5)[:n]
    ids[:, 1:6] = rng.integers(0, 41, (n, 5))
    ids[:, 6] = np.repeat(rng.integers(1, NUM_DVS + 1, n // 7 + 1), 7)[:n]
    ids[:, 7:12] = rng.integers(0, NUM_DVS + 1, (n, 5))
    return Compact(ids, rng.normal(size=(n, len(NUMERIC_NAMES))).astype(np.float32))


def frame_set(compacts, groups=PH_GROUPS, targets=None) -> FrameSet:
    parts = [active_indices(c, groups, NUM_DVS, WINDOW) for c in compacts]
    lengths = [len(c.ids) for c in compacts]
    offsets = np.r_[0, np.cumsum(lengths)]
    y = np.zeros((offsets[-1], OUT), np.float32) if targets is None else np.vstack(targets).astype(np.float32)
    return FrameSet([f"u{k}" for k in range(len(compacts))], offsets, np.vstack([p[0] for p in parts]),
                    np.vstack([p[1] for p in parts]).astype(np.float32), y,
                    dimension(groups, NUM_DVS, WINDOW), WINDOW)


def positions(groups=PH_GROUPS):
    c = Compact(np.zeros((1, len(ID_COLUMNS)), np.int32), np.zeros((1, len(NUMERIC_NAMES)), np.float32))
    return active_indices(c, groups, NUM_DVS, WINDOW)[2]


def model_of(name, groups=PH_GROUPS, **changes):
    return build_seq_model(config(name, **changes), dimension(groups, NUM_DVS, WINDOW), positions(groups), OUT, RATE)


def numpy_net(model):
    state = {k: v.detach().numpy().copy() for k, v in model.state_dict().items()}
    return SeqNetwork(state, model.config.arch(), RATE)


@pytest.mark.parametrize("name", list(MODELS))
def test_padded_batches_give_each_utterance_what_it_gets_alone_and_zero_past_its_end(name):
    rng = np.random.default_rng(1)
    data = frame_set([random_compact(n, rng) for n in (23, 9, 16)])
    model = model_of(name).eval()
    with torch.no_grad():
        active, dense, mask, _, lengths = pad_batch(data, [0, 1, 2], with_targets=False)
        batch = model(active, dense, mask)
        assert batch.shape == (3, 23, OUT)
        for i, n in enumerate(lengths):
            assert torch.all(batch[i, n:] == 0)
            alone = model(*pad_batch(data, [i], with_targets=False)[:3])
            assert torch.allclose(batch[i, :n], alone[0], atol=1e-5), name
    # the numpy forward pass of synthesis computes the same
    net = numpy_net(model)
    for i, n in enumerate(lengths):
        s = slice(int(data.offsets[i]), int(data.offsets[i + 1]))
        np.testing.assert_allclose(net(data.active[s], data.dense[s]), batch[i, :n].numpy(), atol=2e-5)


# The first frame whose output changes when the inputs change from frame 22 on: the phone window
# reaches 3 frames ahead, the sliding window 3 more in and 2 out; a bidirectional model reaches back
# to the first frame, a causal one not before the change (beyond its frame's own phone window).
@pytest.mark.parametrize("name,first_changed", [
    ("bgru", 0), ("blstm", 0), ("transformer", 0), ("blstm_r3", 0),
    ("window", 22 - 3 - 3 - 2), ("window_taps", 22 - 3 - 4 - 1),
    ("ffn", 22 - 3), ("lstm", 22 - 3), ("causal_tf", 22 - 3),
])
def test_bidirectional_models_see_later_inputs_and_causal_ones_do_not(name, first_changed):
    rng = np.random.default_rng(2)
    c = random_compact(30, rng)
    later = Compact(c.ids.copy(), c.numerics.copy())
    later.ids[22:, :6] = (later.ids[22:, :6] + 7) % 41  # the phones from frame 22 on
    later.numerics[22:] += 1.0
    model = model_of(name).eval()
    with torch.no_grad():
        a = model(*pad_batch(frame_set([c]), [0], with_targets=False)[:3])[0]
        b = model(*pad_batch(frame_set([later]), [0], with_targets=False)[:3])[0]
    changed = [t for t in range(30) if not torch.allclose(a[t], b[t], atol=1e-7)]
    assert changed[0] == first_changed, name


@pytest.mark.parametrize("name", ["ffn", "blstm", "transformer"])
def test_a_phone_only_system_ignores_the_dv_columns(name):
    rng = np.random.default_rng(3)
    c = random_compact(40, rng)
    other = Compact(c.ids.copy(), c.numerics.copy())
    other.ids[:, 6:] = rng.integers(1, NUM_DVS + 1, (40, 6))
    dv_numerics = [i for i, n in enumerate(NUMERIC_NAMES) if n.startswith(("dv_", "syl_dv"))]
    other.numerics[:, dv_numerics] = rng.normal(size=(40, len(dv_numerics)))
    model = model_of(name).eval()
    net = numpy_net(model)
    x, y = frame_set([c]), frame_set([other])
    np.testing.assert_array_equal(net(x.active, x.dense), net(y.active, y.dense))
    groups = PH_GROUPS + ["dv_window", "dv_position"]
    with_dvs = numpy_net(model_of(name, groups).eval())
    x, y = frame_set([c], groups), frame_set([other], groups)
    assert not np.allclose(with_dvs(x.active, x.dense), with_dvs(y.active, y.dense))


def test_mlpg_gradient_is_its_transpose_and_matches_finite_differences():
    rng = np.random.default_rng(4)
    t, d = 12, 2
    means = torch.tensor(rng.normal(size=(t, 3 * d)), dtype=torch.float64, requires_grad=True)
    variances = rng.uniform(0.5, 2.0, 3 * d)
    out = MlpgFunction.apply(means, variances)
    np.testing.assert_allclose(out.detach().numpy(), mlpg(means.detach().numpy(), variances), atol=1e-12)
    assert torch.autograd.gradcheck(lambda m: MlpgFunction.apply(m, variances), (means,), eps=1e-6, atol=1e-7)
    # dL/dmu for L = sum(g * c): column by column against the dense map's transpose
    bands, _ = banded_normal_equations(means.detach().numpy(), variances)
    g = rng.normal(size=(t, d))
    dense = np.zeros((t * d, 3 * t * d))
    for j in range(3 * t * d):
        e = np.zeros(3 * t * d)
        e[j] = 1.0
        dense[:, j] = mlpg(e.reshape(t, 3 * d), variances).ravel()
    np.testing.assert_allclose(mlpg_transpose(g, variances, bands).ravel(), dense.T @ g.ravel(), atol=1e-10)


def test_mge_loss_is_the_trajectory_error_and_its_gradient_matches_finite_differences():
    rng = np.random.default_rng(5)
    t = 15
    mean, std = rng.normal(size=OUT), rng.uniform(0.5, 2.0, OUT)
    statics = np.cumsum(rng.normal(size=(t, OUT // 3)), 0)
    targets = ((with_deltas(statics) - mean) / std)[None]
    pred = torch.tensor(rng.normal(size=(1, t, OUT)), dtype=torch.float64, requires_grad=True)
    tg = torch.tensor(targets, dtype=torch.float64)
    loss, spread = generation_terms(pred, tg, [t], mean, std)
    c = mlpg(pred.detach().numpy()[0] * std + mean, std**2)
    expected = (((c - statics) / std[: OUT // 3]) ** 2).mean()
    assert float(loss.detach()) == pytest.approx(expected, rel=1e-6)  # the targets went through float32
    # the exact trajectory scores zero error
    perfect = torch.tensor(((with_deltas(statics).astype(np.float64) - mean) / std)[None])
    assert float(generation_terms(perfect, tg, [t], mean, std)[0]) < 1e-3
    loss.backward()
    k = (3, 4)
    eps = 1e-6
    for sign in (1, -1):
        p = pred.detach().clone()
        p[0, k[0], k[1]] += sign * eps
        if sign == 1:
            up = float(generation_terms(p, tg, [t], mean, std)[0])
        else:
            down = float(generation_terms(p, tg, [t], mean, std)[0])
    assert float(pred.grad[0, k[0], k[1]]) == pytest.approx((up - down) / (2 * eps), rel=1e-5)
    assert float(spread.detach()) >= 0.0


def toy_data(rng, n_utts=6):
    compacts = [random_compact(int(rng.integers(15, 30)), rng) for _ in range(n_utts)]
    targets = []
    for c in compacts:
        statics = np.stack([np.sin(c.ids[:, 0] / 7.0), np.cos(c.ids[:, 0] / 5.0)], 1)
        targets.append(with_deltas(statics))
    y = np.vstack(targets)
    mean, std = y.mean(0), y.std(0) + 1e-3
    data = frame_set(compacts, targets=[(t - mean) / std for t in targets])
    return data, {"outputs_mean": mean, "outputs_std": std}


@pytest.mark.parametrize("loss", ["mse", "mge", "mse then mge"])
def test_training_is_deterministic_given_its_seed_and_resumes_to_the_same_files(tmp_path, loss):
    rng = np.random.default_rng(6)
    data, stats = toy_data(rng)
    dev, _ = toy_data(rng, 3)
    dev.targets = ((dev.targets * stats["outputs_std"] + stats["outputs_mean"] - stats["outputs_mean"])
                   / stats["outputs_std"]).astype(np.float32)
    refine = dict(loss="mge", mse_epochs=1, mge_learning_rate=0.001) if loss == "mse then mge" else dict(loss=loss)
    c = config("blstm", dropout=0.2, max_epochs=3, **refine)
    logs = []
    h1 = train_seq(c, data, dev, positions(), stats, RATE, tmp_path / "a", log=logs.append)
    h2 = train_seq(c, data, dev, positions(), stats, RATE, tmp_path / "b", log=logs.append)
    assert h1["dev"] == h2["dev"] and len(h1["dev"]) == 3
    if loss == "mse then mge":  # epoch 1 on the frame MSE, then MGE from its network
        assert h1["dev"][0] == h1["dev_frame_mse"][0] and h1["dev"][1:] == h1["dev_generation"][1:]
        assert any("MGE from the frame-MSE network" in line for line in logs)
    short = dataclasses.replace(c, max_epochs=2)  # a run stopped after epoch 2, then resumed
    train_seq(short, data, dev, positions(), stats, RATE, tmp_path / "c", log=logs.append)
    h3 = train_seq(c, data, dev, positions(), stats, RATE, tmp_path / "c", resume=True, log=logs.append)
    assert any("resuming from" in line for line in logs)
    assert h3["dev"] == h1["dev"]
    a = torch.load(tmp_path / "a/best.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "c/best.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    # the other seed learns another network
    h4 = train_seq(dataclasses.replace(c, seed=1), data, dev, positions(), stats, RATE, tmp_path / "d", log=logs.append)
    assert h4["dev"] != h1["dev"]
    # the checkpoint runs without torch, and fits only inputs of its shape
    net = load_seq_trained(tmp_path / "a/best.pt", RATE, data.dim, data.dense.shape[1], OUT)
    assert net(data.active[:20], data.dense[:20]).shape == (20, OUT)
    with pytest.raises(ValueError, match="does not fit inputs"):
        load_seq_trained(tmp_path / "a/best.pt", RATE, data.dim + 1, data.dense.shape[1], OUT)


def test_a_checkpoint_of_one_architecture_is_refused_by_another(tmp_path):
    rng = np.random.default_rng(7)
    data, stats = toy_data(rng, 4)
    c = config("blstm", max_epochs=1)
    train_seq(c, data, data, positions(), stats, RATE, tmp_path / "m", log=lambda *_: None)
    state = torch.load(tmp_path / "m/best.pt", weights_only=False)
    with pytest.raises(ValueError, match="a checkpoint of model 'rnn', not of model 'transformer'"):
        check_arch(state["arch"], config("transformer"), "best.pt")
    with pytest.raises(ValueError, match=r"another rnn network: cell 'lstm' \(config: 'gru'\)"):
        check_arch(state["arch"], config("bgru"), "best.pt")
    # a sequence model's checkpoint is not read as the seed's DNN, nor the other way round
    from vsynth.dnn.infer import load_trained

    with pytest.raises(ValueError, match="a checkpoint of sequence model 'rnn', not of the seed's DNN"):
        load_trained(tmp_path / "m/best.pt", data.dim, positions(), OUT)
    torch.save({"model": {"sparse.weight": torch.zeros(3, 2)}}, tmp_path / "dnn.pt")
    with pytest.raises(ValueError, match="a checkpoint of the seed's DNN, not of a sequence model"):
        load_seq_trained(tmp_path / "dnn.pt", RATE, data.dim, data.dense.shape[1], OUT)
    # resuming a run of another architecture in the same dir starts afresh, saying why
    logs = []
    train_seq(config("transformer", max_epochs=1), data, data, positions(), stats, RATE, tmp_path / "m",
              resume=True, log=logs.append)
    assert any("not resuming" in line for line in logs)


def _write(tmp_path, text):
    p = tmp_path / "net.yaml"
    p.write_text(text)
    return p


def test_configs_name_an_unknown_model_or_a_bad_setting_by_its_key(tmp_path):
    for shipped in sorted((ROOT / "conf/dnn").glob("*.yaml")):
        from vsynth.dnn.train import load_network_config

        load_network_config(shipped)  # every shipped config loads
    good = "\n".join(f"{k}: {v}" for k, v in {**BASE, "model": "rnn", "cell": "lstm"}.items())
    assert load_seq_config(_write(tmp_path, good)).cell == "lstm"
    with pytest.raises(ConfigError, match="'model' must be one of dnn, ffn, window, rnn, transformer, got 'cnn'"):
        load_seq_config(_write(tmp_path, good.replace("model: rnn", "model: cnn")))
    with pytest.raises(ConfigError, match="setting 'cell' must be gru or lstm"):
        load_seq_config(_write(tmp_path, good.replace("cell: lstm", "cell: rnn")))
    with pytest.raises(ConfigError, match="setting 'dropout' must lie in"):
        load_seq_config(_write(tmp_path, good.replace("dropout: 0.0", "dropout: 1.5")))
    with pytest.raises(ConfigError, match="setting 'loss' must be one of mse, mge"):
        load_seq_config(_write(tmp_path, good.replace("loss: mse", "loss: l1")))
    with pytest.raises(ConfigError, match=r"setting\(s\) heads do not apply to model 'rnn'"):
        load_seq_config(_write(tmp_path, good + "\nheads: 4"))
    with pytest.raises(ConfigError, match="setting 'heads' .3. must divide hidden_units .8."):
        text = good.replace("model: rnn", "model: transformer").replace("cell: lstm", "heads: 3")
        load_seq_config(_write(tmp_path, text))
    with pytest.raises(ConfigError, match="unknown setting"):
        load_seq_config(_write(tmp_path, good + "\nhiden_units: 3"))
    from vsynth.dnn.train import load_dnn_config

    with pytest.raises(ConfigError, match="a sequence model's config, not the DNN's"):
        load_dnn_config(_write(tmp_path, good))


def test_a_multi_task_model_learns_the_dvs_beside_the_trajectory_and_synthesises_without_them(tmp_path):
    rng = np.random.default_rng(8)
    data, stats = toy_data(rng, 6)
    data.dv_ids = np.concatenate([np.repeat(np.arange(1, 4), 10)[: int(n)] for n in np.diff(data.offsets)])
    c = config("blstm", dv_weight=0.5, max_epochs=2)
    history = train_seq(c, data, data, positions(), stats, RATE, tmp_path / "m", log=lambda *_: None)
    assert len(history["dev_dv_accuracy"]) == 2 and 0.0 <= history["dev_dv_accuracy"][-1] <= 1.0
    state = torch.load(tmp_path / "m/best.pt", weights_only=False)
    assert state["dv_classes"] == 4 and "dv_head.weight" in state["model"]
    # synthesis reads the AAM head only, and the same with or without the DV head's weights
    net = load_seq_trained(tmp_path / "m/best.pt", RATE, data.dim, data.dense.shape[1], OUT)
    model = build_seq_model(c, data.dim, positions(), OUT, RATE, dv_classes=4).eval()
    model.load_state_dict(state["model"])
    with torch.no_grad():
        expected = model(*pad_batch(data, [0], with_targets=False)[:3])[0].numpy()
    np.testing.assert_allclose(net(data.active[: data.offsets[1]], data.dense[: data.offsets[1]]), expected, atol=2e-5)
    data.dv_ids = None
    with pytest.raises(ValueError, match="needs the frames' DV ids"):
        train_seq(c, data, data, positions(), stats, RATE, tmp_path / "n", log=lambda *_: None)
