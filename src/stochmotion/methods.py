"""The methods that tables, figures, sweeps and reproductions know, read from conf/.

Every trained scheme is a file of conf/conditioning/ and every untrained baseline one of
conf/baseline/; each says how reports show it in a `report:` block beside its `_target_`:

    report:
      label: Mix-and-Match        # name in tables and legends (default: the file's name)
      colour: "#d62728"           # colour in figures (default: matplotlib's cycle)
      order: 40                   # position among the rows (lower first; default 100)
      rows: [table1, table2]      # tables with a computed row of it
      references: []              # tables with a reference row of it (Table 1: real motion)
      figures: [fig5, fig6]       # figures that draw it (fig4: the method whose samples are shown)
      ablation: false             # true: a variant of a scheme (conf/conditioning/yan_rank.yaml),
                                  # trained only when named and shown only where it has runs

The block is for reports only: `strip_report` removes it before a config is instantiated, so
the class never sees it. A sweep (sweeps/*.yaml) takes its `conditioning` axis from here through
the `stochmotion_schemes` resolver, and the sweep driver evaluates the baselines of its tables.
A file added to or changed in conf/ counts from the next call, with no reinstall.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from stochmotion.project import ProjectRootError, project_root

REPORT_KEY = "report"
SCHEME, BASELINE = "conditioning", "baseline"  # the conf/ folder each kind lives in
DEFAULT_ORDER = 100
FIELDS = {"label", "colour", "order", "rows", "references", "figures", "ablation"}


@dataclass(frozen=True)
class Method:
    """One method as reports show it."""

    name: str  # the config's name: conditioning=<name> or baseline=<name>
    kind: str  # SCHEME (trained) or BASELINE (evaluated without training)
    label: str
    colour: str | None = None
    order: int = DEFAULT_ORDER
    rows: tuple[str, ...] = ()
    references: tuple[str, ...] = ()
    figures: tuple[str, ...] = ()
    ablation: bool = False

    def in_any(self, outputs: Iterable[str]) -> bool:
        """Whether a table or figure of `outputs` shows this method."""
        return bool(set(outputs) & {*self.rows, *self.references, *self.figures})


def strip_report(config: Any) -> Any:
    """A conditioning or baseline config without its `report:` block (what the class receives).

    A DictConfig comes back as a plain, resolved dict (its interpolations, like real motion's
    `data: ${data}`, resolved against the whole config first).
    """
    if OmegaConf.is_dict(config):
        config = OmegaConf.to_container(config, resolve=True)
    if isinstance(config, Mapping):
        return {key: value for key, value in config.items() if key != REPORT_KEY}
    return config


def parse(name: str, kind: str, report: Mapping | None, path: Path | str) -> Method:
    """A `report:` block checked, with the file it came from in every error."""
    report = dict(report or {})
    unknown = sorted(set(report) - FIELDS)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in `report:`; expected some of {sorted(FIELDS)}")
    lists = {}
    for key in ("rows", "references", "figures"):
        value = report.get(key) or ()
        if isinstance(value, str) or not all(isinstance(v, str) for v in value):
            raise ValueError(f"{path}: `report.{key}` must be a list of table or figure names, got {value!r}")
        lists[key] = tuple(value)
    order = report.get("order", DEFAULT_ORDER)
    if not isinstance(order, int) or isinstance(order, bool):
        raise ValueError(f"{path}: `report.order` must be an integer, got {order!r}")
    ablation = report.get("ablation", False)
    if not isinstance(ablation, bool):
        raise ValueError(f"{path}: `report.ablation` must be true or false, got {ablation!r}")
    return Method(name, kind, str(report.get("label") or name), report.get("colour"), order, **lists, ablation=ablation)


def conf_dir() -> Path:
    return project_root(("conf",)) / "conf"


def registry(conf: Path | None = None) -> dict[str, Method]:
    """Every method of conf/conditioning and conf/baseline, by name, in report order.

    Read again whenever a file of either folder is added, removed or changed.
    """
    conf = conf_dir() if conf is None else conf
    files = [(kind, path) for kind in (SCHEME, BASELINE) for path in sorted((conf / kind).glob("*.yaml"))]
    stats = [path.stat() for _, path in files]
    key = (str(conf), tuple((str(path), s.st_mtime_ns, s.st_size) for (_, path), s in zip(files, stats)))
    if key not in _READ:
        _READ.clear()
        _READ[key] = _read(conf, files)
    return _READ[key]


_READ: dict[tuple, dict[str, Method]] = {}


def _read(conf: Path, files: list[tuple[str, Path]]) -> dict[str, Method]:
    found: list[Method] = []
    for kind, path in files:
        try:
            raw = OmegaConf.to_container(OmegaConf.load(path))
        except Exception as error:  # a YAML syntax error: say which file
            raise ValueError(f"{path}: not a readable YAML file: {error}") from error
        report = raw.get(REPORT_KEY) if isinstance(raw, dict) else None
        found.append(parse(path.stem, kind, report, path))
    names = [m.name for m in found]
    clashes = sorted({n for n in names if names.count(n) > 1})
    if clashes:
        raise ValueError(f"{conf}: {clashes} named both in conditioning/ and baseline/; rename one")
    return {m.name: m for m in sorted(found, key=lambda m: (m.order, m.name))}


def _select(conf: Path | None, keep: Callable[[Method], bool]) -> tuple[str, ...]:
    """The names of the registry's methods that `keep` accepts, in report order."""
    return tuple(m.name for m in registry(conf).values() if keep(m))


