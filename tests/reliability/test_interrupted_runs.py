"""Kill and resume (issue point 1) and determinism (point 2), at smoke scale on CPU.

Three runs of one config and seed: two uninterrupted ones, and one killed with
SIGKILL in the middle of an epoch, resumed, killed again in the middle of a
later epoch and resumed again. The resumed run must end with the metrics.json
(and the CSV log and checkpoints) of the uninterrupted one.
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest
import torch
from harness import (
    STEPS_PER_EPOCH,
    compose_train,
    in_process,
    read_json,
    run,
    start,
    tail,
    train_args,
)
from omegaconf import OmegaConf
from scripts import ScriptProcess

from stochmotion.training.callbacks import AtomicCheckpointIO
from stochmotion.training.run import train
from stochmotion.training.rundir import run_status

# Sleeps 50 ms before each batch so that the kills land mid-epoch; it changes no number,
# and every run carries it so that all the configs are the same.
THROTTLE = ("+callbacks.throttle._target_=faults.Throttle", "+callbacks.throttle.seconds=0.05")
# The kills: after these steps have been checkpointed (mid-epoch in epochs 1 and 2 of 0..2).
KILL_AFTER = (STEPS_PER_EPOCH + 3, 2 * STEPS_PER_EPOCH + 2)
# metrics.json fields that legitimately differ between two runs: paths into their own
# run directory. metrics.json holds no timestamp.
PATH_FIELDS = ("best_checkpoint", "last_checkpoint")


def comparable_metrics(run_dir: Path) -> dict:
    metrics = read_json(run_dir / "metrics.json")
    for key in PATH_FIELDS:
        metrics[key] = str(Path(metrics[key]).relative_to(run_dir))
    return metrics


def text_without(path: Path, run_dir: Path) -> str:
    return path.read_text().replace(str(run_dir), "RUN")


def weights(checkpoint: Path) -> dict[str, torch.Tensor]:
    return torch.load(checkpoint, map_location="cpu", weights_only=True)["state_dict"]


def kill_after_step(process: ScriptProcess, log: Path, run_dir: Path, step: int) -> None:
    """SIGKILL `process` as soon as the periodic checkpoint of `step` exists (checked every 10 ms)."""
    marker = run_dir / "checkpoints" / "periodic" / f"step{step:07d}.ckpt"
    deadline = time.monotonic() + 120
    while not marker.exists():
        if process.poll() is not None:
            pytest.fail(f"the run ended (status {process.returncode}) before step {step}: {tail(log)}")
        if time.monotonic() > deadline:
            pytest.fail(f"no checkpoint of step {step} after 120 s: {tail(log)}")
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    assert process.wait() == -signal.SIGKILL


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("interrupted")
    dirs = {name: root / name for name in ("straight", "again", "killed")}
    logs = {name: root / f"{name}.log" for name in (*dirs, "resumed")}
    processes = {
        name: start("train.py", *train_args(path, *THROTTLE), cwd=root, log=logs[name]) for name, path in dirs.items()
    }
    try:
        killed = dirs["killed"]
        kill_after_step(processes["killed"], logs["killed"], killed, KILL_AFTER[0])
        assert run_status(killed)["status"] == "incomplete" and not (killed / "metrics.json").exists()
        # Killed in epoch 1: the last checkpoint is the end of epoch 0, what resume= continues from.
        assert torch.load(killed / "checkpoints" / "last.ckpt", weights_only=True)["global_step"] == STEPS_PER_EPOCH
        assert OmegaConf.load(killed / "config.yaml").seed == 0  # recorded before the first step

        processes["resumed"] = start("train.py", f"resume={killed}", cwd=root, log=logs["resumed"])
        kill_after_step(processes["resumed"], logs["resumed"], killed, KILL_AFTER[1])
        assert torch.load(killed / "checkpoints" / "last.ckpt", weights_only=True)["global_step"] == 2 * STEPS_PER_EPOCH

        final = run("train.py", f"resume={killed}", cwd=root)
        assert final.returncode == 0, tail(final)
        for name in ("straight", "again"):
            assert processes[name].wait(timeout=180) == 0, tail(logs[name])
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.kill()
                process.wait()
    return dirs


def test_a_run_killed_twice_and_resumed_ends_as_an_uninterrupted_one(runs):
    straight, killed = runs["straight"], runs["killed"]
    assert run_status(killed)["status"] == "finished"
    assert comparable_metrics(killed) == comparable_metrics(straight)
    assert read_json(killed / "metrics.json")["global_step"] == 3 * STEPS_PER_EPOCH
    # The log holds every step once, as if nothing had happened (rows of lost steps dropped).
    log = Path("csv") / "metrics.csv"
    assert (killed / log).read_text() == (straight / log).read_text()
    # Every checkpoint the uninterrupted run has, with the same weights, and no -v1 copies.
    periodic = sorted(p.name for p in (straight / "checkpoints" / "periodic").iterdir())
    assert sorted(p.name for p in (killed / "checkpoints" / "periodic").iterdir()) == periodic
    assert len(periodic) == 3 * STEPS_PER_EPOCH
    for name in ["last.ckpt", "best.ckpt"] + [f"periodic/{p}" for p in periodic]:
        a, b = weights(straight / "checkpoints" / name), weights(killed / "checkpoints" / name)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    assert text_without(killed / "config.yaml", killed) == text_without(straight / "config.yaml", straight)


def test_same_seed_and_config_give_identical_metrics_and_the_seed_is_recorded(runs, tmp_path):
    straight, again = runs["straight"], runs["again"]
    assert comparable_metrics(again) == comparable_metrics(straight)
    log = Path("csv") / "metrics.csv"
    assert (again / log).read_text() == (straight / log).read_text()
    for run_dir in runs.values():
        assert OmegaConf.load(run_dir / "config.yaml").seed == 0 and read_json(run_dir / "metrics.json")["seed"] == 0
    # The seed matters: another one gives other numbers (and is recorded).
    with in_process():
        other, _ = train(compose_train(tmp_path / "seed1", "seed=1"))
    assert other["seed"] == 1 and OmegaConf.load(tmp_path / "seed1" / "config.yaml").seed == 1
    assert other["val/elbo"] != read_json(straight / "metrics.json")["val/elbo"]


def test_a_checkpoint_write_cut_short_leaves_the_previous_checkpoint_whole(tmp_path, monkeypatch):
    with in_process():
        # No curriculum, so that a best.ckpt is written in the one epoch.
        _, objects = train(compose_train(tmp_path / "run", "trainer.max_epochs=1", "model.curriculum.end_step=0"))
    writer = objects["trainer"].strategy.checkpoint_io
    assert isinstance(writer, AtomicCheckpointIO)
    last = tmp_path / "run" / "checkpoints" / "last.ckpt"
    before = last.read_bytes()

    def cut_short(obj, stream):  # half a checkpoint, then the process dies
        stream.write(before[: len(before) // 2])
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", cut_short)
    with pytest.raises(KeyboardInterrupt):
        writer.save_checkpoint({"state_dict": {}}, last)
    assert last.read_bytes() == before
    assert sorted(p.name for p in last.parent.iterdir()) == ["best.ckpt", "last.ckpt", "periodic"]
