"""Scales: an experiment of conf/experiment/ holds everything its scale needs, evaluation included.

Beside the training options that train.py composes, an experiment file may hold two blocks:

    eval:                   # evaluate.py's options for the experiment's runs (conf/evaluate.yaml's)
      k: 50
      n_conditions: 50
      evaluators: cpu       # the learned evaluators' sizes: conf/evaluators/<name>.yaml (default cpu)
    scale:                  # what the drivers do at this scale; only in an experiment they take as --scale
      seeds: [0]            # the sweeps' seed axis unless --seeds
      settings: []          # experiments the reproduction trains side by side (default: this one)
      extra_settings: []    # further experiments of the scale, trained only when --settings names them
      train: []             # train.py overrides of every run of the scale
      curves_train: []      # train.py overrides of the runs with Fig. 5-6 curves
      curves: {}            # python -m stochmotion.evaluation.curves options, e.g. {k: 50, quality_n: 500}
      protocol: paper       # how its runs are evaluated: the paper's (evaluate.py) or the
                            # position protocol's (positions: python -m stochmotion.evaluation.positions)

Both are saved with the rest of the config in every run's config.yaml and are inert for training
(train.py instantiates only the data, model, callbacks, loggers and trainer). `python evaluate.py
run_dir=RUN` takes the run's `eval:` block as its defaults, `scale=NAME` an experiment's (a
baseline has no run), and options on its command line win (`with_eval_options`). The sweep and
reproduction drivers read a scale with `load(name)` and print every option on the commands they
run; the learned evaluators' command line reads `evaluator_sizes(name)`. A new scale is one YAML.

Read with OmegaConf alone, from the checkout's conf/ (`stochmotion.project`) or the folder given:
an experiment's `defaults:` entries that name another experiment are merged before its own
content, as Hydra merges them; its group choices (`override /data: h36m`) do not matter here.
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from omegaconf import DictConfig, OmegaConf

from stochmotion.project import project_root

EXPERIMENT, EVALUATORS = "experiment", "evaluators"  # conf/ folders: the scales, the evaluators' sizes
EVAL_KEY, SCALE_KEY = "eval", "scale"
SCALE_FIELDS = ("seeds", "settings", "extra_settings", "train", "curves_train", "curves", "protocol")
PROTOCOLS = ("paper", "positions")  # `scale.protocol`: SPEC 4.1-4.3 and 5, or SPEC 4.4
# Keys of conf/evaluate.yaml that belong to one evaluation, not to a scale.
NOT_SCALE_OPTIONS = frozenset(
    {"defaults", "hydra", "run_dir", "checkpoint", "data_source", "overwrite", "scale", "baseline"}
)
Scalar = (bool, int, float, str, type(None))


@dataclass(frozen=True)
class Scale:
    """What a scale means for every step of the drivers: the options of each command they run."""

    name: str  # conf/experiment/<name>.yaml, the experiment its runs train (the dataset comes from data=)
    seeds: str  # the sweeps' seed axis, e.g. "0,1,2"
    evaluate: tuple[str, ...]  # evaluate.py overrides: the experiment's `eval:` block
    train: tuple[str, ...] = ()  # extra train.py overrides
    curves_train: tuple[str, ...] = ()  # extra train.py overrides of the runs with Fig. 5-6 curves
    curves: tuple[str, ...] = ()  # python -m stochmotion.evaluation.curves options
    # Experiments the reproduction trains side by side, each its own table (default: `name`).
    settings: tuple[str, ...] = ()
    # Further experiments of the scale, trained only when `--settings` names them.
    extra_settings: tuple[str, ...] = ()
    protocol: str = "paper"  # one of PROTOCOLS: how the reproduction evaluates and reports its runs

    @property
    def experiment(self) -> str:
        return self.name


def conf_dir(conf: str | os.PathLike | None = None) -> Path:
    """`conf` itself, or the checkout's conf/ (the working directory or $STOCHMOTION_ROOT)."""
    return Path(conf) if conf is not None else project_root(("conf",)) / "conf"


def experiments(conf: str | os.PathLike | None = None) -> tuple[str, ...]:
    """Every experiment of conf/experiment/."""
    return tuple(sorted(path.stem for path in (conf_dir(conf) / EXPERIMENT).glob("*.yaml")))


def available(conf: str | os.PathLike | None = None) -> tuple[str, ...]:
    """The scales: the experiments whose own file has a `scale:` block (the drivers' --scale)."""
    return tuple(name for name in experiments(conf) if SCALE_KEY in _read(_path(name, conf)))


