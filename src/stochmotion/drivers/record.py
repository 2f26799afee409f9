"""The record of a reproduction: how its files were made (commands, exit statuses, wall times,
the git commit, the machine).

`RUNS/reproduction_log.jsonl` gets a line per invocation (its command, git state and machine)
and per step (command, exit status, wall time), across all invocations; from it
`OUT/reproduction.json` and `OUT/REPRODUCTION.md` give the exact commands, the git commit, the
machine and the wall times per dataset, method and step (`git_state` and `machine`:
`stochmotion.project`, which every other record reads them from too).

A record holds the invocations that reported into its OUT (their `out`, or the `--out` of their
command): the settings of a scale share RUNS, and so its log, but each report is made by its
own invocations. The record is cumulative: the invocations and steps of an OUT/reproduction.json
already there that the log no longer holds (an earlier sitting's runs folder, another machine's)
are kept beside the log's, so a report made in parts names every command that made it. Each training
step gets its run's `iterations` (metrics.json's global_step, read from the run when the record
is written, or kept from the earlier record where the run has moved since), and the record's
`training_speed` gives, per run, iterations over the wall time of
its train and resume commands (whole commands: start-up, data, validation and checkpoints
included; the runs of `--jobs N` side by side, each on its share of the cores).
"""

from __future__ import annotations

import json
import shlex
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from stochmotion.files import shown, shown_in, write_text_atomically
from stochmotion.project import checkout_of, code_changes

LOG_FILE = "reproduction_log.jsonl"
STEP_NAMES = ("baseline", "train", "resume", "evaluate", "curves")
DRIVER = "stochmotion.drivers.reproduce"


def default_out(scale: str, settings: Sequence[str] = ()) -> str:
    """Where an invocation without --out reports: reports/SCALE, or reports/SCALE/A+B for --settings A,B."""
    return f"reports/{scale}" + (f"/{'+'.join(settings)}" if settings else "")


def invocation_out(start: dict) -> str | None:
    """The OUT an invocation reported into: its logged `out`, else its command's `--out` (or the
    default of its logged scale and its `--settings`); None for a command that is not the driver's."""
    if start.get("out"):
        return start["out"]
    words = shlex.split(start.get("command") or "")
    if DRIVER not in words:
        return None
    options: dict[str, str] = {}
    for i, word in enumerate(words):
        name, equals, value = word.partition("=")
        if name in ("--out", "--scale", "--settings"):
            options[name] = value if equals else (words[i + 1] if i + 1 < len(words) else "")
    if "--out" in options:
        return options["--out"]
    settings = [s for s in options.get("--settings", "").split(",") if s]
    return default_out(start.get("scale") or options.get("--scale", "cpu_small"), settings)


def reports_into(start: dict, out: Path) -> bool:
    """Whether the invocation reported into `out`: its OUT ends with the parts of `out` below the
    checkout (`reports/...`), wherever the checkout was; unknown (not the driver's) counts as yes."""
    target = invocation_out(start)
    if target is None:
        return True
    checkout = checkout_of(out)
    wanted = (out.absolute().relative_to(checkout) if checkout else out.absolute()).parts
    return Path(target).parts[-len(wanted) :] == wanted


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


TRAINING_STEPS = ("train", "resume")
RUN_OPTIONS = ("hydra.run.dir=", "resume=")  # where a train / resume command names its run


def trained_run(command: str) -> Path | None:
    """The run directory a train.py command trains into (or resumes), if it names one."""
    for word in shlex.split(command):
        for option in RUN_OPTIONS:
            if word.startswith(option):
                return Path(word[len(option) :])
    return None


def with_iterations(step: dict) -> dict:
    """A training step with its run's `iterations` (global_step of RUN/metrics.json) where the run
    is readable and the step has none yet; any other step as it is."""
    if step.get("step") not in TRAINING_STEPS or "iterations" in step or step.get("returncode") != 0:
        return step
    run = trained_run(step["command"])
    try:
        iterations = json.loads((run / "metrics.json").read_text())["global_step"] if run else None
    except (OSError, ValueError, KeyError, TypeError):
        return step
    return {**step, "iterations": iterations} if isinstance(iterations, int) else step


def with_recorded_iterations(log: list[dict], record: Path) -> list[dict]:
    """The log's steps, each training step with the `iterations` an earlier OUT/reproduction.json
    gave the same step (invocation, start and command), so that a run moved or removed since
    keeps them (`with_iterations` reads only the runs still where their commands put them)."""
    try:
        earlier = json.loads(record.read_text()).get("steps", [])
    except (OSError, ValueError, AttributeError):
        return log
    known = {_step_key(step): step["iterations"] for step in earlier if "iterations" in step}
    return [
        {**entry, "iterations": known[_step_key(entry)]}
        if entry.get("event") == "step" and "iterations" not in entry and _step_key(entry) in known
        else entry
        for entry in log
    ]


def _step_key(step: dict) -> tuple:
    return step.get("invocation"), step.get("started"), tuple(step.get("command") or ())


