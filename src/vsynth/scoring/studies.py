"""The seed's studies (local/study_*.sh): one network per system and setting, scored on dev (where a
choice is made) and on test (reported beside it, never used to choose); the rows, table, plot and
JSON of each study. The tool is vsynth.bin.study_report."""

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vsynth.corpus.info import header_lines
from vsynth.features.frames import window_frames
from vsynth.utils.fileio import atomic_write, write_json

# What the seed says of each study's setting, quoted for the comparison.
SEED = {
    "window": (
        "The seed used K = 33 frames at 100 fps (16 before and 16 after, 330 ms), after a related study's "
        "K = 11 at 30 fps: \"preliminary tests have established [it] is a satisfactory value\" (section 2.1); "
        "it reports no other K."
    ),
    "rate": (
        "The seed's preliminary tests \"examined visual frame rates of between 30 fps and 200 fps and established "
        "highest accuracy was with 100 fps which is used for all subsequent testing\" (section 3); it gives no "
        "figures. Its video was 30 fps, upsampled to 100; GRID's is 25 fps."
    ),
    "dvs": (
        "The seed chose N = 160 by watching HMM-based synthesisers trained with different numbers of DVs: "
        "\"using N = 160 produced good quality animation with a relatively small number of classes\" (section 3); "
        "it gives no figures, and its DVs at synthesis were read off the test video (an oracle), not predicted."
    ),
    "layers": (
        "The seed's Table 4 (PH+DV, its DVs read off each test video: an oracle; about 14 hours of one speaker; "
        "networks trained to convergence) found 5 x 3000 best (0.88) and 1 x 512 nearly as good (0.85): "
        "\"increasing parameters further saw performance reduce\" (section 5.3)."
    ),
    "lookahead": (
        "The seed synthesises whole utterances: its inputs include utterance-level features and its MLPG "
        "smooths over the utterance. Streaming systems in the field work with 70-170 ms of look-ahead "
        "(Websdale et al. 2018); audio leading video becomes detectable at 45 ms, lagging at 125 ms "
        "(ITU-R BT.1359)."
    ),
    "seeds": (
        "The seed reports one network per configuration (Tables 2-5) with no spread over training runs and no "
        "significance test; it says only that its weights \"are initialised by a uniform function or a pre-training "
        "algorithm\" (section 2)."
    ),
    "data": (
        "The seed trained on KB-2k, 2543 sentences of one speaker, \"totalling around 14 hours\" (section 5), and "
        "reached 0.81 with its PH DNN and 0.86 with PH+DV on DVs read off each test video (Table 5); it reports "
        "no smaller training sets."
    ),
}

# The seed's Table 4: mean correlation by (hidden layers, units per layer).
SEED_TABLE4 = {
    (1, 512): 0.85, (1, 1024): 0.86, (1, 2048): 0.86, (1, 3000): 0.86,
    (2, 512): 0.85, (2, 1024): 0.86, (2, 2048): 0.86, (2, 3000): 0.86,
    (3, 512): 0.84, (3, 1024): 0.86, (3, 2048): 0.86, (3, 3000): 0.86,
    (4, 512): 0.85, (4, 1024): 0.86, (4, 2048): 0.86, (4, 3000): 0.87,
    (5, 512): 0.85, (5, 1024): 0.86, (5, 2048): 0.87, (5, 3000): 0.88,
}


def _history(exp: Path) -> dict:
    f = exp / "history.json"
    if not f.is_file():
        raise FileNotFoundError(f"{f}: no training history (steps/train_dnn.sh)")
    return json.loads(f.read_text())


def _best_epoch(exp: Path) -> tuple[int, int]:
    """(early-stopping epoch, epochs run) of a trained network's history.json."""
    h = _history(exp)
    return int(np.argmin(h["dev"])) + 1, len(h["dev"])


def _amount(share: float, dump: Path, rate: float) -> dict:
    """A share of the training set: its utterances and minutes (the train dump's utt2num_frames)."""
    f = dump / "train/utt2num_frames"
    if not f.is_file():
        raise FileNotFoundError(f"{f}: no frame counts of the training subset (local/study_data.sh)")
    frames = [int(line.split()[1]) for line in f.read_text().splitlines() if line.strip()]
    return {"x": share, "utterances": len(frames), "minutes": sum(frames) / rate / 60.0}


