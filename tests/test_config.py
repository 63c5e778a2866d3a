"""Settings files: every shipped config loads, variants inherit through base:, and a missing,
unknown or looping setting is an error naming the file."""

import dataclasses

import pytest
from conftest import ROOT, run

from vsynth.aam.config import AamConfigError, load_aam_config
from vsynth.dnn.train import load_dnn_config
from vsynth.dv.learn import load_dv_config
from vsynth.utils.config import read_settings, settings_files


def test_every_shipped_config_loads_with_every_value_stated():
    aam = load_aam_config(ROOT / "conf/aam.yaml")
    assert aam.margin == 0.06 and aam.dim == 30 and isinstance(aam.frame_rate, float)
    assert load_dv_config(ROOT / "conf/dv.yaml").num_classes == 160
    default = load_dnn_config(ROOT / "conf/dnn/default.yaml")
    assert (default.hidden_layers, default.hidden_units, default.batch_size) == (3, 256, 100)
    paper = load_dnn_config(ROOT / "conf/dnn/paper_5x3000.yaml")
    assert (paper.hidden_layers, paper.hidden_units, paper.max_epochs) == (5, 3000, 100)
    # The variant changes only what it states.
    assert dataclasses.replace(paper, hidden_layers=3, hidden_units=256, max_epochs=10, patience=3) == default
    assert [p.name for p in settings_files(ROOT / "conf/dnn/paper_5x3000.yaml")] == [
        "paper_5x3000.yaml",
        "paper_3x3000.yaml",
        "default.yaml",
    ]


def test_missing_unknown_and_looping_settings_name_the_file(tmp_path):
    partial = tmp_path / "partial.yaml"
    partial.write_text("num_frames: 10\n")
    with pytest.raises(AamConfigError, match=f"{partial}: missing setting\\(s\\) phone_frames, frame_step, max_videos"):
        load_aam_config(partial)
    typo = tmp_path / "typo.yaml"
    typo.write_text(f"base: {ROOT / 'conf/aam.yaml'}\nmargn: 0.1\n")
    with pytest.raises(AamConfigError, match=f"{typo}: unknown setting\\(s\\) margn"):
        load_aam_config(typo)
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("base: b.yaml\n")
    b.write_text("base: a.yaml\n")
    with pytest.raises(ValueError, match="chain loops back"):
        read_settings(a)
    nowhere = tmp_path / "nowhere.yaml"
    nowhere.write_text("base: missing.yaml\n")
    with pytest.raises(ValueError, match=f"{nowhere}: base 'missing.yaml' is not a file"):
        read_settings(nowhere)


def test_show_config_resolves_and_ignores_comments(tmp_path):
    one = tmp_path / "one.yaml"
    one.write_text(f"# a comment\nbase: {ROOT / 'conf/dnn/default.yaml'}\nhidden_units: 64   # smaller\n")
    two = tmp_path / "two.yaml"
    two.write_text(f"base: {ROOT / 'conf/dnn/default.yaml'}\nhidden_units: 64\n")
    show = [str(ROOT / ".venv/bin/python"), "-m", "vsynth.bin.show_config"]
    a, b = run([*show, str(one)], tmp_path).stdout, run([*show, str(two)], tmp_path).stdout
    assert a == b and "hidden_units: 64\n" in a and "learning_rate: 0.1\n" in a
    bad = run([*show, str(tmp_path / "absent.yaml")], tmp_path, check=False)
    assert bad.returncode == 1 and "absent.yaml" in bad.stderr


def test_the_dv_predictor_config_states_every_value_and_its_decoder_grid(tmp_path):
    from vsynth.dv.predict import WEIGHTS, load_predictor_config

    shortest = load_dv_config(ROOT / "conf/dv.yaml").min_length_ms
    c = load_predictor_config(ROOT / "conf/dvpred.yaml", shortest)
    assert c.features == "D" and c.folds >= 2 and c.min_ms == shortest
    assert all(isinstance(getattr(c, w), list) and getattr(c, w) for w in WEIGHTS)
    tiny = load_predictor_config(ROOT / "tests/data/dvpred_tiny.yaml", shortest)
    assert tiny.folds == 2 and tiny.segment_bonus == [0.0] and tiny.min_ms == c.min_ms
    restated = tmp_path / "restated.yaml"  # the shortest DV is stage 4's alone
    restated.write_text(f"base: {ROOT / 'conf/dvpred.yaml'}\nmin_ms: 40\n")
    with pytest.raises(ValueError, match="min_ms is not a predictor setting: it is stage 4's min_length_ms"):
        load_predictor_config(restated, shortest)


