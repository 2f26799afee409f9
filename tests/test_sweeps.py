"""The sweeps of sweeps/ (Hydra multirun definitions), their Makefile targets, and the resumable
CPU-scale reproduction (stochmotion.drivers.sweeps, stochmotion.drivers.reproduce).

Configs are composed with Hydra's compose API; one real multirun and one real reproduction run
at the `smoke` scale on a small Human3.6M-format release built on the fly.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml
from conftest import small_h36m_files, write_release
from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from scripts import run_script

from stochmotion import scales
from stochmotion.drivers import reproduce
from stochmotion.drivers.commands import multirun_command as train_command
from stochmotion.drivers.protocol_steps import STEPS, steps_for
from stochmotion.drivers.record import LOG_FILE, read_log, step_entry, write_record
from stochmotion.drivers.sweeps import (
    available_sweeps,
    load_sweep,
    main,
    training_runs,
)
from stochmotion.files import shown
from stochmotion.project import machine

ROOT = Path(__file__).resolve().parents[1]
os.environ["WANDB_MODE"] = "disabled"


def compose_train(*overrides: str):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("train", overrides=list(overrides), return_hydra_config=True)


def sweep_jobs(name: str, scale: str, seeds: str) -> list[list[str]]:
    """The jobs Hydra's basic sweeper makes of a sweep file at a scale, seeds from the command line."""
    base = [f"hydra.searchpath=[file://{ROOT}]", f"+sweeps={name}", f"experiment={scales.load(scale).experiment}"]
    cfg = compose_train(*base)
    params = [f"{k}={v}" for k, v in cfg.hydra.sweeper.params.items()] + [f"seed={seeds}"]
    jobs = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(params), None)[0]
    return [base + job for job in jobs]


@pytest.mark.parametrize("scale", ["cpu_small", "paper"])
def test_every_sweep_expands_to_its_axes_and_every_job_composes(scale):
    assert set(available_sweeps()) >= {"table1", "table23", "fig56"}
    hidden = {"cpu_small": 128, "paper": 1024}[scale]
    for name in available_sweeps():
        sweep = load_sweep(name)
        jobs = sweep_jobs(name, scale, "0,1,2")
        assert len(jobs) == len(sweep.datasets) * len(sweep.methods) * 3, name
        for job in (jobs[0], jobs[-1]):
            cfg = compose_train(*job)
            overrides = dict(o.split("=", 1) for o in job[3:])
            assert (
                cfg.data.dataset == overrides["data"]
                and cfg.hydra.runtime.choices.conditioning == overrides["conditioning"]
            )
            assert cfg.model.hidden_size == hidden and cfg.sweep.name == name
            if sweep.quality_curves:
                curves = cfg.callbacks.training_curves
                assert curves.every_n_train_steps == cfg.callbacks.periodic_checkpoint.every_n_train_steps
    assert load_sweep("table1").datasets == ("h36m", "cmu") and load_sweep("table23").baselines == ("zero_velocity",)
    with pytest.raises(ValueError, match="available: fig56, table1, table23"):
        load_sweep("table9")


def test_jobs_run_in_parallel_with_joblib_or_on_slurm(tmp_path):
    sweep, scale = load_sweep("table1"), scales.load("paper")
    local = train_command(sweep, scale, "0,1,2", tmp_path, launcher="local", jobs=3)
    assert "hydra/launcher=local_parallel" in local and "hydra.launcher.n_jobs=3" in local and "seed=0,1,2" in local
    cfg = compose_train("hydra/launcher=local_parallel", "hydra.launcher.n_jobs=3")
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher") and cfg.hydra.launcher.n_jobs == 3
    slurm = train_command(sweep, scale, "0", tmp_path, launcher="slurm")
    assert "hydra/launcher=slurm" in slurm
    cfg = compose_train("hydra/launcher=slurm", "experiment=paper", "data=cmu", "hydra.launcher.partition=gpu")
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher") and cfg.data.dataset == "cmu"