def _size(setting: str, exp: Path) -> dict:
    """A network-size setting "<layers>x<units>", its epoch budget (the resolved config of
    steps/train_dnn.sh), its dev loss after the first epoch and its training time per epoch."""
    try:
        layers, units = (int(v) for v in setting.split("x"))
    except ValueError:
        raise ValueError(f"{exp}: setting '{setting}' is not <layers>x<units>") from None
    from vsynth.utils.config import read_settings

    h = _history(exp)
    seconds = [s for s in h.get("seconds", []) if s == s]  # a resumed run's lost timings are nan
    return {
        "x": layers,
        "units": units,
        "group": f"{units} units",
        "max_epochs": int(read_settings(exp / "config.yaml")["max_epochs"]),
        "dev_loss_epoch1": h["dev"][0],
        "best_dev_loss": min(h["dev"]),
        "seconds_per_epoch": float(np.mean(seconds)) if seconds else float("nan"),
    }


def network_description(config: Path) -> str:
    """What a trained network is, from the config its exp dir kept (config.yaml, every setting written
    out): the seed's DNN or a sequence model (its class, size and loss); the shipped DNN's words where
    the dir kept none."""
    from vsynth.utils.config import read_settings

    if not config.is_file():
        return ("the DNN of conf/dnn/default.yaml: 3 x 256 tanh, dropout 0.5, SGD with momentum, batch 100, "
                "early stopping on dev")
    c = read_settings(config)
    if c.get("model", "dnn") == "dnn":
        return (f"the DNN: {c['hidden_layers']} x {c['hidden_units']} tanh, dropout {c['dropout']:g}, SGD with "
                f"momentum, batch {c['batch_size']}, early stopping on dev")
    from vsynth.dnn.seqconfig import SeqConfig, describe

    names = set(SeqConfig.__dataclass_fields__)
    return "a sequence model: " + describe(SeqConfig(**{k: v for k, v in c.items() if k in names}))


def study_rows(study: str, networks: list[list[str]], dev: Path, test: Path, rate: float) -> list[dict]:
    """One row per network: its setting, early-stopping epoch, and dev and test scores."""
    rows = []
    for system, dump, _, _, exp, name, setting, *_ in networks:
        kind = "oracle" if Path(dump).name == "dump" else "matched"
        scores = {}
        for x, d in (("dev", dev), ("test", test)):
            f = d / f"{name}.json"
            if not f.is_file():
                raise FileNotFoundError(f"{f}: no scores of {name} on {x} (steps/score.sh)")
            scores[x] = json.loads(f.read_text())
        best, ran = _best_epoch(Path(exp))
        if study == "window":
            x = {"window_ms": float(setting), "x": 2 * window_frames(float(setting), rate) + 1}
        elif study == "layers":
            x = _size(setting, Path(exp))
        elif study == "data":
            x = _amount(float(setting), Path(dump), rate)
        elif study == "dvs":
            x = {"x": int(setting), "dvs_condition": kind, **_dv_prediction(Path(dump).parent / "dvpred")}
        elif study == "lookahead":
            x = {"x": float("nan") if setting == "offline" else float(setting)}
        else:
            x = {"x": float(setting)}
        rows.append(
            {
                "system": system,
                "exp": exp,
                "dvs": "predicted" if dump.endswith("dvpred") else ("oracle" if study == "dvs" else "-"),
                **x,
                "best_epoch": best,
                "epochs": ran,
                **{
                    f"{x}_{m}": scores[x][m]["mean"]
                    for x in ("dev", "test")
                    for m in ("correlation", "rmse", "landmark_iod")
                    if m in scores[x]
                },
            }
        )
    return rows


