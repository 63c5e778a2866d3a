"""The table of syntheses: every system the recipe trains, synthesises, scores and renders, written
once (``exp/systems.tsv``) and read by column, never by parsing a system's name.

One row a synthesis of the test set:

- ``name``: the key of its scores (``exp/results/<name>.json``) and of the options that pick
  systems (``--abtest-systems``); unique.
- ``label``: how the seed's tables name it (system D is the seed's "PH" of Table 5).
- ``family``: the model family, which decides how it is trained and synthesised (``dnn``, ``hsmm``,
  ``dominance``, ``dvdecode``, ``acoustic``: the sound to the face, src/vsynth/acoustic; a new
  family adds its rows and its steps).
- ``features``: the feature system (``conf/features/<features>.yaml``) of a DNN, else ``-``.
- ``config``: the model's config file (``-`` where there is none).
- ``dvs``: where its DVs come from: ``-`` (no DV inputs), ``oracle`` (read off each video, in
  training and at test), ``pred`` (predicted at test, oracle in training), ``matched`` (predicted
  at test and, by jackknife, in training).
- ``timing``: where the test utterance's phone timings come from: ``aligned`` (forced alignment of
  the audio), ``text`` (predicted from text, warped through the aligned phone boundaries to be
  scored), ``text_ends`` (predicted, stretched end to end), ``recognised`` (phones recognised from
  the audio alone), ``sound`` (no phones: an acoustic model maps the sound itself to the face).
- ``recognition``: the recognition mode of a ``recognised`` row, else ``-``.
- ``tables``: the tables of the results report the row goes in, comma-separated (``units``: the
  seed's Table 5, synthesis without video; ``features``: Table 3; ``oracle``; ``text``; ``audio``).
- ``model_dir``, ``synth_dir``: where the trained model and the test synthesis
  (``<synth_dir>/feats.scp``) live.
- ``model``: the network class and its loss of a DNN-family row: ``dnn`` (the seed's feed-forward
  network, frame MSE) or a sequence model of :mod:`vsynth.dnn.seq` (``blstm+mge``, ``transformer``,
  ``window``, ...); of an acoustic row its network (``blstm``, ``live-lstm-100ms``); else ``-``.
  Which inputs it reads is its feature system's (``features``): PH
  systems (D) read the phone columns of stage 7's archives and none of the DV tier.
"""

from __future__ import annotations

import csv
import re
from dataclasses import astuple, dataclass, fields, replace
from pathlib import Path

from vsynth.utils.fileio import atomic_write

SEED_LABELS = {"D": "PH", "DVdecode": "DV-decode", "D_stream": "PH-stream"}  # the seed calls system D "PH" in Table 5
DV_CONDITIONS = {  # dvs column -> (DVs of the test utterances, DVs the DNN was trained on)
    "-": ("-", "-"),
    "oracle": ("oracle", "oracle"),
    "pred": ("predicted", "oracle"),
    "matched": ("predicted", "predicted (jackknife)"),
}
TIMINGS = {  # timing column -> how the report describes it
    "aligned": "aligned",
    "text": "text only, warped through the phone boundaries",
    "text_ends": "text only, stretched end to end",
    "recognised": "recognised",
    "sound": "the sound itself, no phones",
}
RECOGNITION = {  # recognition mode -> how the report describes it
    "lm": "general English LM",
    "lm_fallback": "general English LM, phone loop where unreliable",
    "grammar": "GRID grammar (JSGF)",
    "words": "GRID word list",
    "allphone": "phone loop (allphone)",
}
TABLES = ("units", "features", "oracle", "text", "audio")
PATH_COLUMNS = ("config",)  # the columns that hold a path given by an option: they may hold spaces
TEXT_SUFFIXES = {"text": "_text", "text_ends": "_text_ends"}  # text rows are named <aligned row><suffix>