def test_makefile_targets_call_the_drivers():
    def dry(*args: str) -> str:
        done = subprocess.run(["make", "-n", *args], cwd=ROOT, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout.replace("\\\n", " ")

    out = dry("sweep-table1", "SCALE=paper", "JOBS=4", "LAUNCHER=slurm", "SEEDS=0,1,2")
    assert (
        "-m stochmotion.drivers.sweeps table1 --scale paper --jobs 4 --launcher slurm" in out and "--seeds 0,1,2" in out
    )
    assert "-m stochmotion.drivers.sweeps table23 " in dry(
        "sweep-table2"
    ) and "-m stochmotion.drivers.sweeps fig56 " in dry("sweep-fig56")
    assert "--dataset all" in dry("reproduce-cpu") and "--dataset cmu" in dry("reproduce-cpu", "DATASET=cmu")
    assert "-m stochmotion.reports --runs r --out o" in dry("tables", "RUNS=r", "OUT=o")
    positions = " ".join(dry("reproduce-positions", "METHODS=mixmatch,yan", "SEEDS=0,1,2").split())
    assert "-m stochmotion.drivers.reproduce --scale position_protocol --methods mixmatch,yan --jobs 2" in positions
    assert "--seeds 0,1,2 --runs runs/position_protocol --out reports/position_protocol" in positions
    increments = " ".join(dry("reproduce-positions", "SETTINGS=position_protocol_root_increments").split())
    assert "--settings position_protocol_root_increments --out reports/position_protocol" in increments
    # make tables: the position protocol's table from its archive, where one exists
    assert (
        "-m stochmotion.reports.positions --records reports/position_protocol/runs" in dry("tables")
        or not (ROOT / "reports" / "position_protocol" / "runs").is_dir()
    )


def test_driver_prints_every_step_of_a_sweep(capsys, tmp_path):
    assert (
        main(["table23", "--scale", "smoke", "--dry-run", "--runs", str(tmp_path / "r"), "--out", str(tmp_path / "o")])
        == 0
    )
    printed = capsys.readouterr().out
    assert "train.py -m" in printed and "+sweeps=table23" in printed and "experiment=smoke" in printed
    assert "evaluate.py baseline=zero_velocity data=h36m" in printed and "-m stochmotion.reports" in printed
    assert not (tmp_path / "r").exists()


@pytest.fixture(scope="module")
def release(tmp_path_factory) -> Path:
    """Walking and eating of every subject; runs validate on S11 (the sequences are short)."""
    return write_release(tmp_path_factory.mktemp("release"), small_h36m_files(), as_zip=True, prefix="h3.6m/dataset/")


def test_a_multirun_sweeps_seeds_into_named_run_directories(release, tmp_path):
    sweep_dir = tmp_path / "table1"
    command = train_command(
        load_sweep("table1"),
        scales.load("smoke"),
        "0,1",
        sweep_dir,
        overrides=[
            "data=h36m",
            "conditioning=mixmatch",
            f"data.source={release}",
            "data.val_subjects=[11]",
            f"paths.cache_dir={tmp_path / 'cache'}",
        ],
    )
    assert command[0] == sys.executable
    done = run_script(command[1:], cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    runs = training_runs(sweep_dir)
    assert [r.name for r in runs] == ["h36m_mixmatch_seed0", "h36m_mixmatch_seed1"]
    for seed, run in enumerate(runs):
        config = yaml.safe_load((run / "config.yaml").read_text())
        assert config["seed"] == seed and config["sweep"]["name"] == "table1" and (run / "metrics.json").is_file()


def test_reproduction_resumes_skips_finished_steps_and_records_itself(release, tmp_path):
    args = [
        "--scale",
        "smoke",
        "--dataset",
        "h36m",
        "--methods",
        "none",
        "--source",
        f"h36m={release}",
        "--runs",
        str(tmp_path / "runs"),
        "--out",
        str(tmp_path / "out"),
        "--train-arg",
        f"data.cache_dir={tmp_path / 'cache'}",
        "--train-arg=data.val_subjects=[11]",
        "--eval-arg",
        f"data.cache_dir={tmp_path / 'cache'}",
        "--report-arg=--no-figures",  # the tables only: tests/test_figures.py draws the figures from runs
    ]
    done = run_script(["-m", "stochmotion.drivers.reproduce", *args], cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    run = reproduce.run_dir(tmp_path / "runs", "h36m", "none", 0)
    assert (run / "eval" / "metrics.json").is_file()
    for baseline in reproduce.baselines():
        assert (reproduce.baseline_dir(tmp_path / "runs", "h36m", baseline) / "metrics.json").is_file()
    assert reproduce.main(args) == 0  # everything done already: only the report
    entries = read_log(tmp_path / "runs")
    second = [e for e in entries if e["invocation"] == entries[-1]["invocation"] and e.get("event") == "step"]
    assert [e["step"] for e in second] == ["report"]
    assert {e["out"] for e in entries if e.get("event") == "start"} == {str((tmp_path / "out").resolve())}
    record = json.loads((tmp_path / "out" / "reproduction.json").read_text())
    assert len(record["invocations"]) == 2 and record["invocations"][0]["git"]["commit"]
    assert set(record["wall_s"]["per_method"]["h36m/none"]) == {"train", "evaluate"}
    text = (tmp_path / "out" / "REPRODUCTION.md").read_text()
    assert (
        "stochmotion.drivers.reproduce" in text and "git commit" in text and "cpu_count" in text and "h36m/none" in text
    )
    assert "min from start to end" in text and "steps of parallel jobs overlap" in text
    assert f"{ROOT}/" not in text and f"`{tmp_path / 'runs'}`" in text  # paths below the repository shown relative
    table = (tmp_path / "out" / "table3.md").read_text()
    assert "| Zero-velocity |" in table and "| Deterministic GRU |" in table

    # An interrupted run continues from last.ckpt; one that left no checkpoint starts again.
    steps = []
    repro = reproduce.Reproduction(scales.load("smoke"), tmp_path / "runs", tmp_path / "out")
    repro.step = lambda kind, dataset, method, command, env=None: steps.append((kind, command)) or True
    (run / "metrics.json").unlink()
    assert repro.train("h36m", "none") and steps[-1][0] == "resume" and f"resume={run}" in steps[-1][1]
    empty = reproduce.run_dir(tmp_path / "runs", "h36m", "yan", 0)
    (empty / "csv").mkdir(parents=True)
    assert repro.train("h36m", "yan") and steps[-1][0] == "train" and not empty.exists()
    assert list((tmp_path / "runs" / "h36m").glob("yan-seed0.attempt-*"))


def test_a_run_gone_with_its_machine_but_archived_is_not_trained_again(tmp_path, capsys):
    runs, out = tmp_path / "runs", tmp_path / "out"
    steps = steps_for(scales.load("smoke"))
    archived = out / reproduce.ARCHIVE / reproduce.run_dir(runs, "h36m", "yan", 0).relative_to(runs)
    (archived / steps.evaluation_done).parent.mkdir(parents=True)
    (archived / steps.evaluation_done).write_text("{}")
    baseline = out / reproduce.ARCHIVE / "h36m" / reproduce.baselines()[0]
    baseline.mkdir(parents=True)
    (baseline / steps.baseline_done).write_text("{}")
    (out / reproduce.ARCHIVE / "h36m" / "none-seed0" / "csv").mkdir(parents=True)  # archived, never evaluated
    repro = reproduce.Reproduction(scales.load("smoke"), runs, out, dry_run=True, jobs=2)
    repro.dataset("h36m", ("yan", "none", "mixmatch"))
    printed = capsys.readouterr().out.splitlines()
    trained = [line for line in printed if " train.py " in line]
    assert len(trained) == 2 and not any("conditioning=yan " in line for line in trained)
    assert any(line.startswith(f"= {runs / 'h36m' / 'yan-seed0'}: evaluated and archived already") for line in printed)
    evaluated = [line for line in printed if " evaluate.py baseline=" in line]
    first, *others = (reproduce.baseline_dir(runs, "h36m", name) for name in reproduce.baselines())
    assert len(evaluated) == len(others) and not any(f"hydra.run.dir={first}" in line for line in evaluated)
    # A live folder goes first: it is resumed or evaluated as ever, whatever the archive holds.
    (runs / "h36m" / "yan-seed0").mkdir(parents=True)
    assert repro.archived(runs / "h36m" / "yan-seed0", steps.evaluation_done) is None


def test_the_record_names_paths_as_the_checkout_holding_out_sees_them(tmp_path, monkeypatch):
    other = tmp_path / "other_checkout"  # e.g. the main checkout, written into from a worktree
    (other / "conf").mkdir(parents=True)
    (other / "conf" / "train.yaml").write_text("{}")
    (other / "train.py").write_text("")
    monkeypatch.setattr(reproduce.Reproduction, "dataset", lambda self, dataset, methods: None)
    monkeypatch.setattr(reproduce.Reproduction, "report", lambda self: None)
    runs, out = other / "runs" / "smoke", other / "reports" / "smoke"
    assert reproduce.main(["--scale", "smoke", "--dataset", "h36m", "--runs", str(runs), "--out", str(out)]) == 0
    text = (out / "REPRODUCTION.md").read_text()
    assert "Runs: `runs/smoke`" in text and "--runs runs/smoke --out reports/smoke`" in text
    assert str(other) not in text
    assert shown(other / "x") == str(other / "x")  # outside the driver, relative to the working directory


def test_a_scale_with_settings_trains_each_method_under_each_in_its_own_folder(tmp_path, capsys):
    scale = dataclasses.replace(scales.load("smoke"), settings=("smoke", "cpu_small"))
    reproduction = reproduce.Reproduction(scale, tmp_path / "runs", tmp_path / "out", dry_run=True, jobs=2)
    reproduction.dataset("h36m", ("yan", "mixmatch"))
    printed = capsys.readouterr().out.splitlines()
    trained = [line for line in printed if " train.py " in line]
    assert len(trained) == 4
    for setting in scale.settings:
        for method in ("yan", "mixmatch"):
            directory = reproduce.run_dir(tmp_path / "runs", "h36m", method, 0, setting)
            assert directory.parent.name == setting
            assert any(f"experiment={setting} " in line and f"hydra.run.dir={directory}" in line for line in trained)


def test_with_jobs_the_trained_runs_are_evaluated_side_by_side_on_their_share_of_the_cores(tmp_path, monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    repro = reproduce.Reproduction(scales.load("smoke"), tmp_path / "runs", tmp_path / "out", jobs=2)
    both_running = threading.Barrier(2, timeout=20)  # broken, failing the steps, unless two evaluate at once
    evaluated: list[tuple[str, str | None]] = []

    def step(kind, dataset, method, command, env=None):
        if kind == "evaluate":
            both_running.wait()
            evaluated.append((method, (env or {}).get("OMP_NUM_THREADS")))
        return True

    monkeypatch.setattr(repro, "step", step)
    monkeypatch.setattr(repro, "train", lambda *args, **kwargs: True)
    monkeypatch.setattr(repro, "wants_curves", lambda dataset, method: False)
    repro.dataset("h36m", ("yan", "mixmatch"))
    assert sorted(evaluated) == [("mixmatch", "2"), ("yan", "2")]


def test_one_setting_of_a_scale_trains_and_reports_alone_into_its_own_folder(tmp_path, capsys):
    args = [
        "--scale",
        "cpu_long",
        "--dataset",
        "h36m",
        "--methods",
        "yan,mixmatch",
        "--runs",
        str(tmp_path / "runs"),
        "--out",
        str(tmp_path / "out"),
        "--dry-run",
    ]
    assert reproduce.main([*args, "--settings", "cpu_long_short_tf"]) == 0
    printed = capsys.readouterr().out.splitlines()
    trained = [line for line in printed if " train.py " in line]
    assert len(trained) == 2 and all("experiment=cpu_long_short_tf " in line for line in trained)
    report = next(line for line in printed if "stochmotion.reports " in line)
    assert "--setting cpu_long_short_tf" in report
    assert reproduce.main([*args, "--settings", "cpu_small"]) == 2  # not a setting of cpu_long
    assert "has cpu_long, cpu_long_short_tf" in capsys.readouterr().err
    default_out = reproduce.main(
        [
            "--scale",
            "cpu_long",
            "--dataset",
            "h36m",
            "--methods",
            "yan",
            "--dry-run",
            "--runs",
            str(tmp_path / "runs"),
            "--settings",
            "cpu_long",
        ]
    )
    assert default_out == 0 and f"--out {ROOT / 'reports' / 'cpu_long' / 'cpu_long'}" in capsys.readouterr().out


def test_make_reproduce_cpu_long_trains_both_methods_unless_told_otherwise():
    def dry(*variables: str) -> str:
        return subprocess.run(
            ["make", "-n", "reproduce-cpu-long", *variables], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout

    assert "--methods yan,mixmatch " in dry() and "--out reports/cpu_long " in dry()
    assert "--methods yan,walker " in dry("METHODS=yan,walker")
    assert "--settings cpu_long --out reports/cpu_long/cpu_long" in dry("SETTINGS=cpu_long")


def test_train_only_trains_and_leaves_evaluation_and_report_to_a_later_invocation(tmp_path, capsys):
    args = ["--scale", "smoke", "--dataset", "h36m", "--methods", "yan,none", "--runs", str(tmp_path / "runs")]
    assert reproduce.main([*args, "--out", str(tmp_path / "out"), "--dry-run", "--train-only"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert len([line for line in printed if " train.py " in line]) == 2
    assert not [line for line in printed if "evaluate.py" in line or "stochmotion.reports " in line]
    assert reproduce.main([*args, "--out", str(tmp_path / "out"), "--dry-run"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert [line for line in printed if "evaluate.py run_dir=" in line] and any(
        "stochmotion.reports " in line for line in printed
    )


def test_a_record_names_the_versions_that_made_it(tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    facts = machine()
    assert facts["versions"]["torch"] and facts["versions"]["lightning"] and facts["versions"]["hydra-core"]
    entry = {"invocation": "a", "event": "start", "command": "x", "started": "t", "git": {}, "machine": facts}
    (runs / LOG_FILE).write_text(json.dumps(entry) + "\n")
    json_path, md_path = write_record(runs, tmp_path / "out")
    text = md_path.read_text()
    for package in ("torch", "lightning", "hydra-core", "torchmetrics"):
        assert f"{package} {facts['versions'][package]}" in text
    assert json.loads(json_path.read_text())["invocations"][0]["machine"]["versions"] == facts["versions"]


def test_several_seeds_train_side_by_side_each_in_its_own_folder(tmp_path, capsys):
    args = ["--scale", "smoke", "--dataset", "h36m", "--methods", "yan,none", "--runs", str(tmp_path / "runs")]
    assert reproduce.main([*args, "--seeds", "0,2", "--jobs", "2", "--dry-run", "--out", str(tmp_path / "o")]) == 0
    trained = [line for line in capsys.readouterr().out.splitlines() if " train.py " in line]
    assert len(trained) == 4
    for seed in (0, 2):
        for method in ("yan", "none"):
            directory = reproduce.run_dir(tmp_path / "runs", "h36m", method, seed)
            assert any(f"seed={seed} " in line and f"hydra.run.dir={directory}" in line for line in trained)
    assert (
        reproduce.Reproduction.label("yan", None, 2) == "yan-seed2"
        and reproduce.Reproduction.label("yan", None) == "yan"
    )


def test_the_capacity_point_is_a_setting_trained_only_when_named(tmp_path, capsys):
    args = ["--scale", "cpu_long", "--dataset", "h36m", "--methods", "yan,mixmatch", "--dry-run"]
    args += ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]
    assert reproduce.main(args) == 0
    assert "cpu_long_short_tf_h256" not in capsys.readouterr().out  # not by default
    assert reproduce.main([*args, "--settings", "cpu_long_short_tf_h256"]) == 0
    trained = [line for line in capsys.readouterr().out.splitlines() if " train.py " in line]
    assert len(trained) == 2 and all("experiment=cpu_long_short_tf_h256 " in line for line in trained)
    cfg = compose_train("experiment=cpu_long_short_tf_h256")
    assert cfg.model.hidden_size == 256 and cfg.model.teacher_forcing_epochs == 2 and cfg.trainer.max_steps == 20000


def test_every_protocol_a_scale_may_name_has_its_reproduction_steps(tmp_path):
    assert set(STEPS) == set(scales.PROTOCOLS)
    for name in scales.available():
        scale = scales.load(name)
        steps = steps_for(scale, {"h36m": "/data/h3.6m.zip"})
        assert steps.datasets and steps.baselines(), name
        run = tmp_path / name / "run"
        evaluate = steps.evaluate_command(run, ["eval.k=3"])
        assert any(str(run) in part for part in evaluate), evaluate  # the run it evaluates
        report = steps.report_command(tmp_path / "archive", tmp_path / "runs", tmp_path / "out", [])
        assert str(tmp_path / "archive") in report and str(tmp_path / "out") in report


def test_a_record_keeps_an_earlier_sitting_s_invocations_and_gives_each_run_s_training_speed(tmp_path):
    def sitting(name: str, method: str, iterations: int, wall_s: float) -> Path:
        runs = tmp_path / name
        run = runs / "h36m" / f"{method}-seed0"
        run.mkdir(parents=True)
        (run / "metrics.json").write_text(json.dumps({"global_step": iterations}))
        command = ["python", "train.py", f"conditioning={method}", f"hydra.run.dir={run}"]
        start = {"invocation": name, "event": "start", "command": name, "started": f"2026-01-0{len(name)}T00:00:00"}
        step = {"invocation": name, **step_entry("train", "h36m", method, command, 0, wall_s, 0.0)}
        end = {"invocation": name, "event": "end", "wall_s": wall_s + 1}
        (runs / LOG_FILE).write_text("".join(json.dumps(e) + "\n" for e in (start, step, end)))
        return runs

    out = tmp_path / "out"
    write_record(sitting("one", "yan", 1000, 400.0), out)
    shutil.rmtree(tmp_path / "one")  # the first sitting's runs are gone; its record stays
    json_path, md_path = write_record(sitting("second", "mixmatch", 3000, 600.0), out)
    record = json.loads(json_path.read_text())
    assert [i["invocation"] for i in record["invocations"]] == ["one", "second"]
    assert all(i["finished"] for i in record["invocations"])
    assert [s["method"] for s in record["steps"]] == ["yan", "mixmatch"]
    assert record["training_speed"] == {
        "h36m/yan": {"iterations": 1000, "wall_s": 400.0, "iterations_per_second": 2.5},
        "h36m/mixmatch": {"iterations": 3000, "wall_s": 600.0, "iterations_per_second": 5.0},
    }
    assert "| h36m/yan | 1000 | 6.7 | 2.50 |" in md_path.read_text()
    assert record["wall_s"]["per_method"] == {"h36m/yan": {"train": 400.0}, "h36m/mixmatch": {"train": 600.0}}


def test_the_position_protocol_s_runs_of_each_root_rotation_have_their_own_folders(capsys, tmp_path):
    runs = tmp_path / "runs"
    args = [
        "--scale",
        "position_protocol",
        "--methods",
        "yan",
        "--runs",
        str(runs),
        "--out",
        str(tmp_path),
        "--dry-run",
    ]
    assert reproduce.main(args) == 0
    assert reproduce.main([*args, "--settings", "position_protocol_root_increments"]) == 0
    trained = [line for line in capsys.readouterr().out.splitlines() if " train.py " in line]
    assert trained[0].endswith(
        f"experiment=position_protocol data=h36m_positions conditioning=yan seed=0 "
        f"hydra.run.dir={runs / 'h36m_positions' / 'position_protocol' / 'yan-seed0'}"
    )
    folder = runs / "h36m_positions" / "position_protocol_root_increments" / "yan-seed0"
    assert "experiment=position_protocol_root_increments " in trained[1] and trained[1].endswith(f"={folder}")
    # Its evaluation and report have fixed options: extra ones are refused, not dropped.
    assert reproduce.main([*args, "--eval-arg", "k=10"]) == 2
    assert "--eval-arg: the position_protocol scale's evaluation and report" in capsys.readouterr().err


def test_an_interrupted_evaluation_is_evaluated_again_over_what_it_left(tmp_path):
    steps = steps_for(scales.load("cpu_small"))
    run = tmp_path / "yan-seed0"
    assert not any("overwrite" in word for word in steps.evaluate_command(run, ()))
    (run / "eval" / "quality").mkdir(parents=True)  # a Quality classifier written, no samples yet
    assert "overwrite=true" in steps.evaluate_command(run, ())


def test_a_run_moved_since_keeps_the_iterations_the_earlier_record_read(tmp_path):
    runs, out = tmp_path / "runs", tmp_path / "out"
    run = runs / "h36m_positions" / "yan-seed0"
    run.mkdir(parents=True)
    (run / "metrics.json").write_text(json.dumps({"global_step": 800}))
    command = ["python", "train.py", "conditioning=yan", f"hydra.run.dir={run}"]
    start = {"invocation": "one", "event": "start", "command": "one", "started": "2026-01-01T00:00:00"}
    step = {"invocation": "one", **step_entry("train", "h36m_positions", "yan", command, 0, 400.0, 0.0)}
    (runs / LOG_FILE).write_text("".join(json.dumps(e) + "\n" for e in (start, step)))
    write_record(runs, out)
    shutil.move(run, runs / "h36m_positions" / "elsewhere")  # the log's command no longer finds it
    record = json.loads(write_record(runs, out)[0].read_text())
    assert record["steps"][0]["iterations"] == 800
    assert record["training_speed"]["h36m_positions/yan"]["iterations_per_second"] == 2.0


def test_an_invocation_is_dirty_only_where_code_was_changed(tmp_path):
    runs, out = tmp_path / "runs", tmp_path / "out"
    runs.mkdir()
    starts = [
        {"invocation": name, "event": "start", "command": name, "started": f"2026-01-0{i}T00:00:00", "git": git}
        for i, (name, git) in enumerate(
            (
                ("logs", {"commit": "c1", "dirty": True, "changed_files": ["pp.log", "launched_at"]}),
                ("code", {"commit": "c1", "dirty": True, "changed_files": ["src/stochmotion/model.py", "x.log"]}),
            ),
            start=1,
        )
    ]
    (runs / LOG_FILE).write_text("".join(json.dumps(e) + "\n" for e in starts))
    json_path, md_path = write_record(runs, out)
    assert [i["git"]["dirty"] for i in json.loads(json_path.read_text())["invocations"]] == [False, True]
    text = md_path.read_text()
    assert "`c1` (uncommitted files no run reads: launched_at, pp.log)" in text
    assert "`c1` with uncommitted changes to src/stochmotion/model.py (uncommitted files no run reads: x.log)" in text


def test_a_record_holds_the_invocations_that_reported_into_its_folder_not_those_sharing_runs(tmp_path):
    runs, checkout = tmp_path / "runs", tmp_path / "checkout"
    runs.mkdir()
    (checkout / "conf").mkdir(parents=True)
    (checkout / "train.py").write_text("")
    (checkout / "conf" / "train.yaml").write_text("")
    driver = "python -m stochmotion.drivers.reproduce --scale cpu_long --settings"
    starts = {
        # logged with its out (today), by its command's --out (earlier logs), absolute or relative
        "mine": {"out": "reports/cpu_long/cpu_long_short_tf", "command": f"{driver} cpu_long_short_tf"},
        "mine_earlier": {"command": f"{driver} cpu_long_short_tf --out /elsewhere/reports/cpu_long/cpu_long_short_tf"},
        "capacity": {"command": f"{driver} cpu_long_short_tf_h256 --out reports/cpu_long/cpu_long_short_tf_h256"},
        "default": {"command": f"{driver} cpu_long_short_tf"},  # no --out: reports/cpu_long/cpu_long_short_tf
        "other": {"command": f"{driver} cpu_long"},  # reports/cpu_long/cpu_long
    }
    lines = []
    for i, (name, start) in enumerate(starts.items()):
        lines.append({"invocation": name, "event": "start", "started": f"2026-01-0{i + 1}T00:00:00", **start})
        command = ["python", "train.py", f"hydra.run.dir={runs / name}"]
        lines.append({"invocation": name, **step_entry("train", "h36m", name, command, 0, 60.0, float(i))})
    (runs / LOG_FILE).write_text("".join(json.dumps(e) + "\n" for e in lines))
    out = checkout / "reports" / "cpu_long" / "cpu_long_short_tf"
    record = json.loads(write_record(runs, out)[0].read_text())
    assert [i["invocation"] for i in record["invocations"]] == ["mine", "mine_earlier", "default"]
    assert [s["method"] for s in record["steps"]] == ["mine", "mine_earlier", "default"]
    assert record["wall_s"]["total"] == 180.0
    record = json.loads(write_record(runs, checkout / "reports" / "cpu_long" / "cpu_long")[0].read_text())
    assert [i["invocation"] for i in record["invocations"]] == ["other"]
