"""The table of syntheses (vsynth.systems): what the recipe registers, how the table is read and
checked, and the tool the stages ask."""

import pytest
from conftest import ROOT, run

from vsynth.systems import COLUMNS, System, read_systems, recipe_systems, write_systems

PY = str(ROOT / ".venv/bin/python")


def _table():
    dnn = [("A", False), ("D", False), ("PHDV", True)]
    return recipe_systems(dnn, "conf/dnn/tiny.yaml", "conf/hsmm.yaml", "conf/dominance.yaml", ["lm", "grammar"])


def test_the_recipe_registers_each_condition_once():
    table = _table()
    by_name = {s.name: s for s in table}
    assert len(by_name) == len(table)
    assert [s.name for s in table if s.family == "dnn" and s.timing == "aligned"] == [
        "A", "D", "PHDV_oracle", "PHDV_pred", "PHDV_matched"
    ]
    d = by_name["D"]
    assert (d.label, d.tables, d.model_dir) == ("PH", "units,features", "exp/dnn_D_tiny")  # the seed's PH is D
    pred, matched = by_name["PHDV_pred"], by_name["PHDV_matched"]
    assert pred.model_dir == by_name["PHDV_oracle"].model_dir == "exp/dnn_PHDV_tiny"  # one network, two inputs
    assert pred.synth_dir == "exp/dnn_PHDV_tiny/synth/test_dvpred" and matched.model_dir == "exp/dnn_PHDV_matched_tiny"
    assert (matched.dvs_at_test, matched.dvs_in_training) == ("predicted", "predicted (jackknife)")
    assert by_name["DVdecode_pred"].dvs_in_training == "no DNN" and by_name["HSMM"].config == "conf/hsmm.yaml"
    # From text: PH and the matched DV system; from audio: the best no-video network only.
    assert [s.name for s in table if s.timing.startswith("text")] == [
        "D_text", "D_text_ends", "PHDV_matched_text", "PHDV_matched_text_ends"
    ]
    audio = [s for s in table if s.timing == "recognised"]
    assert [(s.name, s.recognition) for s in audio] == [
        ("PHDV_matched_asr_lm", "lm"), ("PHDV_matched_asr_grammar", "grammar")
    ]
    assert all(s.aligned_twin(table) is matched for s in audio)
    assert by_name["D_text"].aligned_twin(table) is d


def test_the_table_round_trips_and_names_bad_lines(tmp_path):
    path = tmp_path / "systems.tsv"
    table = _table()
    assert write_systems(table, path) and not write_systems(table, path)  # unchanged: not rewritten
    assert read_systems(path) == table
    lines = path.read_text().splitlines()
    assert lines[0].split("\t") == list(COLUMNS)
    for bad, message in (
        (lines + [lines[1]], ":{n}: system A is listed twice"),
        (lines + [lines[1].replace("\t-\taligned", "\tfuzzy\taligned").replace("A\t", "Z\t", 1)], ":{n}: dvs 'fuzzy'"),
        (lines + ["A\tB"], ":{n}: 2 columns, expected 12"),
        (["name\tfamily"] + lines[1:], ":? line 1 must name the columns"),
    ):
        path.write_text("\n".join(bad) + "\n")
        with pytest.raises(ValueError, match=message.format(n=len(bad)).replace("?", "")):
            read_systems(path)
    with pytest.raises(ValueError, match="a recognition mode goes with timing 'recognised'"):
        write_systems([System(*(["x"] * 5), "-", "aligned", "lm", "units", "m", "s")], path)
    with pytest.raises(ValueError, match="a DNN-family or acoustic row names its model"):
        write_systems([System("x", "x", "dnn", "D", "c", "-", "aligned", "-", "units", "m", "s")], path)
    with pytest.raises(ValueError, match="no table of syntheses"):
        read_systems(tmp_path / "missing.tsv")