@dataclass(frozen=True)
class Study:
    """What a study's report says and shows; the table, the choice on dev and the plot are common."""

    title: str
    intro: str  # {rate} is the --frame-rate
    columns: list[str]  # the setting's header cells
    cells: Callable[[dict], list[str]]  # the setting's cells of a row
    setting: Callable[[dict], str]  # a row's setting, in the summary
    xlabel: str  # {rate} as above
    seed_x: Callable[[float], float]
    seed_label: str
    png: str
    extra: Callable[[list[dict]], list[str]] | None = None  # more of the report, after the tables
    choose: bool = True  # mark each system's best setting on dev (not for the seeds: a seed is not chosen)


_METRICS = "Correlation and RMSE over the first five AAM coefficients; landmarks in % of the inter-ocular distance."
_COMMON = _METRICS + " The setting is chosen on dev; test is reported beside it and chose nothing."
STUDIES = {
    "window": Study(
        "Window study: the phonetic and DV window context K at {rate:g} fps",
        "Each network is the shipped system with only its window changed (`window_ms` each side of the frame; "
        "K = 2 round(window_ms x fps / 1000) + 1), trained afresh with the same DNN config and seed, and synthesised "
        "from the labels alone (no video; PHDV on predicted DVs, trained on the jackknifed predicted DVs of the "
        "training set). " + _COMMON,
        ["K (frames)", "window (ms each side)"],
        lambda r: [str(r["x"]), f"{r['window_ms']:g}"],
        lambda r: f"K = {r['x']}",
        "window K (frames at {rate:g} fps)",
        lambda rate: 33 * rate / 100.0,
        "the seed's K = 33 at 100 fps",
        "window.png",
    ),
    "rate": Study(
        "Frame-rate study: the modelling rate",
        "Each network is the shipped system trained afresh (same DNN config and seed) on the build's AAM streams "
        "resampled to its rate, its inputs dumped at that rate from the phone-only labels (the windows and lengths "
        "in ms, so the same spans at every rate). Each synthesis is resampled back to {rate:g} fps and scored there "
        "against the build's reference, frame for frame: every rate on the same frames. The video is the corpus' "
        "own rate: a rate above it is interpolated, not measured. " + _COMMON,
        ["modelling rate (fps)"],
        lambda r: [f"{r['x']:g}"],
        lambda r: f"{r['x']:g} fps",
        "modelling rate (fps)",
        lambda rate: 100.0,
        "the seed's 100 fps",
        "rate.png",
    ),
    "dvs": Study(
        "Number-of-DVs study: N dynamic visemes",
        "For each N the DVs are clustered afresh (stage 4) from the build's AAM streams, their predictor trained on "
        "them (stage 5), and each system trained afresh with the same DNN config and seed: on predicted DVs "
        "(trained on the jackknifed predicted DVs of the training set, tested on predicted ones: what a user has at "
        "synthesis time) and, in the oracle rows, on DVs read off each video (training and test). " + _COMMON,
        ["N", "DV prediction on dev: frame accuracy / boundary F1"],
        lambda r: [
            str(r["x"]),
            f"{r['dvpred_dev_frame_accuracy']:.3f} / {r['dvpred_dev_boundary_f1']:.3f}"
            if "dvpred_dev_frame_accuracy" in r
            else "-",
        ],
        lambda r: f"N = {r['x']}",
        "number of dynamic visemes N",
        lambda rate: 160.0,
        "the seed's N = 160",
        "dvs.png",
    ),
    "layers": Study(
        "Network-size study: hidden layers x units (the seed's Table 4)",
        "Each network is the shipped system with only its hidden layers and units changed (tanh, dropout 0.5, SGD "
        "with momentum, batch 100, early stopping on dev, as conf/dnn/default.yaml), trained afresh with the same seed "
        "and synthesised from the labels alone (no video; PHDV on predicted DVs, trained on the jackknifed predicted "
        "DVs of the training set). The epoch budget is per width and stated in the table: on 2 CPU cores the "
        "small networks train in full (early stopping within the default's 12 epochs), the large ones for a fixed "
        "number of epochs; `dev loss after epoch 1` compares every network at the same budget. " + _COMMON,
        ["layers", "units", "epoch budget", "dev loss after epoch 1 / best", "s per epoch (1 core)"],
        lambda r: [str(r["x"]), str(r["units"]), str(r["max_epochs"]),
                   f"{r['dev_loss_epoch1']:.4f} / {r['best_dev_loss']:.4f}", f"{r['seconds_per_epoch']:.0f}"],
        lambda r: f"{r['x']} x {r['units']}",
        "hidden layers",
        lambda rate: 5.0,
        "the seed's best: 5 x 3000",
        "layers.png",
        extra=lambda rows: _grid(rows),
    ),
    "data": Study(
        "Amount-of-data study: nested shares of the training set",
        "Each network is the shipped system trained afresh (same DNN config and seed) on a seeded share of the "
        "training utterances (each share holds the smaller ones), with normalisation statistics of its own, and "
        "synthesised from the labels alone; dev and test are the build's. " + _COMMON,
        ["share of the training set", "utterances", "minutes"],
        lambda r: [f"{r['x']:g}", str(r["utterances"]), f"{r['minutes']:.1f}"],
        lambda r: f"{r['utterances']} utterances",
        "share of the training set",
        lambda rate: 1.0,
        "all of GRID s1's training set",
        "data.png",
    ),
    "lookahead": Study(
        "Look-ahead study: streaming synthesis with bounded look-ahead",
        "Each streaming network is the shipped streaming system (conf/features/D_stream.yaml, system D's inputs) "
        "with only its look-ahead changed, trained afresh with the same DNN config and seed on its inputs as a "
        "stream bounded by that look-ahead (vsynth.features.frames.bound_lookahead), and synthesised with the "
        "sliding-window MLPG of its stream (vsynth.mlpg.StreamingMLPG): the frames its stream gives. The MLPG "
        "gives out blocks of a quarter of the look-ahead (at most 40 ms) with as much again of outputs ahead, its "
        "window's future held at its last prediction; the inputs get the rest. The offline row is system D "
        "(the same inputs and network, the whole utterance known, MLPG over the utterance), trained afresh the same "
        "way. Phone timings are the aligned ones. " + _COMMON,
        ["look-ahead (ms)"],
        lambda r: ["offline (whole utterance)" if np.isnan(r["x"]) else f"{r['x']:g}"],
        lambda r: "offline" if np.isnan(r["x"]) else f"{r['x']:g} ms",
        "look-ahead (ms)",
        lambda rate: 160.0,
        "the default, 160 ms",
        "lookahead.png",
        extra=lambda rows: _offline_gap(rows),
    ),
    "seeds": Study(
        "Training noise: the shipped systems retrained with other seeds",
        "Each network is a shipped system ({network}) trained afresh with only its seed changed: the weights' "
        "initialisation, "
        "the order of the batches and the dropout masks. Seed 0 is the build's. The features, the DVs and their "
        "predictor are the build's for every seed, so the spread is the DNN's training noise alone. No seed is "
        "chosen: the spread is what a difference between two single networks must exceed. " + _METRICS,
        ["seed"],
        lambda r: [f"{r['x']:g}"],
        lambda r: f"seed {r['x']:g}",
        "training seed",
        lambda rate: 0.0,
        "the build's seed (0)",
        "seeds.png",
        extra=lambda rows: _spread(rows),
        choose=False,
    ),
}