def rows_of(output: str, conf: Path | None = None) -> tuple[str, ...]:
    """The methods with a computed row in table `output`, in order."""
    return _select(conf, lambda m: output in m.rows)


def references_of(output: str, conf: Path | None = None) -> tuple[str, ...]:
    return _select(conf, lambda m: output in m.references)


def drawn_in(figure: str, conf: Path | None = None) -> tuple[str, ...]:
    """The methods that figure `figure` draws, in order."""
    return _select(conf, lambda m: figure in m.figures)


def _of_kind(kind: str, outputs: Iterable[str] | None, conf: Path | None, ablations: bool = False) -> tuple[str, ...]:
    shown = None if outputs is None else tuple(outputs)
    return _select(
        conf, lambda m: m.kind == kind and (shown is None or m.in_any(shown)) and (ablations or not m.ablation)
    )


def schemes(outputs: Iterable[str] | None = None, conf: Path | None = None, ablations: bool = False) -> tuple[str, ...]:
    """Trained schemes shown in any of `outputs` (every scheme of conf/conditioning when None);
    the ablations among them only with `ablations`."""
    return _of_kind(SCHEME, outputs, conf, ablations)


def ablations(outputs: Iterable[str] | None = None, conf: Path | None = None) -> tuple[str, ...]:
    """The ablation variants of conf/conditioning shown in any of `outputs`."""
    return _select(conf, lambda m: m.kind == SCHEME and m.ablation and (outputs is None or m.in_any(tuple(outputs))))


def is_ablation(name: str) -> bool:
    method = _lookup(name)
    return bool(method and method.ablation)


def baselines(outputs: Iterable[str] | None = None, conf: Path | None = None) -> tuple[str, ...]:
    """Untrained baselines shown in any of `outputs` (every one of conf/baseline when None)."""
    return _of_kind(BASELINE, outputs, conf)


def label(name: str) -> str:
    """The method's label; its name when conf/ does not know it (or is not at hand)."""
    method = _lookup(name)
    return method.label if method else name


def colour(name: str) -> str | None:
    method = _lookup(name)
    return method.colour if method else None


def _lookup(name: str) -> Method | None:
    try:
        return registry().get(name)
    except ProjectRootError:  # outside a checkout, labels fall back to names
        return None


def schemes_resolver(*outputs: Any) -> str:
    """`${stochmotion_schemes:${sweep.tables},${sweep.figures}}`: a sweep's comma-separated axis."""
    flat: list[str] = []
    for output in outputs:
        flat += (
            [str(o) for o in output]
            if isinstance(output, (list, tuple)) or OmegaConf.is_list(output)
            else [str(output)]
        )
    found = schemes(flat)
    if not found:
        raise ValueError(f"no scheme of conf/conditioning has a `report:` entry for {flat}")
    return ",".join(found)