def test_the_tool_writes_the_table_and_selects_rows(tmp_path):
    path = tmp_path / "systems.tsv"
    confs = ["--dnn-conf", "conf/dnn/default.yaml", "--hsmm-conf", "h.yaml", "--dominance-conf", "d.yaml"]
    proc = run([PY, "-m", "vsynth.bin.systems", "write", "--dnn-systems", "D DV", *confs, "--asr-modes", "lm",
                "--exp", str(tmp_path / "exp"), str(path)], ROOT)
    assert f"{path}: 13 systems" in proc.stdout
    assert read_systems(path)[3].name == "DV_matched"  # DV has DV inputs: conf/features/DV.yaml says so
    select = [PY, "-m", "vsynth.bin.systems", "select"]
    rows = run([*select, "--family", "dnn", "--dvs", "- pred", "--columns", "name,dvs", str(path)], ROOT).stdout
    assert rows.splitlines() == ["D\t-", "DV_pred\tpred", "D_text\t-", "D_text_ends\t-"]  # tab-separated
    (tmp_path / "exp/hsmm/synth/test").mkdir(parents=True)
    (tmp_path / "exp/hsmm/synth/test/.done").write_text("")
    done = run([*select, "--names", "HSMM Dominance", "--done", "true", "--scp", str(path)], ROOT).stdout
    assert done == f"HSMM={tmp_path}/exp/hsmm/synth/test/feats.scp\n"
    unknown = run([*select, "--names", "HSMM PHDV_matched", str(path)], ROOT, check=False)
    assert unknown.returncode == 1 and "has no system PHDV_matched" in unknown.stderr
    skipped = run([*select, "--names", "PHDV_matched,HSMM", "--skip-unknown", str(path)], ROOT)
    assert skipped.stdout == "HSMM\n" and "has no system PHDV_matched: left out" in skipped.stderr
    bad = run([PY, "-m", "vsynth.bin.systems", "write", "--dnn-systems", "Q", *confs, str(path)], ROOT, check=False)
    assert bad.returncode == 1 and "Q.yaml: no such feature system" in bad.stderr


def test_sequence_models_are_registered_on_the_inputs_a_user_has(tmp_path):
    dnn = [("D", False), ("PHDV", True)]
    seq = [("conf/dnn/blstm_mge.yaml", "blstm+mge")]
    table = recipe_systems(dnn, "conf/dnn/default.yaml", "conf/hsmm.yaml", "conf/dominance.yaml", ["lm"],
                           seq_confs=seq, seq_features=dnn)
    by_name = {s.name: s for s in table}
    ph, phdv = by_name["D_blstm_mge"], by_name["PHDV_matched_blstm_mge"]
    assert (ph.features, ph.dvs, ph.model, ph.model_dir) == ("D", "-", "blstm+mge", "exp/dnn_D_blstm_mge")
    assert (phdv.dvs, phdv.dvs_in_training, phdv.config) == ("matched", "predicted (jackknife)", seq[0][0])
    assert not any(s.model == "blstm+mge" and s.dvs in ("oracle", "pred") for s in table)  # no video, ever
    assert ph.shown == "PH, blstm+mge" and not ph.is_seed_model and by_name["D"].is_seed_model
    # every timing source a user has: aligned, text (both layings), recognised
    for row in (ph, phdv):
        timings = sorted(s.timing for s in table if s.model_dir == row.model_dir)
        assert timings == ["aligned", "recognised", "text", "text_ends"]
    assert by_name["D_blstm_mge_text"].aligned_twin(table) is ph
    assert by_name["PHDV_matched_asr_lm"].model == "dnn"  # the seed's best no-video network keeps its row
    path = tmp_path / "systems.tsv"
    write_systems(table, path)
    assert read_systems(path) == table
    # the tool reads each config: a bad one is named with its key
    confs = ["--dnn-conf", "conf/dnn/default.yaml", "--hsmm-conf", "h.yaml", "--dominance-conf", "d.yaml"]
    proc = run([PY, "-m", "vsynth.bin.systems", "write", "--dnn-systems", "D", "--seq-confs", "conf/dnn/blstm_mge.yaml",
                "--seq-systems", "D", *confs, str(path)], ROOT)
    assert [s.model for s in read_systems(path) if s.name.startswith("D_blstm")] == ["blstm+mge"] * 3
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: " + str(ROOT / "conf/dnn/blstm_mge.yaml") + "\nmodel: cnn\n")
    proc = run([PY, "-m", "vsynth.bin.systems", "write", "--dnn-systems", "D", "--seq-confs", str(bad), *confs,
                str(path)], ROOT, check=False)
    assert proc.returncode == 1 and "setting 'model' must be one of" in proc.stderr and str(bad) in proc.stderr