def _offline_gap(rows: list[dict]) -> list[str]:
    """Each streaming network's correlation against the offline one's (dev and test)."""
    offline = [r for r in rows if np.isnan(r["x"])]
    if not offline:
        return []
    o = offline[0]
    lines = ["## Against offline synthesis", "", "| look-ahead (ms) | dev correlation - offline | "
             "test correlation - offline |", "|---|---|---|"]
    for r in sorted((r for r in rows if not np.isnan(r["x"])), key=lambda r: r["x"]):
        lines.append(f"| {r['x']:g} | {r['dev_correlation'] - o['dev_correlation']:+.4f} | "
                     f"{r['test_correlation'] - o['test_correlation']:+.4f} |")
    return [*lines, ""]


def _spread(rows: list[dict]) -> list[str]:
    """Per system and DV condition: the mean, standard deviation (over seeds, n - 1) and range of the
    dev and test scores, and what that makes of a difference between two single networks."""
    lines = ["## Spread over seeds (mean ± standard deviation, range)", "",
             "| system | DVs | seeds | dev correlation | test correlation | test RMSE | test landmarks (% IOD) |",
             "|---|---|---|---|---|---|---|"]

    def cell(values: list[float], digits: int) -> str:
        v = np.asarray(values, float)
        sd = v.std(ddof=1) if len(v) > 1 else float("nan")
        return f"{v.mean():.{digits}f} ± {sd:.{digits}f} ({v.min():.{digits}f}-{v.max():.{digits}f})"

    sds = []  # each system's standard deviation of test correlation
    for g in dict.fromkeys(_group(r) for r in rows):
        rs = [r for r in rows if _group(r) == g]
        landmarks = [r["test_landmark_iod"] for r in rs if "test_landmark_iod" in r]
        lines.append(
            f"| {g[0]} | {g[1]} | {len(rs)} | {cell([r['dev_correlation'] for r in rs], 4)} | "
            f"{cell([r['test_correlation'] for r in rs], 4)} | {cell([r['test_rmse'] for r in rs], 1)} | "
            + (cell(landmarks, 3) if len(landmarks) == len(rs) else "-") + " |"
        )
        if len(rs) > 1:
            sds.append(float(np.std([r["test_correlation"] for r in rs], ddof=1)))
    lines.append("")
    if sds:
        worst = max(sds)
        lines.append(
            f"The test correlation's standard deviation over seeds is {min(sds):.4f}-{worst:.4f}. The "
            f"difference between two networks of one seed each then has a standard deviation of sqrt(2) times it "
            f"(up to {np.sqrt(2) * worst:.4f}): a difference under about {2 * np.sqrt(2) * worst:.3f} (two of those) "
            f"is within the training noise of these systems."
        )
        lines.append("")
    return lines


