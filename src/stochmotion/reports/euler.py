"""The Euler listing, euler_error.{md,csv}: every evaluated result's Euler-angle error per action and
horizon, each block naming its run."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from stochmotion.files import shown
from stochmotion.reports.discovery import Result
from stochmotion.reports.tables import HORIZONS_MS


def euler_listing(results: Sequence[Result]) -> pd.DataFrame:
    """One row per (evaluated result, action) with the Euler error at each horizon and its run."""
    rows = []
    for r in results:
        if r.status != "ok":
            continue
        assert r.metrics is not None, "a usable result (status ok) has its metrics.json"
        for action, errors in (r.metrics.get("euler_error") or {}).items():
            rows.append(
                {
                    "setting": r.setting or "-",
                    "method": r.method,
                    "dataset": r.dataset,
                    "seed": r.seed,
                    "action": action,
                    **{ms: (errors or {}).get(ms) for ms in HORIZONS_MS},
                    "run": shown(r.path),
                }
            )
    return pd.DataFrame(rows, columns=["setting", "method", "dataset", "seed", "action", *HORIZONS_MS, "run"])


def write_euler_table(table: pd.DataFrame, without_numbers: Sequence[Result], out: Path) -> list[Path]:
    csv_path, md_path = out / "euler_error.csv", out / "euler_error.md"
    table.to_csv(csv_path, index=False, float_format="%.4f")
    lines = [
        "# Euler-angle error (radians) on the standard test windows",
        "",
        "Every evaluated result, per action and horizon (ms): best of K = euler_k samples for stochastic "
        "methods. Each block names the run it comes from.",
        "",
    ]
    if table.empty:
        lines.append("No evaluated run with an Euler error was found.")
    for (dataset, method, run), group in table.groupby(["dataset", "method", "run"], sort=True):
        lines += [
            f"## {dataset}: {method}",
            "",
            f"Run: `{run}`",
            "",
            "| action | " + " | ".join(f"{ms} ms" for ms in HORIZONS_MS) + " |",
        ]
        lines.append("|---" * (len(HORIZONS_MS) + 1) + "|")
        for action, errors in zip(group["action"], group[list(HORIZONS_MS)].to_numpy()):
            lines.append(f"| {action} | " + " | ".join("n/a" if pd.isna(e) else f"{e:.2f}" for e in errors) + " |")
        lines.append("")
    if without_numbers:
        lines += ["## Results without numbers", "", "Failed, unfinished, unevaluated or unreadable:", ""]
        lines += [f"- {r.method or '?'} / {r.dataset or '?'}: {r.describe()}" for r in without_numbers]
    md_path.write_text("\n".join(lines) + "\n")
    return [md_path, csv_path]