def test_two_configs_of_one_sequence_class_are_told_apart_in_the_report():
    """Issue 41's finding: blstm_mge.yaml and blstm_mge_gv.yaml both showed as "PH, blstm+mge"."""
    from vsynth.scoring.report import distinct_labels

    dnn = [("D", False)]
    seq = [("conf/dnn/blstm_mge.yaml", "blstm+mge"), ("conf/dnn/blstm_mge_gv.yaml", "blstm+mge")]
    table = recipe_systems(dnn, "conf/dnn/default.yaml", "conf/hsmm.yaml", "conf/dominance.yaml", ["lm"],
                           seq_confs=seq, seq_features=dnn)
    shown = {s.name: s.shown for s in distinct_labels(table)}
    assert shown["D_blstm_mge"] == "PH, blstm+mge (blstm_mge)"
    assert shown["D_blstm_mge_gv"] == "PH, blstm+mge (blstm_mge_gv)"
    assert shown["D_blstm_mge_gv_text"] == "PH, blstm+mge (blstm_mge_gv)"  # its text row, beside its aligned one
    assert shown["D"] == "PH" and shown["HSMM"] == "HSMM"
    # one config of a class: named as before
    one = recipe_systems(dnn, "conf/dnn/default.yaml", "conf/hsmm.yaml", "conf/dominance.yaml", ["lm"],
                         seq_confs=seq[:1], seq_features=dnn)
    assert {s.shown for s in distinct_labels(one) if s.name.startswith("D_blstm")} == {"PH, blstm+mge"}


def test_config_paths_with_spaces_are_listed_quoted_and_kept_whole(tmp_path):
    """Issue 46: a config in a folder with a space. Lists of configs split as the shell splits words
    (quote an item with a space; one existing path is that path), the path kept whole in the table's
    config column and in select's tab-separated rows, the systems and dirs named without the space."""
    from vsynth.systems import config_tag
    from vsynth.utils.cli import split_list

    confs = tmp_path / "my confs"
    confs.mkdir()
    seq = confs / "blstm mge.yaml"
    seq.write_text(f"base: {ROOT}/conf/dnn/blstm_mge.yaml\n")
    dnn = confs / "dnn small.yaml"
    dnn.write_text(f"base: {ROOT}/conf/dnn/default.yaml\nhidden_units: 64\n")
    assert split_list(f"'{seq}' conf/dnn/blstm_mge.yaml") == [str(seq), "conf/dnn/blstm_mge.yaml"]
    assert split_list(str(seq)) == [str(seq)] and split_list("  ") == [] and split_list("a  b") == ["a", "b"]
    with pytest.raises(ValueError, match="--seq-confs .*quote an item with a space"):
        split_list("'a b.yaml c.yaml", "--seq-confs")
    assert config_tag("my confs/dnn small.yaml") == "dnn_small" and config_tag("conf/a+b.yaml") == "a+b"
    path = tmp_path / "systems.tsv"
    confs_args = ["--dnn-conf", str(dnn), "--hsmm-conf", str(confs / "h m.yaml"), "--dominance-conf", "d.yaml"]
    run([PY, "-m", "vsynth.bin.systems", "write", "--dnn-systems", "D", "--seq-confs", f"'{seq}'", "--seq-systems",
         "D", *confs_args, str(path)], ROOT)
    table = {s.name: s for s in read_systems(path)}
    assert table["D"].model_dir == "exp/dnn_D_dnn_small" and table["D"].config == str(dnn)
    assert table["D_blstm_mge"].config == str(seq) and table["HSMM"].config == str(confs / "h m.yaml")
    rows = run([PY, "-m", "vsynth.bin.systems", "select", "--family", "dnn", "--timing", "aligned", "--columns",
                "name,config,model_dir", str(path)], ROOT).stdout.splitlines()
    assert rows == [f"D\t{dnn}\texp/dnn_D_dnn_small", f"D_blstm_mge\t{seq}\texp/dnn_D_blstm_mge"]
    # a space anywhere but in a path column, or a tab even there, is refused
    with pytest.raises(ValueError, match="model_dir: empty value or whitespace"):
        write_systems([System("x", "x", "hsmm", "-", "c", "-", "aligned", "-", "units", "exp/a b", "s")], path)
    with pytest.raises(ValueError, match="config: empty value or whitespace"):
        write_systems([System("x", "x", "hsmm", "-", "a\tb", "-", "aligned", "-", "units", "m", "s")], path)
