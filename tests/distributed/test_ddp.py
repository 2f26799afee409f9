"""Training in 2 CPU processes (gloo), started the three supported ways (docs/training.md).

(a) Lightning's launcher: `train.py trainer=ddp trainer.devices=2`;
(b) `torchrun --nproc_per_node=2 train.py trainer=ddp ...`;
(c) two `train.py` processes with the SLURM_* variables srun gives each task.

Runs are tiny (4 steps per epoch, GRUs of 16) on one thread per process. `probe.Probe`
records what each rank saw; `probe.RankFault` breaks one rank.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from conftest import COMPILED_CHUNK, COMPILED_FRAMES
from hydra import compose, initialize_config_dir
from scripts import run_python

from stochmotion import methods
from stochmotion.data.datamodule import RandomWindowSampler
from stochmotion.training.run import train

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
STEPS_PER_EPOCH = 4
BATCH = 16  # the global batch: 8 windows per rank
TINY = (  # the tests' tiny experiment (conf/experiment/tiny.yaml), 4 steps an epoch, deterministic
    "experiment=tiny",
    f"data.batch_size={BATCH}",
    f"data.windows_per_epoch={BATCH * STEPS_PER_EPOCH}",
    "model.curriculum.end_step=4",
    "trainer.max_time=null",
    "trainer.deterministic=true",
    "distributed.timeout_s=60",
)
DDP = ("trainer=ddp", "trainer.accelerator=cpu", "trainer.devices=2")
ENV = {
    **os.environ,
    "WANDB_MODE": "disabled",
    "OMP_NUM_THREADS": "1",
    "PYTHONPATH": os.pathsep.join(filter(None, [str(HERE), os.environ.get("PYTHONPATH")])),
}
TIMEOUT = 240


def probe(out: Path) -> tuple[str, ...]:
    return ("+callbacks.probe._target_=probe.Probe", f"+callbacks.probe.out={out}")


def fault(rank: int, at_step: int, kind: str) -> tuple[str, ...]:
    return (
        "+callbacks.fault._target_=probe.RankFault",
        f"+callbacks.fault.rank={rank}",
        f"+callbacks.fault.at_step={at_step}",
        f"+callbacks.fault.kind={kind}",
    )


def train_py(*overrides) -> list[str]:
    return [str(ROOT / "train.py"), *map(str, overrides)]


def torchrun(*overrides) -> list[str]:
    return [
        "-m",
        "torch.distributed.run",
        "--nproc_per_node=2",
        "--master_port",
        str(free_port()),
        str(ROOT / "train.py"),
        *map(str, overrides),
    ]


def run(command: list[str], cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    """`python COMMAND...` to completion (tests/scripts.py: forked, or a fresh interpreter for a
    process its environment gives a rank); the ranks a launcher (torchrun, Lightning's) starts are
    fresh interpreters."""
    return run_python(command, cwd=cwd, env=env or ENV, timeout=TIMEOUT)


def free_port() -> int:
    """A free TCP port p on 127.0.0.1 with p + 1 free too (SLURM start-up uses MASTER_PORT + 1)."""
    for _ in range(50):
        with socket.socket() as first:
            first.bind(("127.0.0.1", 0))
            port = first.getsockname()[1]
            with socket.socket() as second:
                try:
                    second.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
        return port
    raise RuntimeError("no pair of free ports")


def slurm_env(rank: int, job_id: str, port: int, **extra: str) -> dict[str, str]:
    """The variables srun gives task `rank` of a two-task step on this node."""
    return {
        **ENV,
        "SLURM_NTASKS": "2",
        "SLURM_NTASKS_PER_NODE": "2",
        "SLURM_PROCID": str(rank),
        "SLURM_LOCALID": str(rank),
        "SLURM_NODEID": "0",
        "SLURM_JOB_ID": job_id,
        "SLURM_JOB_NAME": "train",
        "SLURM_NODELIST": "127.0.0.1",
        "MASTER_PORT": str(port),
        **extra,
    }


def srun_style(overrides, cwd: Path, delay: float = 2.0) -> list[subprocess.CompletedProcess]:
    """Two processes as srun starts two tasks: SLURM_* per task, no launcher; rank 1 starts `delay` s later."""
    port, processes = free_port(), []
    for rank in range(2):
        env = slurm_env(rank, "4242", port, SLURM_STEP_ID="0")
        processes.append(
            subprocess.Popen(
                [sys.executable, *train_py(*overrides)],
                cwd=cwd,
                env=env,
                text=True,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
        )
        time.sleep(delay)
    results = []
    for process in processes:
        stdout, stderr = process.communicate(timeout=TIMEOUT)
        results.append(subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr))
    return results


def metrics(run_dir: Path) -> dict:
    return json.loads((run_dir / "metrics.json").read_text())


def records(out: Path, rank: int) -> list[dict]:
    return [json.loads(line) for line in (out / f"rank{rank}.jsonl").read_text().splitlines()]


def assert_rank_zero_run(run_dir: Path) -> None:
    """A finished 2-epoch run, with one set of rank 0's files and nothing of the other rank's."""
    result = metrics(run_dir)
    assert result["global_step"] == 2 * STEPS_PER_EPOCH  # the global batch: as many steps as one process
    assert Path(result["last_checkpoint"]).is_file() and Path(result["best_checkpoint"]).is_file()
    assert result["val/elbo"] == result["val/elbo"] and result["kl_train_final"] is not None
    names = {p.name for p in run_dir.iterdir()}
    assert {"config.yaml", "metrics.json", "train.log", "checkpoints", "csv", ".hydra"} <= names
    assert not [n for n in names if n.endswith(".log") and n != "train.log"], names  # no per-rank logs
    assert not (run_dir / "failure.json").exists()
    assert sorted(p.name for p in (run_dir / "checkpoints" / "periodic").iterdir()) == [
        f"step{s:07d}.ckpt" for s in (2, 4, 6, 8)
    ]
    rows = (run_dir / "csv" / "metrics.csv").read_text().splitlines()
    assert len(rows) > 1 and len(set(rows)) == len(rows), "every CSV row once"


@pytest.fixture(scope="module")
def torchrun_run(tmp_path_factory):
    """(b): a 2-epoch Mix-and-Match run under torchrun, with the probe."""
    root = tmp_path_factory.mktemp("torchrun")
    result = run(torchrun(*TINY, *DDP, *probe(root / "probe"), f"hydra.run.dir={root / 'run'}"), cwd=root)
    assert result.returncode == 0, result.stderr[-4000:]
    return root


def test_lightning_launcher_trains_on_two_ranks_and_the_run_evaluates_in_one_process(tmp_path):
    run_dir = tmp_path / "run"
    result = run(train_py(*TINY, *DDP, f"hydra.run.dir={run_dir}"), cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-4000:]
    assert_rank_zero_run(run_dir)
    evaluation = run(
        [
            str(ROOT / "evaluate.py"),
            f"run_dir={run_dir}",
            "inception=false",
            "quality=false",
            "k=4",
            "n_conditions=6",
        ],
        cwd=tmp_path,
    )
    assert evaluation.returncode == 0, evaluation.stderr[-3000:]
    assert json.loads((run_dir / "eval" / "metrics.json").read_text())["method"] == "mixmatch"


def test_torchrun_trains_on_two_ranks(torchrun_run):
    assert_rank_zero_run(torchrun_run / "run")


def test_srun_style_tasks_agree_on_one_timestamped_run_directory(tmp_path):
    # No hydra.run.dir: each task's default is a time stamp, and rank 1 starts 2 s after rank 0.
    results = srun_style([*TINY, *DDP], cwd=tmp_path)
    for rank, result in enumerate(results):
        assert result.returncode == 0, f"rank {rank}: {result.stderr[-3000:]}"
    runs = list((tmp_path / "runs").iterdir())
    assert len(runs) == 1, runs
    assert_rank_zero_run(runs[0])


def test_a_run_directory_that_holds_a_run_is_refused_once_by_rank_zero(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text("seed: 1\n")
    results = srun_style([*TINY, *DDP, f"hydra.run.dir={run_dir}"], cwd=tmp_path, delay=0.5)
    assert [r.returncode for r in results] == [1, 1]
    assert "already holds a run" in results[0].stderr and "already holds a run" not in results[1].stderr
    assert sorted(p.name for p in run_dir.iterdir()) == ["config.yaml"]  # nothing written, nothing lost


@pytest.mark.parametrize("launcher", ["lightning", "torchrun"])
@pytest.mark.parametrize("kind", ["raise", "kill"])
def test_a_failing_rank_ends_the_whole_job_quickly(tmp_path, launcher, kind):
    run_dir = tmp_path / "run"
    overrides = (*TINY, *DDP, *fault(1, 2, kind), f"hydra.run.dir={run_dir}")
    start = time.monotonic()
    result = run(train_py(*overrides) if launcher == "lightning" else torchrun(*overrides), cwd=tmp_path)
    assert result.returncode != 0
    assert time.monotonic() - start < 60 + 30  # 60 s after the fault, which comes after start-up (~10-30 s)
    assert not (run_dir / "metrics.json").exists()
    if kind == "raise":
        assert "injected fault on rank 1 at step 2" in result.stderr
        failure = json.loads((run_dir / "failure.json").read_text())
        assert failure["error"] == "RuntimeError: injected fault on rank 1 at step 2"
    else:
        assert "already holds a run" not in result.stderr
        assert not (run_dir / "failure.json").exists() or "SIGKILL" not in (run_dir / "failure.json").read_text()


def test_lightning_launcher_in_a_sweep_and_spawning_strategies_are_refused_in_one_line(tmp_path):
    sweep = run(train_py("-m", *TINY, *DDP, "seed=0,1", f"hydra.sweep.dir={tmp_path / 'sweep'}"), cwd=tmp_path)
    assert sweep.returncode == 1
    assert "error: trainer=ddp in a sweep (-m)" in sweep.stderr and "torchrun" in sweep.stderr
    spawn = run(
        train_py(*TINY, *DDP, "trainer.strategy=ddp_spawn", f"hydra.run.dir={tmp_path / 'spawn'}"), cwd=tmp_path
    )
    assert spawn.returncode == 1
    assert spawn.stderr.strip().splitlines()[-1].startswith("error: trainer.strategy=ddp_spawn is not supported")
    assert "use trainer.strategy=ddp" in spawn.stderr
    assert not (tmp_path / "spawn" / "metrics.json").exists()


# ------------------------------------------------------------------ semantics with 2 ranks


def test_one_index_set_per_step_on_every_rank_while_noise_and_teacher_forcing_draws_differ(torchrun_run):
    steps = [{r["step"]: r for r in records(torchrun_run / "probe", rank) if "step" in r} for rank in (0, 1)]
    assert sorted(steps[0]) == sorted(steps[1]) == list(range(2 * STEPS_PER_EPOCH))
    for step in steps[0]:
        first, second = steps[0][step], steps[1][step]
        assert first["indices"] == second["indices"], f"step {step}: the ranks drew different index sets"
        assert first["rng"] != second["rng"], f"step {step}: the ranks share their noise stream"
        assert first["batch_size"] == second["batch_size"] == BATCH // 2  # data.batch_size is the global batch
    assert len({json.dumps(steps[0][s]["indices"]) for s in steps[0]}) > 1  # a new I every mini-batch


def test_each_rank_takes_disjoint_positions_of_the_seeded_draw_of_each_epoch(torchrun_run):
    epochs = [[r for r in records(torchrun_run / "probe", rank) if "positions" in r] for rank in (0, 1)]
    assert [r["epoch"] for r in epochs[0]] == [r["epoch"] for r in epochs[1]] == [0, 1]
    for first, second in zip(*epochs):
        sampler = RandomWindowSampler(first["n_windows"], BATCH * STEPS_PER_EPOCH, first["seed"])
        sampler.set_epoch(first["epoch"])
        draw = list(sampler)
        assert first["positions"] == draw[0::2] and second["positions"] == draw[1::2]
    assert epochs[0][0]["positions"] != epochs[0][1]["positions"]  # new windows every epoch


def schedule(csv_path: Path) -> list[tuple]:
    lines = csv_path.read_text().splitlines()
    header = lines[0].split(",")
    keys = [header.index(k) for k in ("step", "schedule/p_tf", "schedule/kl_weight", "schedule/curriculum_c")]
    rows = [line.split(",") for line in lines[1:]]
    return [tuple(row[k] for k in keys) for row in rows if row[keys[1]]]


def test_the_schedules_follow_optimizer_steps_as_in_one_process(torchrun_run, tmp_path):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, f"run_dir={tmp_path / 'one'}"])
    train(cfg)
    one, two = (
        schedule(tmp_path / "one" / "csv" / "metrics.csv"),
        schedule(torchrun_run / "run" / "csv" / "metrics.csv"),
    )
    assert len(one) >= 4 and one == two


def test_a_ddp_run_stopped_and_resumed_ends_as_the_uninterrupted_one(torchrun_run, tmp_path):
    run_dir = tmp_path / "run"
    first = run(torchrun(*TINY, *DDP, "trainer.max_epochs=1", f"hydra.run.dir={run_dir}"), cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    assert metrics(run_dir)["global_step"] == STEPS_PER_EPOCH
    second = run(torchrun(f"resume={run_dir}", "trainer.max_epochs=2"), cwd=tmp_path)
    assert second.returncode == 0, second.stderr[-3000:]
    resumed, straight = metrics(run_dir), metrics(torchrun_run / "run")
    assert resumed["global_step"] == straight["global_step"] == 2 * STEPS_PER_EPOCH
    for key in ("val/elbo", "kl_train_final"):
        assert resumed[key] == pytest.approx(straight[key], rel=1e-6), key
    weights = [torch.load(m["last_checkpoint"], weights_only=True)["state_dict"] for m in (resumed, straight)]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[1])
    assert len(list((run_dir / "resumed").iterdir())) == 1  # both ranks agreed on one record of the resumption


# Per rank, the sizes of tests/model/test_compiled.py and tests/test_train_cli.py: Walker et al.,
# 13 frames in chunks of 3, 16 training windows and 8 validation windows (one per synthetic sequence).
COMPILED_SIZES = (
    "conditioning=walker",
    f"data.n_predicted={COMPILED_FRAMES}",
    f"model.decode_chunk={COMPILED_CHUNK}",
    f"data.batch_size={2 * BATCH}",
    f"data.windows_per_epoch={2 * BATCH * STEPS_PER_EPOCH}",
    "data.synthetic.n_val=16",
    "trainer.deterministic=false",  # as in those tests: the inductor cache keys on the deterministic mode
)


@pytest.mark.compiled(2)
def test_the_compiled_path_on_two_ranks_resumes_and_ends_where_eager_ranks_end(tmp_path):
    """model.compile=true under torchrun, stopped after one epoch and resumed, against an eager twin.

    Each rank compiles its own graphs; the earlier stages of the compiled tests left them in
    the inductor cache, so the ranks load them instead of compiling.
    """
    eager_dir, compiled_dir = tmp_path / "eager", tmp_path / "compiled"
    eager = run(torchrun(*TINY, *DDP, *COMPILED_SIZES, f"hydra.run.dir={eager_dir}"), cwd=tmp_path)
    assert eager.returncode == 0, eager.stderr[-3000:]
    first = run(
        torchrun(
            *TINY,
            *DDP,
            *COMPILED_SIZES,
            "model.compile=true",
            "trainer.max_epochs=1",
            *probe(tmp_path / "probe"),
            f"hydra.run.dir={compiled_dir}",
        ),
        cwd=tmp_path,
    )
    assert first.returncode == 0, first.stderr[-3000:]
    second = run(torchrun(f"resume={compiled_dir}", "trainer.max_epochs=2"), cwd=tmp_path)
    assert second.returncode == 0, second.stderr[-3000:]
    for rank in (0, 1):
        steps = [r for r in records(tmp_path / "probe", rank) if "step" in r]
        assert [r["step"] for r in steps] == list(range(2 * STEPS_PER_EPOCH))  # both epochs, on both ranks
        assert all(r["batch_size"] == BATCH and "decode_steps" in r["compiled"] for r in steps), steps
    resumed, straight = metrics(compiled_dir), metrics(eager_dir)
    assert resumed["global_step"] == straight["global_step"] == 2 * STEPS_PER_EPOCH
    for key in ("val/elbo", "kl_train_final"):
        assert resumed[key] == pytest.approx(straight[key], rel=1e-4), key


@pytest.mark.parametrize("rank", [0, 1])
def test_a_task_whose_peer_never_starts_fails_after_the_start_up_timeout(tmp_path, rank):
    env = slurm_env(rank, "4243", free_port())
    result = run(
        train_py(*TINY, *DDP, "distributed.timeout_s=3", f"hydra.run.dir={tmp_path / 'run'}"), cwd=tmp_path, env=env
    )
    assert result.returncode == 1
    expected = "ranks did not start within 3 s" if rank == 0 else "did rank 0 fail to start?"
    assert expected in result.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "run" / "config.yaml").exists()


@pytest.mark.parametrize("launcher", ["basic", "slurm"])
def test_a_ddp_sweep_is_refused_unless_slurm_starts_its_ranks(tmp_path, launcher):
    from stochmotion.training.guard import RunGuard

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        config = compose(
            "train",
            overrides=[*TINY, *DDP, f"hydra/launcher={launcher}", f"hydra.sweep.dir={tmp_path}"],
            return_hydra_config=True,
        )
    if launcher == "slurm":
        RunGuard().on_multirun_start(config)  # every rank is a SLURM task of the job
    else:
        with pytest.raises(SystemExit):
            RunGuard().on_multirun_start(config)


def test_lightning_launcher_on_another_node_needs_the_run_directory_named(tmp_path):
    env = {**ENV, "NODE_RANK": "1", "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(free_port())}
    result = run(train_py(*TINY, *DDP, "trainer.num_nodes=2"), cwd=tmp_path, env=env)
    assert result.returncode == 1 and "NODE_RANK > 0) needs hydra.run.dir=" in result.stderr
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").rglob("config.yaml"))


@pytest.mark.parametrize("scheme", methods.schemes(conf=ROOT / "conf"))
@pytest.mark.parametrize("p_tf", [0.0, 1.0])
def test_every_parameter_takes_part_in_a_training_step_as_ddp_requires(scheme, p_tf):
    """DDP (without find_unused_parameters) fails at the second step if a parameter gets no gradient."""
    from stochmotion.model import Backbone

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*TINY, f"conditioning={scheme}"])
    torch.manual_seed(0)
    model = Backbone(dict(cfg.conditioning), skeleton="h36m", n_predicted=7, hidden_size=16)
    model.conditioning.set_variation(0.5)
    poses = torch.nn.functional.normalize(torch.randn(3, 12, 32, 4), dim=-1)
    predicted, kl = model(poses[:, :5], poses[:, 5:], p_tf=p_tf)
    terms = model.network.losses(predicted, poses[:, 5:], kl)
    (terms["rot"] + terms["skl"] + terms["kl"]).backward()
    unused = [name for name, p in model.named_parameters() if p.requires_grad and p.grad is None]
    assert not unused, f"{scheme}: no gradient for {unused}"
