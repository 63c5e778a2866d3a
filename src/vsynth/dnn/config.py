"""The settings of stage 8's networks, apart from their training code (which needs torch): what a
step validates before any work (``show_config --validate dnn``) loads in a fraction of a second."""

from __future__ import annotations

import os
from dataclasses import dataclass

from vsynth.utils.config import load_dataclass


@dataclass
class DnnConfig:
    """The network and its training. conf/dnn/default.yaml states and documents every value; the
    feature system (conf/features/<name>.yaml) is chosen apart from it."""

    RANGES = {
        "hidden_layers": "[0, inf)", "hidden_units": "[1, inf)", "dropout": "[0, 1)",
        "learning_rate": "(0, inf)", "momentum": "[0, 1)", "batch_size": "[1, inf)",
        "max_epochs": "[1, inf)", "patience": "[1, inf)", "min_delta": "[0, inf)",
        "seed": "[0, inf)", "threads": "[1, inf)",
    }

    hidden_layers: int
    hidden_units: int
    dropout: float
    learning_rate: float
    momentum: float
    batch_size: int
    max_epochs: int
    patience: int  # epochs without a better dev loss before stopping
    min_delta: float  # what counts as better
    seed: int
    threads: int
    model: str = "dnn"  # the seed's network; another model is a sequence model's config (vsynth.dnn.seq)


def load_dnn_config(path: str | os.PathLike) -> DnnConfig:
    from vsynth.utils.config import ConfigError, read_settings

    model = read_settings(path, ConfigError).get("model", "dnn")
    if model != "dnn":
        raise ConfigError(f"{path}: setting 'model' is '{model}': a sequence model's config, not the DNN's")
    return load_dataclass(DnnConfig, path)


def load_network_config(path: str | os.PathLike):
    """The config of any network of stage 8: the seed's DNN (:class:`DnnConfig`, no ``model`` key or
    ``model: dnn``) or a sequence model (:class:`vsynth.dnn.seq.SeqConfig`)."""
    from vsynth.dnn.seqconfig import is_seq_config, load_seq_config

    return load_seq_config(path) if is_seq_config(path) else load_dnn_config(path)