# Every settings class that load_dataclass reads, with its shipped file, its loader and what else the
# loader takes (a setting given by the caller is range-checked as one from the file).
CONFIGS = {
    "AamConfig": ("vsynth.aam.config", "load_aam_config", "conf/aam.yaml"),
    "DnnConfig": ("vsynth.dnn.train", "load_dnn_config", "conf/dnn/default.yaml"),
    "SeqConfig": ("vsynth.dnn.seqconfig", "load_seq_config", "conf/dnn/window.yaml"),
    "DvConfig": ("vsynth.dv.learn", "load_dv_config", "conf/dv.yaml"),
    "PredictorConfig": ("vsynth.dv.predict", "load_predictor_config", "conf/dvpred.yaml", {"min_ms": 40.0}),
    "HsmmConfig": ("vsynth.hsmm.model", "load_hsmm_config", "conf/hsmm.yaml"),
    "DominanceConfig": ("vsynth.dominance.model", "load_dominance_config", "conf/dominance.yaml"),
    "DurationConfig": ("vsynth.duration.model", "load_duration_config", "conf/duration.yaml"),
    "G2PConfig": ("vsynth.text.g2p", "load_g2p_config", "conf/g2p.yaml"),
    "SyntheticConfig": ("vsynth.synthetic.corpus", "load_config", "conf/synthetic.yaml"),
    "AcousticConfig": ("vsynth.acoustic.model", "load_acoustic_config", "conf/acoustic/blstm.yaml"),
    "ClosureSettings": ("vsynth.aam.closures", "load_settings", "conf/closures.yaml"),
}


def _just_outside(spec: str, tp) -> list:
    """Values just outside each finite bound of an interval, of the field's type."""
    import math
    import typing

    from vsynth.utils.config import _INTERVAL

    m = _INTERVAL.match(spec)
    lo, hi = float(m.group(2)), float(m.group(3))
    listed = tp is list or typing.get_origin(tp) is list
    base = (typing.get_args(tp) or (float,))[0] if listed else tp
    options = typing.get_args(base)  # of a union such as int | None
    integer = base is int or int in options and float not in options
    step = 1 if integer else 1e-6 * max(1.0, abs(lo) if math.isfinite(lo) else 1.0)
    out = []
    if math.isfinite(lo):
        v = lo if m.group(1) == "(" else lo - step
        out.append(int(v) if integer else float(v))
    if math.isfinite(hi):
        v = hi if m.group(4) == ")" else hi + (1 if integer else 1e-6 * max(1.0, abs(hi)))
        out.append(int(v) if integer else float(v))
    return [[v] if listed else v for v in out]


def test_every_declared_config_range_is_enforced_naming_the_key(tmp_path):
    """Each settings class keeps its RANGES on the class load_dataclass reads (an aam.yaml with
    margin: 7 once loaded), and a value just outside each finite bound is refused with the key."""
    import importlib
    import re
    import typing

    used = set(re.findall(r"load_dataclass\((\w+)", "".join(p.read_text() for p in (ROOT / "src").rglob("*.py"))))
    assert used - {"cls"} == set(CONFIGS), "a settings class this test does not walk"
    checked = 0
    for name, (module, loader, shipped, *given) in CONFIGS.items():
        mod = importlib.import_module(module)
        cls, given = getattr(mod, name), given[0] if given else {}

        def load(path, **changed):
            return getattr(mod, loader)(path, **{**given, **changed})

        load(ROOT / shipped)  # the shipped values lie inside
        assert cls.RANGES and "RANGES" not in {f.name for f in dataclasses.fields(cls)}, name
        hints = typing.get_type_hints(cls)
        for key, spec in cls.RANGES.items():
            assert key in hints, (name, key)
            for value in _just_outside(spec, hints[key]):
                bad = tmp_path / f"{name}_{key}.yaml"
                bad.write_text(f"base: {ROOT / shipped}\n" + ("" if key in given else f"{key}: {value!r}\n"))
                with pytest.raises(ValueError, match=f"setting '{key}' must lie in") as e:
                    load(bad, **({key: value} if key in given else {}))
                assert str(bad) in str(e.value), (name, key)
                checked += 1
    assert checked > 60, checked
    for key, value in (("margin", 7), ("tolerance", -1), ("bad_sigma", -3)):  # the cases
        bad = tmp_path / f"aam_{key}.yaml"
        bad.write_text(f"base: {ROOT / 'conf/aam.yaml'}\n{key}: {value}\n")
        with pytest.raises(AamConfigError, match=f"setting '{key}' must lie in"):
            load_aam_config(bad)