@dataclass(frozen=True)
class System:
    name: str
    label: str
    family: str
    features: str
    config: str
    dvs: str
    timing: str
    recognition: str
    tables: str
    model_dir: str
    synth_dir: str
    model: str = "-"

    @property
    def dvs_at_test(self) -> str:
        return DV_CONDITIONS[self.dvs][0]

    @property
    def dvs_in_training(self) -> str:
        return "no DNN" if self.family == "dvdecode" and self.dvs != "-" else DV_CONDITIONS[self.dvs][1]

    @property
    def shown(self) -> str:
        """How the report names the row: its label, and a sequence model's class (``PH, blstm+mge``)."""
        return self.label if self.is_seed_model else f"{self.label}, {self.model}"

    def named_by_config(self) -> "System":
        """The row with its config's name added to its model class (``PH, blstm+mge (blstm_mge_gv)``):
        for two rows of one class and label that differ only in their configs."""
        return replace(self, model=f"{self.model} ({config_tag(self.config)})")

    @property
    def is_seed_model(self) -> bool:
        """Whether the row is one of the seed's systems (its scores stand beside the paper's)."""
        return self.model in ("-", "dnn")

    @property
    def in_tables(self) -> list[str]:
        return [t for t in self.tables.split(",") if t and t != "-"]

    def aligned_twin(self, table: list[System]) -> System | None:
        """The row of the same model and DVs on aligned timings, which text and audio rows stand beside."""
        for s in table:
            same = s.model_dir == self.model_dir and s.dvs == self.dvs and s.family == self.family
            if same and s.timing == "aligned":
                return s
        return None


COLUMNS = tuple(f.name for f in fields(System))


def check_row(s: System, where: str) -> None:
    """Raise ValueError, naming ``where`` and the column, on a value outside the table's vocabulary."""
    for column, allowed in (("dvs", DV_CONDITIONS), ("timing", TIMINGS)):
        if getattr(s, column) not in allowed:
            raise ValueError(f"{where}: {column} '{getattr(s, column)}' is not one of {', '.join(allowed)}")
    if (s.timing == "recognised") != (s.recognition != "-"):
        raise ValueError(f"{where}: a recognition mode goes with timing 'recognised' and only with it")
    bad = [t for t in s.in_tables if t not in TABLES]
    if bad:
        raise ValueError(f"{where}: unknown table(s) {', '.join(bad)} (known: {', '.join(TABLES)})")
    for column, v in zip(COLUMNS, astuple(s)):
        if not v or any(c in "\t\n\r" for c in v) or column not in PATH_COLUMNS and any(c.isspace() for c in v):
            raise ValueError(f"{where}: {column}: empty value or whitespace in a value ({v!r}; only a path "
                             f"column, {', '.join(PATH_COLUMNS)}, may hold a space, never a tab or a line break)")
    if (s.family in ("dnn", "acoustic")) == (s.model == "-"):
        raise ValueError(f"{where}: a DNN-family or acoustic row names its model (dnn or a sequence model; the "
                         "acoustic network's class), and only such a row")