def experiment(name: str, conf: str | os.PathLike | None = None) -> dict:
    """The content of conf/experiment/<name>.yaml merged over the experiments it names in `defaults:`."""
    return cast(dict, OmegaConf.to_container(_compose(name, conf_dir(conf), ())))


def eval_block(name: str, conf: str | os.PathLike | None = None) -> dict:
    """An experiment's `eval:` block (inherited from the experiments it builds on), checked."""
    folder = conf_dir(conf)
    block = experiment(name, folder).get(EVAL_KEY) or {}
    check_eval(block, eval_options(folder), _path(name, folder))
    return block


def load(name: str, conf: str | os.PathLike | None = None) -> Scale:
    """The scale `name`: conf/experiment/<name>.yaml's `scale:` and `eval:` blocks."""
    folder = conf_dir(conf)
    scales = available(folder)
    if name not in scales:
        raise ValueError(
            f"no scale {name!r}: the scales are the experiments with a `scale:` block: {', '.join(scales)}"
        )
    path = _path(name, folder)
    block = experiment(name, folder).get(SCALE_KEY) or {}
    unknown = sorted(set(block) - set(SCALE_FIELDS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in `scale:`; expected some of {list(SCALE_FIELDS)}")
    strings = {key: _strings(block.get(key), f"{path}: `scale.{key}`") for key in SCALE_FIELDS[1:5]}
    curves = block.get("curves") or {}
    if not isinstance(curves, Mapping) or not all(isinstance(v, Scalar) for v in curves.values()):
        raise ValueError(f"{path}: `scale.curves` must map options to values, got {curves!r}")
    seeds = block.get("seeds", [0])
    protocol = block.get("protocol", "paper")
    if protocol not in PROTOCOLS:
        raise ValueError(f"{path}: `scale.protocol: {protocol}`; expected one of {list(PROTOCOLS)}")
    return Scale(
        name=name,
        seeds=",".join(str(s) for s in seeds) if isinstance(seeds, list) else str(seeds),
        evaluate=tuple(override(key, value) for key, value in eval_block(name, folder).items()),
        curves=tuple(part for key, value in curves.items() for part in (f"--{key.replace('_', '-')}", str(value))),
        protocol=protocol,
        **strings,
    )


def evaluator_sizes(name: str, conf: str | os.PathLike | None = None) -> dict:
    """The sizes of conf/evaluators/<name>.yaml: {"action": ActionClassifierConfig's fields,
    "quality": QualityClassifierConfig's}."""
    folder = conf_dir(conf) / EVALUATORS
    path = folder / f"{name}.yaml"
    if not path.is_file():
        names = ", ".join(sorted(p.stem for p in folder.glob("*.yaml")))
        raise ValueError(f"no evaluator sizes {name!r}: expected {path}; available: {names}")
    sizes = _read(path)
    if set(sizes) != {"action", "quality"}:
        raise ValueError(f"{path}: expected an `action:` and a `quality:` block, found {sorted(sizes)}")
    return sizes


def evaluator_names(conf: str | os.PathLike | None = None) -> tuple[str, ...]:
    return tuple(sorted(path.stem for path in (conf_dir(conf) / EVALUATORS).glob("*.yaml")))


# ------------------------------------------------------------------------------ evaluate.py


def eval_options(conf: str | os.PathLike | None = None) -> frozenset[str]:
    """The options an `eval:` block may set: conf/evaluate.yaml's own values, and `evaluators`."""
    options = _read(conf_dir(conf) / "evaluate.yaml")
    return frozenset(k for k, v in options.items() if isinstance(v, Scalar)) - NOT_SCALE_OPTIONS | {EVALUATORS}


def check_eval(block: Any, options: frozenset[str], source: str | os.PathLike) -> None:
    """ValueError naming `source` unless `block` maps some of `options` to plain values."""
    if not isinstance(block, Mapping):
        raise ValueError(f"{source}: `eval:` must map evaluate.py options to values, got {block!r}")
    unknown = sorted(set(block) - options)
    if unknown:
        raise ValueError(f"{source}: {unknown} in `eval:` are not options of evaluate.py; expected {sorted(options)}")
    lists = sorted(key for key, value in block.items() if not isinstance(value, Scalar))
    if lists:
        raise ValueError(f"{source}: `eval.{lists[0]}` must be a plain value, got {block[lists[0]]!r}")


def run_eval_block(run_dir: str | os.PathLike) -> dict:
    """The `eval:` block of a training run's config.yaml ({} for a run without one, or no run)."""
    path = Path(run_dir) / "config.yaml"
    saved = _read(path) if path.is_file() else {}
    return saved.get(EVAL_KEY) or {}


def command_line_keys(overrides: Sequence[str]) -> set[str]:
    """The keys that `key=value` overrides (Hydra's task overrides) set."""
    return {override.split("=", 1)[0].lstrip("+~") for override in overrides}


def with_eval_options(
    cfg: DictConfig, command_line: Sequence[str] = (), conf: str | os.PathLike | None = None
) -> DictConfig:
    """evaluate.py's config with an `eval:` block's values for the options the command line does not set.

    The block is the experiment's that `cfg.scale` names, else the one in `cfg.run_dir`'s
    config.yaml (none: conf/evaluate.yaml's values stand). Its `evaluators: NAME` replaces
    `cfg.evaluators` by conf/evaluators/NAME.yaml (`conf`: the folder evaluate.yaml came from).
    """
    if cfg.get("scale"):
        block, source = eval_block(str(cfg.scale), conf), str(_path(str(cfg.scale), conf_dir(conf)))
    elif cfg.get("run_dir"):
        source = str(Path(cfg.run_dir) / "config.yaml")
        block = run_eval_block(cfg.run_dir)
    else:
        return cfg
    options = frozenset(str(k) for k, v in cfg.items() if isinstance(v, Scalar)) - NOT_SCALE_OPTIONS | {EVALUATORS}
    check_eval(block, options, source)
    explicit = command_line_keys(command_line)
    cfg = copy.deepcopy(cfg)
    for key, value in block.items():
        if key in explicit:
            continue
        if key == EVALUATORS:
            value = evaluator_sizes(str(value), conf)
        OmegaConf.update(cfg, key, value, merge=False)
    return cfg


def override(key: str, value: Any) -> str:
    """A `key=value` command-line override of a plain value (booleans and null as Hydra writes them)."""
    if isinstance(value, bool) or value is None:
        return f"{key}={'null' if value is None else str(value).lower()}"
    return f"{key}={quoted(value) if isinstance(value, str) else value}"


def quoted(value: str | Path) -> str:
    """A Hydra override value, in single quotes when it holds characters the grammar reserves."""
    value = str(value)
    if re.fullmatch(r"[\w/.:+@-]+", value):
        return value
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


# ------------------------------------------------------------------------------ files


def _path(name: str, conf: str | os.PathLike | None) -> Path:
    return conf_dir(conf) / EXPERIMENT / f"{name}.yaml"


def _read(path: Path) -> dict:
    try:
        content = OmegaConf.to_container(OmegaConf.load(path))
    except Exception as error:  # a YAML syntax error: say which file
        raise ValueError(f"{path}: not a readable YAML file: {error}") from error
    if not isinstance(content, dict):
        raise ValueError(f"{path}: expected a mapping, found {type(content).__name__}")
    return content


# Not hydra.compose("train", overrides=[f"experiment={name}"]), though it gives the same blocks
# (tests/test_scales.py checks every experiment against it): evaluate.py reads a scale inside its
# own @hydra.main app, where GlobalHydra is initialised and initialize_config_dir refuses to start;
# Hydra needs train.yaml and every group an experiment overrides, where a conf folder here needs
# only experiment/ and evaluate.yaml; and a `defaults:` loop is a RecursionError there, not a
# message naming the file.
def _compose(name: str, conf: Path, within: tuple[str, ...]) -> DictConfig:
    """An experiment merged over the experiments its `defaults:` names (in order, `_self_` last unless placed)."""
    path = _path(name, conf)
    if not path.is_file():
        raise ValueError(f"no experiment {name!r}: expected {path}; available: {', '.join(experiments(conf))}")
    if name in within:
        raise ValueError(f"{path}: its defaults come back to itself ({' -> '.join((*within, name))})")
    content = _read(path)
    own = OmegaConf.create({k: v for k, v in content.items() if k != "defaults"})
    parts: list[DictConfig] = []
    for entry in content.get("defaults") or []:
        if entry == "_self_":
            parts.append(own)
        elif isinstance(entry, str):  # another experiment of the group
            parts.append(_compose(entry, conf, (*within, name)))
        elif not isinstance(entry, Mapping):  # a group's choice ({"override /data": "h36m"}) is not needed here
            raise ValueError(f"{path}: a defaults entry {entry!r} is neither an experiment nor a group choice")
    if "_self_" not in (content.get("defaults") or []):
        parts.append(own)
    return cast(DictConfig, OmegaConf.merge(*parts))


def _strings(value: Any, what: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{what} must be a list of strings, got {value!r}")
    return tuple(value)