def _grid(rows: list[dict]) -> list[str]:
    """The study as the seed's Table 4 lays it out: a row per number of layers, a column per width,
    each cell this study's dev / test correlation beside the seed's."""
    units = sorted({r["units"] for r in rows})
    cell = {(r["x"], r["units"]): r for r in rows}
    lines = ["## As the seed's Table 4 (dev / test correlation; the seed's, oracle DVs, in brackets)", "",
             "| layers | " + " | ".join(f"{u} units" for u in units) + " |", "|---|" + "---|" * len(units)]
    for layers in sorted({r["x"] for r in rows}):
        cells = []
        for u in units:
            r = cell.get((layers, u))
            seed = SEED_TABLE4.get((layers, u))
            ours = f"{r['dev_correlation']:.3f} / {r['test_correlation']:.3f}" if r else "-"
            budget = f" ({r['epochs']} ep.)" if r else ""
            cells.append(ours + budget + (f" [{seed:.2f}]" if seed is not None else ""))
        lines.append(f"| {layers} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _dv_prediction(dvpred: Path) -> dict:
    """Stage 5's scores of a DV predictor on dev: frame accuracy and boundary F1 against the oracle."""
    f = dvpred / "scores.json"
    if not f.is_file():
        return {}
    dev = json.loads(f.read_text())["dev"]["predictor"]
    return {"dvpred_dev_frame_accuracy": dev["frame_accuracy"], "dvpred_dev_boundary_f1": dev["boundary_f1"]}


def write_report(name: str, rows: list[dict], out: Path, rate: float) -> None:
    """RESULTS.md (the rows without video first, the oracle ones apart), results.json and the plot.
    Each system and DV condition gets its best setting on dev marked (the size study: the one best
    network over all sizes)."""
    study = STUDIES[name]
    if name == "layers":  # listed costliest first (the order they train in); shown by size
        rows = sorted(rows, key=lambda r: (r["units"], r["x"]))
    groups = list(dict.fromkeys(_group(r) for r in rows))
    best_of = {g: max((r for r in rows if _group(r) == g), key=lambda r: r["dev_correlation"]) for g in groups}
    chosen = dict(best_of)
    if name == "layers":  # one choice over all sizes, not one per width
        best = max(rows, key=lambda r: r["dev_correlation"])
        chosen = {g: best for g in groups}
    head = ["system", "DVs", *study.columns, "dev correlation", "dev RMSE", "test correlation", "test RMSE",
            "test landmarks (% IOD)", "early-stopping epoch (of run)"]

    def table(selected: list[dict]) -> list[str]:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in selected:
            cells = study.cells(r)
            if study.choose and chosen[_group(r)] is r and not _reference(r):
                cells[0] += " **(best on dev)**"
            lines.append(
                f"| {r['system']} | {r['dvs']} | {' | '.join(cells)} | {r['dev_correlation']:.3f} | "
                f"{r['dev_rmse']:.1f} | {r['test_correlation']:.3f} | {r['test_rmse']:.1f} | "
                f"{r.get('test_landmark_iod', float('nan')):.2f}% | {r['best_epoch']} ({r['epochs']}) |"
            )
        return lines

    network = network_description(Path(rows[0]["exp"]) / "config.yaml") if "{network}" in study.intro else ""
    intro = study.intro.format(rate=rate, network=network)
    lines = [f"# {study.title.format(rate=rate)}", "", *header_lines(), intro, ""]
    lines += table([r for r in rows if r["dvs"] != "oracle"])
    oracle = [r for r in rows if r["dvs"] == "oracle"]
    if oracle:
        lines += ["", "## Oracle conditions (DVs read off each test utterance's own video; not available at "
                  "synthesis time)", "", *table(oracle)]
    lines += [""]
    if study.extra is not None:
        lines += study.extra(rows)
    lines += ["## Against the seed", "", SEED[name], ""]
    if study.choose:  # the seeds study's spread is its extra table; a seed is not chosen
        for g in groups:
            by_x = sorted((r for r in rows if _group(r) == g), key=lambda r: r["x"])
            if all(_reference(r) for r in by_x):  # a reference without a setting: nothing chosen
                continue
            spread = max(r["dev_correlation"] for r in by_x) - min(r["dev_correlation"] for r in by_x)
            lines.append(
                f"- {_label(g)}: dev correlation "
                + ", ".join(f"{r['dev_correlation']:.3f} at {study.setting(r)}" for r in by_x)
                + f"; best on dev {study.setting(best_of[g])} (a spread of {spread:.3f})."
            )
        lines += ["", "One network per setting and one seed: differences within the spread that local/study_seeds.sh "
                  "measures are training noise (docs/fidelity.md).", ""]
    with atomic_write(out / "RESULTS.md") as f:
        f.write("\n".join(lines))
    write_json({"frame_rate": rate, "rows": rows}, out / "results.json")
    _plot(rows, groups, out / study.png, study.xlabel.format(rate=rate), study.seed_x(rate), study.seed_label)


def _reference(r: dict) -> bool:
    """A row without a setting, shown for reference (the look-ahead study's offline system)."""
    return isinstance(r["x"], float) and np.isnan(r["x"])


def _group(r: dict) -> tuple[str, str, str]:
    """The rows a line of the plot joins: one system and DV condition (and width, in the size study)."""
    return r["system"], r["dvs"], r.get("group", "")


def _label(g: tuple[str, str, str]) -> str:
    return g[0] + (f", {g[1]} DVs" if g[1] != "-" else "") + (f", {g[2]}" if g[2] else "")


def _plot(rows: list[dict], groups: list, png: Path, xlabel: str, seed_x: float, seed_label: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for g in groups:
        by_x = sorted((r for r in rows if _group(r) == g), key=lambda r: r["x"])
        xs = [r["x"] for r in by_x]
        label = _label(g)
        if all(_reference(r) for r in by_x):  # a reference without a setting (the look-ahead study's offline system)
            line = ax.axhline(by_x[0]["dev_correlation"], lw=1, label=f"{label}, dev")
            ax.axhline(by_x[0]["test_correlation"], ls="--", lw=1, color=line.get_color(), label=f"{label}, test")
            continue
        (line,) = ax.plot(xs, [r["dev_correlation"] for r in by_x], "o-", label=f"{label}, dev")
        ax.plot(xs, [r["test_correlation"] for r in by_x], "s--", color=line.get_color(), label=f"{label}, test")
    ax.axvline(seed_x, color="0.6", lw=0.8, ls=":", label=seed_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("correlation (first 5 AAM coefficients)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