def training_speed(steps: Sequence[dict]) -> dict:
    """Per run (`dataset/method`) whose every training step succeeded and knows its iterations:
    the iterations, the wall time of its train and resume commands, and their ratio."""
    per_run: dict = defaultdict(list)
    for step in steps:
        if step.get("step") in TRAINING_STEPS and step["dataset"]:
            per_run[f"{step['dataset']}/{step['method']}"].append(step)
    speeds = {}
    for key, trained in per_run.items():
        if all(step["returncode"] == 0 and "iterations" in step for step in trained):
            iterations, wall_s = max(step["iterations"] for step in trained), sum(step["wall_s"] for step in trained)
            speeds[key] = {
                "iterations": iterations,
                "wall_s": round(wall_s, 1),
                "iterations_per_second": round(iterations / wall_s, 3) if wall_s > 0 else None,
            }
    return speeds


def earlier_entries(record: Path, logged: set[str]) -> list[dict]:
    """The log entries of an earlier OUT/reproduction.json's invocations that the log lacks."""
    try:
        earlier = json.loads(record.read_text())
    except (OSError, ValueError):
        return []
    entries: list[dict] = []
    for invocation in earlier.get("invocations", []):
        if invocation.get("invocation") in logged:
            continue
        start = {k: v for k, v in invocation.items() if k not in ("wall_s", "finished")}
        entries.append(start)
        if invocation.get("finished"):
            entries.append({"event": "end", "invocation": invocation["invocation"], "wall_s": invocation["wall_s"]})
    earlier_steps = [step for step in earlier.get("steps", []) if step.get("invocation") not in logged]
    return entries + earlier_steps


def with_code_changes(start: dict) -> dict:
    """An invocation's start with `git.dirty` whether code was changed (`code_changes`), also for
    one logged when it meant any file."""
    git = start.get("git")
    if not isinstance(git, dict) or "changed_files" not in git:
        return start
    return {**start, "git": {**git, "dirty": bool(code_changes(git["changed_files"]))}}


def summarise(entries: list[dict]) -> dict:
    """Invocations, and wall times per dataset, method and step over all of them."""
    invocations = {e["invocation"]: with_code_changes(e) for e in entries if e.get("event") == "start"}
    ends = {e["invocation"]: e for e in entries if e.get("event") == "end"}
    steps = sorted((with_iterations(e) for e in entries if e.get("event") == "step"), key=lambda e: e["started"])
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
        "training_speed": training_speed(steps),
    }


def write_record(runs: Path, out: Path) -> tuple[Path, Path]:
    """OUT/reproduction.json and OUT/REPRODUCTION.md from the log of every invocation, with an
    earlier record's invocations that the log lacks (see the module docstring)."""
    json_path, md_path = out / "reproduction.json", out / "REPRODUCTION.md"
    log = read_log(runs)
    logged = {e["invocation"] for e in log if "invocation" in e}
    entries = earlier_entries(json_path, logged) + with_recorded_iterations(log, json_path)
    elsewhere = {e["invocation"] for e in entries if e.get("event") == "start" and not reports_into(e, out)}
    summary = summarise([e for e in entries if e.get("invocation") not in elsewhere])
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomically(json_path, json.dumps(summary, indent=1) + "\n")
    minutes = lambda s: f"{s / 60:.1f}"  # noqa: E731
    wall = summary["wall_s"]
    elapsed = sum(inv["wall_s"] for inv in summary["invocations"] if inv.get("wall_s") is not None)
    lines = [
        "# CPU-scale reproduction: how these files were made",
        "",
        "Commands ran from the repository root; paths below it are shown relative to it.",
        "",
        f"Runs: `{shown(runs)}`. The invocations took {minutes(elapsed)} min from start to "
        f"end; the steps' wall times add up to {minutes(wall['total'])} min (steps of parallel jobs overlap).",
        "",
        "## Invocations",
        "",
    ]
    for inv in summary["invocations"]:
        git = inv.get("git", {})
        # Classified again from the files, so that an invocation logged before `dirty` meant code is read alike.
        code = code_changes(git.get("changed_files", []))
        others = sorted(set(git.get("changed_files", [])) - set(code))
        dirty = f" with uncommitted changes to {', '.join(code)}" if code else ""
        dirty += f" (uncommitted files no run reads: {', '.join(others)})" if others else ""
        took = f"{minutes(inv['wall_s'])} min" if inv.get("wall_s") is not None else "interrupted"
        lines += [
            f"- {inv['started']} ({took}): `{shown_in(inv['command'])}`",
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
    if summary["training_speed"]:
        lines += [
            "",
            "## Training speed",
            "",
            "Iterations over the wall time of each run's train and resume commands (start-up, data, "
            "validation and checkpoints included):",
            "",
            "| dataset / method | iterations | minutes | it/s |",
            "|---|---|---|---|",
        ]
        for key, speed in sorted(summary["training_speed"].items()):
            rate = speed["iterations_per_second"]
            lines.append(
                f"| {key} | {speed['iterations']} | {minutes(speed['wall_s'])} | "
                + (f"{rate:.2f}" if rate is not None else "")
                + " |"
            )
    lines += ["", "## Steps", "", "Every command, in order, with its exit status and wall time:", ""]
    for e in summary["steps"]:
        lines.append(f"- {e['started']} `{shown_in(e['command'])}`: exit {e['returncode']}, {e['wall_s']:.0f} s")
    if summary["failed_steps"]:
        lines += ["", "## Failed steps", ""] + [
            f"- {e['dataset']}/{e['method']} {e['step']}: `{shown_in(e['command'])}`" for e in summary["failed_steps"]
        ]
    write_text_atomically(md_path, "\n".join(lines) + "\n")
    return json_path, md_path
