"""The record of a reproduction: how its files were made (commands, exit statuses, wall times,
the git commit, the machine).

`RUNS/reproduction_log.jsonl` gets a line per invocation (its command, git state and machine)
and per step (command, exit status, wall time), across all invocations; from it
`OUT/reproduction.json` and `OUT/REPRODUCTION.md` give the exact commands, the git commit, the
machine and the wall times per dataset, method and step (`git_state` and `machine`:
`stochmotion.project`, which every other record reads them from too).
"""

from __future__ import annotations

import json
import shlex
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from stochmotion.files import shown, shown_in
from stochmotion.project import project_root

LOG_FILE = "reproduction_log.jsonl"
STEP_NAMES = ("baseline", "train", "resume", "evaluate", "curves")

# ------------------------------------------------------------------------------ log


def step_entry(
    step: str, dataset: str, method: str, command: Sequence[str], returncode: int, wall_s: float, started: float
) -> dict:
    """A step's line of the log (without its invocation)."""
    return {
        "event": "step",
        "step": step,
        "dataset": dataset,
        "method": method,
        "command": shlex.join(command),
        "returncode": returncode,
        "wall_s": round(wall_s, 1),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(started)),
    }


def read_log(runs: Path) -> list[dict]:
    path = runs / LOG_FILE
    if not path.is_file():
        return []
    entries = []
    for line in path.read_text().splitlines():
        try:
            entries.append(json.loads(line))
        except ValueError:
            continue  # a line cut short by an interruption
    return entries


def summarise(entries: list[dict]) -> dict:
    """Invocations, and wall times per dataset, method and step over all of them."""
    invocations = {e["invocation"]: e for e in entries if e.get("event") == "start"}
    ends = {e["invocation"]: e for e in entries if e.get("event") == "end"}
    steps = [e for e in entries if e.get("event") == "step"]
    per_method: dict = defaultdict(lambda: defaultdict(float))
    per_dataset: dict = defaultdict(float)
    for e in steps:
        if e["dataset"]:
            per_method[f"{e['dataset']}/{e['method']}"][e["step"]] += e["wall_s"]
            per_dataset[e["dataset"]] += e["wall_s"]
    total = sum(e["wall_s"] for e in steps)
    return {
        "invocations": [
            {**invocations[i], "wall_s": ends.get(i, {}).get("wall_s"), "finished": i in ends} for i in invocations
        ],
        "steps": steps,
        "wall_s": {
            "total": round(total, 1),
            "per_dataset": {k: round(v, 1) for k, v in per_dataset.items()},
            "per_method": {k: {s: round(t, 1) for s, t in v.items()} for k, v in per_method.items()},
        },
        "failed_steps": [e for e in steps if e["returncode"] != 0],
    }


def write_record(runs: Path, out: Path) -> tuple[Path, Path]:
    """OUT/reproduction.json and OUT/REPRODUCTION.md from the log of every invocation."""
    summary = summarise(read_log(runs))
    out.mkdir(parents=True, exist_ok=True)
    json_path, md_path = out / "reproduction.json", out / "REPRODUCTION.md"
    json_path.write_text(json.dumps(summary, indent=1) + "\n")
    minutes = lambda s: f"{s / 60:.1f}"  # noqa: E731
    wall = summary["wall_s"]
    elapsed = sum(inv["wall_s"] for inv in summary["invocations"] if inv.get("wall_s") is not None)
    lines = [
        "# CPU-scale reproduction: how these files were made",
        "",
        "Commands ran from the repository root; paths below it are shown relative to it.",
        "",
        f"Runs: `{shown(runs, project_root(()))}`. The invocations took {minutes(elapsed)} min from start to "
        f"end; the steps' wall times add up to {minutes(wall['total'])} min (steps of parallel jobs overlap).",
        "",
        "## Invocations",
        "",
    ]
    for inv in summary["invocations"]:
        git = inv.get("git", {})
        dirty = f" with uncommitted changes to {', '.join(git['changed_files'])}" if git.get("dirty") else ""
        took = f"{minutes(inv['wall_s'])} min" if inv.get("wall_s") is not None else "interrupted"
        lines += [
            f"- {inv['started']} ({took}): `{shown_in(inv['command'], project_root(()))}`",
            f"  - git commit `{git.get('commit')}`{dirty}",
        ]
    machines = {json.dumps(inv.get("machine"), sort_keys=True) for inv in summary["invocations"]}
    lines += ["", "## Machine", ""]
    for described in sorted(machines):
        facts = json.loads(described) or {}
        packages = facts.pop("versions", None) or {}
        lines.append("- " + ", ".join(f"{k}: {v}" for k, v in facts.items()))
        lines.append("  - versions: " + (", ".join(f"{k} {v}" for k, v in packages.items()) or "not recorded"))
    lines += [
        "",
        "## Wall times (minutes)",
        "",
        "| dataset / method | " + " | ".join(STEP_NAMES) + " | total |",
        "|---" * (len(STEP_NAMES) + 2) + "|",
    ]
    for key, steps in sorted(wall["per_method"].items()):
        cells = [minutes(steps[s]) if s in steps else "" for s in STEP_NAMES]
        lines.append(f"| {key} | " + " | ".join(cells) + f" | {minutes(sum(steps.values()))} |")
    for dataset, seconds in sorted(wall["per_dataset"].items()):
        lines.append(f"| **{dataset}** |" + " |" * len(STEP_NAMES) + f" {minutes(seconds)} |")
    lines += ["", "## Steps", "", "Every command, in order, with its exit status and wall time:", ""]
    for e in summary["steps"]:
        lines.append(
            f"- {e['started']} `{shown_in(e['command'], project_root(()))}`: "
            f"exit {e['returncode']}, {e['wall_s']:.0f} s"
        )
    if summary["failed_steps"]:
        lines += ["", "## Failed steps", ""] + [
            f"- {e['dataset']}/{e['method']} {e['step']}: `{shown_in(e['command'], project_root(()))}`"
            for e in summary["failed_steps"]
        ]
    md_path.write_text("\n".join(lines) + "\n")
    return json_path, md_path
