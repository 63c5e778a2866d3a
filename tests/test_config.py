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
    assert dataclasses.replace(paper, hidden_layers=3, hidden_units=256, max_epochs=12, patience=3) == default
    assert [p.name for p in settings_files(ROOT / "conf/dnn/paper_5x3000.yaml")] == [
        "paper_5x3000.yaml",
        "paper_3x3000.yaml",
        "default.yaml",
    ]


def test_missing_unknown_and_looping_settings_name_the_file(tmp_path):
    partial = tmp_path / "partial.yaml"
    partial.write_text("num_frames: 10\n")
    with pytest.raises(AamConfigError, match=f"{partial}: missing setting\\(s\\) frame_step, max_videos"):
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


def test_the_dv_predictor_config_states_every_value_and_its_decoder_grid():
    from vsynth.dv.predict import WEIGHTS, load_predictor_config

    c = load_predictor_config(ROOT / "conf/dvpred.yaml")
    assert c.features == "D" and c.folds >= 2 and c.min_ms == load_dv_config(ROOT / "conf/dv.yaml").min_length_ms
    assert all(isinstance(getattr(c, w), list) and getattr(c, w) for w in WEIGHTS)
    tiny = load_predictor_config(ROOT / "tests/data/dvpred_tiny.yaml")
    assert tiny.folds == 2 and tiny.segment_bonus == [0.0] and tiny.min_ms == c.min_ms