def read_systems(path) -> list[System]:
    """The table at ``path``; errors name the file and line."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no table of syntheses (run ./run.sh, which writes it before its stages)")
    rows = list(csv.reader(path.read_text().splitlines(), delimiter="\t"))
    if not rows or tuple(rows[0]) != COLUMNS:
        raise ValueError(f"{path}: line 1 must name the columns {' '.join(COLUMNS)}")
    table, names = [], set()
    for number, row in enumerate(rows[1:], 2):
        if len(row) != len(COLUMNS):
            raise ValueError(f"{path}:{number}: {len(row)} columns, expected {len(COLUMNS)}")
        s = System(*row)
        check_row(s, f"{path}:{number}")
        if s.name in names:
            raise ValueError(f"{path}:{number}: system {s.name} is listed twice")
        names.add(s.name)
        table.append(s)
    return table


def write_systems(table: list[System], path) -> bool:
    """Write the table (atomically, and only where it changed: stages that read it stay up to date).
    Returns whether it was written."""
    for number, s in enumerate(table, 2):
        check_row(s, f"{path}:{number}")
    text = "\n".join("\t".join(r) for r in [COLUMNS, *map(astuple, table)]) + "\n"
    path = Path(path)
    if path.is_file() and path.read_text() == text:
        return False
    with atomic_write(path) as f:
        f.write(text)
    return True


def config_tag(config: str) -> str:
    """The name a config file gives the systems and dirs it trains (``conf/dnn/blstm_mge.yaml``:
    ``blstm_mge``): its file name without ``.yaml``, each run of characters other than letters,
    digits and ``_.+-`` (a space) as one ``_`` (``my confs/dnn tiny.yaml``: ``dnn_tiny``)."""
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", Path(config).stem)


def recipe_systems(
    dnn_systems: list[tuple[str, bool]],
    dnn_config: str,
    hsmm_config: str,
    dominance_config: str,
    asr_modes: list[str],
    exp: str = "exp",
    seq_confs: list[tuple[str, str]] = (),
    seq_features: list[tuple[str, bool]] = (),
    acoustic_confs: list[tuple[str, str]] = (),
) -> list[System]:
    """The systems of the recipe: each DNN feature system (``(name, uses DVs)``) of stage 8, those
    with DV inputs on oracle, predicted and matched DVs; the DV decoder on oracle and predicted DVs;
    the HSMM and dominance baselines; the PH system and the matched DV systems from text alone
    (stage 10); the best no-video network (PH+DV matched, else PH) from recognised phones (stage 11).
    A DNN config other than ``default.yaml`` trains into ``exp/dnn_<system>_<config name>``.

    Each sequence model (``seq_confs``: (config file, model tag)) is trained on each of
    ``seq_features`` ((name, uses DVs)): a PH system on its phones, a DV system on predicted
    (jackknife) DVs only (the conditions a user has), ``exp/dnn_<row name>``; each row also
    synthesises from text alone and from recognised phones.

    Each acoustic model (``acoustic_confs``: (config file, model tag)) is a row of the audio table,
    ``exp/acoustic_<config name>``, synthesising the test recordings from their sound (stage 11)."""
    stem = config_tag(dnn_config)
    suffix = "" if stem == "default" else f"_{stem}"

    def dnn(name, features, dvs, tables, model, synth="test"):
        d = f"{exp}/dnn_{model}{suffix}"
        return System(name, SEED_LABELS.get(features, features), "dnn", features, dnn_config, dvs, "aligned", "-",
                      tables, d, f"{d}/synth/{synth}", "dnn")

    table = []
    for features, has_dvs in dnn_systems:
        if not has_dvs:
            tables = ("units,features" if features == "D" else "features" if features in ("A", "B", "C", "E")
                      else "units" if features.endswith("_stream") else "-")
            table.append(dnn(features, features, "-", tables, features))
            continue
        table.append(dnn(f"{features}_oracle", features, "oracle", "oracle", features))
        table.append(dnn(f"{features}_pred", features, "pred", "units", features, "test_dvpred"))
        table.append(dnn(f"{features}_matched", features, "matched", "units", f"{features}_matched"))
    for dvs, tables in (("oracle", "oracle"), ("pred", "units")):
        d = f"{exp}/dvdecode/test_{dvs}"
        table.append(System(f"DVdecode_{dvs}", SEED_LABELS["DVdecode"], "dvdecode", "-", "-", dvs, "aligned", "-",
                            tables, f"{exp}/dv", d))
    for name, family, config in (("HSMM", "hsmm", hsmm_config), ("Dominance", "dominance", dominance_config)):
        d = f"{exp}/{family}"
        table.append(System(name, name, family, "-", config, "-", "aligned", "-", "units", d, f"{d}/synth/test"))
    seq_rows = []
    for config, tag in seq_confs:
        stem = config_tag(config)
        for features, has_dvs in seq_features:
            name = f"{features}_matched_{stem}" if has_dvs else f"{features}_{stem}"
            d = f"{exp}/dnn_{name}"
            seq_rows.append(System(name, SEED_LABELS.get(features, features), "dnn", features, config,
                                   "matched" if has_dvs else "-", "aligned", "-", "units", d, f"{d}/synth/test", tag))
    table += seq_rows
    # The networks a user synthesises with (no video): PH, and each DV system trained on predicted DVs.
    no_video = [s for s in table if s.family == "dnn" and (s.dvs == "matched" or s.dvs == "-" and s.features == "D")]
    no_video += [s for s in seq_rows if s not in no_video]
    for s in no_video:
        for timing, name_suffix in TEXT_SUFFIXES.items():
            synth = {"text": "test_text_warped", "text_ends": "test_text_ends"}[timing]
            table.append(System(s.name + name_suffix, s.label, s.family, s.features, s.config, s.dvs, timing, "-",
                                "text", s.model_dir, f"{s.model_dir}/synth/{synth}", s.model))
    seed_no_video = [s for s in no_video if s not in seq_rows]
    # from recognised phones: the seed's PH+DV on predicted DVs where it is trained (else PH), and
    # every sequence model's row
    for best in seed_no_video[-1:] + seq_rows:
        for mode in asr_modes:
            table.append(System(f"{best.name}_asr_{mode}", best.label, best.family, best.features, best.config,
                                best.dvs, "recognised", mode, "audio", best.model_dir,
                                f"{best.model_dir}/synth/test_asr_{mode}", best.model))
    for config, tag in acoustic_confs:
        d = f"{exp}/acoustic_{config_tag(config)}"
        table.append(System(f"Acoustic_{config_tag(config)}", "Acoustic", "acoustic", "-", config, "-", "sound", "-",
                            "audio", d, f"{d}/synth/test", tag))
    return table
