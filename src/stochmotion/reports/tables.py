"""The specs of Tables 1-3: which columns (metrics.json paths, digits), grouped by dataset or action, and which rows.

The rows are the methods conf/ puts in each table (stochmotion.methods); Table 1 adds reference
rows (real motion and the zero-velocity baseline), Tables 2-3 group the Euler-angle error by
action, one column per horizon. `stochmotion.reports.build` fills a spec with cells,
`stochmotion.reports.render` writes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from stochmotion import methods

HORIZONS_MS = ("80", "160", "320", "400", "560", "1000")
STANDARD_ACTIONS = ("walking", "eating", "smoking", "discussion")
DATASET_LABELS = {"h36m": "Human3.6M", "cmu": "CMU Mocap", "synthetic": "synthetic"}


@dataclass(frozen=True)
class Column:
    key: str  # the column's name in the CSV
    label: str
    metric: tuple[str, ...]  # path into metrics.json
    digits: int = 2
    fmt: str | None = None  # a format spec replacing the fixed `digits` (e.g. ".3g", ",.0f")


@dataclass(frozen=True)
class Group:
    key: str
    label: str
    dataset: str
    columns: tuple[Column, ...]


@dataclass(frozen=True)
class TableSpec:
    name: str
    title: str
    caption: str
    rows: tuple[str, ...]  # methods, computed
    groups: tuple[Group, ...]
    literature_metric: str = "column"  # how literature rows address a column: by the column key
    # Computed rows that are not methods but what a metric gives real motion and the simplest
    # predictor (Table 1's Quality must be about 0.5 for real motion, far lower for zero velocity).
    references: tuple[str, ...] = ()


def table1_spec() -> TableSpec:
    columns = (
        Column("diversity", "Diversity", ("diversity",), 3),
        Column("quality", "Quality", ("quality",), 3),
        Column("inception_score", "IS", ("inception_score", "mean"), 2),
        Column("elbo", "ELBO", ("elbo",), 1),
        Column("kl_test", "KL", ("kl_test",), 2),
        Column("kl_train", "Tr KL", ("kl_train",), 2),
        Column("parameters", "Params", ("parameters_sampling",), 0, ",.0f"),
        Column("noise_weight_ratio", "Noise / cond. weights", ("noise_weight_ratio",), 3, ".3g"),
    )
    return TableSpec(
        "table1",
        "Table 1: quality and diversity of the stochastic schemes",
        "Diversity in the model's output space (higher: more diverse), Quality = 1 - held-out accuracy of a "
        "real-vs-generated classifier (0.5: indistinguishable), conditional Inception Score (IS), test ELBO "
        "(reconstruction + KL, lower is better) with its KL, the training KL of the evaluated model (Tr KL: KL "
        "without the annealing weight on a fixed, seeded set of training windows), the parameters used at "
        "sampling (Params) and the norm of the weights acting on z over that of the weights acting on the "
        "condition (SPEC 5; through g's weights and bias for Mix-and-Match and Yan; the paper's text gives "
        "0.008 / 232.85 for the concatenation model); SPEC 5. Every column of a row comes from one checkpoint "
        "of each run. N/A: the scheme has no posterior, hence no KL; not comparable: Walker's KL is a sum of "
        "per-step KLs (its values in the notes). Reference rows, computed by the same code: real test motion "
        "offered as a method's samples (`baseline=real_motion`; its Quality must be about 0.5) and the "
        "zero-velocity baseline.",
        methods.rows_of("table1"),
        tuple(Group(d, DATASET_LABELS[d], d, columns) for d in ("h36m", "cmu")),
        references=methods.references_of("table1"),
    )


def euler_groups(actions: Sequence[str], horizons: Sequence[str]) -> tuple[Group, ...]:
    return tuple(
        Group(a, a, "h36m", tuple(Column(ms, f"{ms}", ("euler_error", a, ms), 2) for ms in horizons)) for a in actions
    )


def table2_spec(actions: Sequence[str], horizons: Sequence[str]) -> TableSpec:
    return TableSpec(
        "table2",
        "Table 2: best-of-K Euler-angle error of the stochastic schemes on Human3.6M",
        "S-MSE (SPEC 5): per standard window (SPEC 4.1) the sample of lowest mean error over the 25 evaluated "
        "frames, out of K = euler_k samples; Euler-angle error (radians) at each horizon (ms), mean over 8 windows.",
        methods.rows_of("table2"),
        euler_groups(actions, horizons),
    )


def table3_spec(actions: Sequence[str], horizons: Sequence[str]) -> TableSpec:
    return TableSpec(
        "table3",
        "Table 3: Euler-angle error beside deterministic methods on Human3.6M",
        "Computed rows: the zero-velocity baseline, the deterministic GRU (conditioning=none) and Mix-and-Match "
        "(best of K = euler_k samples). Reported rows: numbers published by others, read from the literature CSV, "
        "with their citations; they come from other code and training budgets.",
        methods.rows_of("table3"),
        euler_groups(actions, horizons),
    )


def columns_of(spec: TableSpec) -> list[tuple[Group, Column]]:
    return [(g, c) for g in spec.groups for c in g.columns]
