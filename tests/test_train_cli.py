"""The training CLI (conf/train.yaml, train.py, stochmotion.training.run): tiny runs on CPU.

Configs are composed with Hydra's compose API and trained for a few batches
on a small synthetic set; one test runs `python train.py` itself. Loggers never
reach the network (WANDB_MODE=disabled).
"""

import csv
import json
import os
from pathlib import Path

import pytest
import torch
from conftest import COMPILED_CHUNK, COMPILED_FRAMES, TINY_TRAIN
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from scripts import run_script

from stochmotion import methods
from stochmotion.model import Backbone
from stochmotion.training.resume import load_run_config
from stochmotion.training.run import train

os.environ["WANDB_MODE"] = "disabled"

ROOT = Path(__file__).resolve().parents[1]
SCHEMES = methods.schemes(conf=ROOT / "conf")  # every conf/conditioning/*.yaml
TINY = TINY_TRAIN


def compose_train(run_dir: Path, *overrides: str, tiny: bool = True):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(
            "train",
            overrides=[
                *(TINY if tiny else ()),
                f"run_dir={run_dir}",
                f"paths.cache_dir={run_dir.parent / 'cache'}",
                *overrides,
            ],
        )


def read_csv(run_dir: Path) -> list[dict]:
    with open(run_dir / "csv" / "metrics.csv") as f:
        return list(csv.DictReader(f))


def schedule_rows(run_dir: Path) -> list[tuple]:
    keys = ("step", "schedule/p_tf", "schedule/kl_weight", "schedule/curriculum_c")
    return [tuple(r[k] for k in keys) for r in read_csv(run_dir) if r["schedule/p_tf"]]


@pytest.fixture(scope="module", params=SCHEMES)
def trained(request, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp(request.param) / "run"
    metrics, objects = train(compose_train(run_dir, f"conditioning={request.param}"))
    return request.param, run_dir, metrics, objects


def test_each_scheme_trains_and_leaves_a_run_directory(trained):
    name, run_dir, metrics, objects = trained
    assert (run_dir / "config.yaml").is_file() and (run_dir / "checkpoints" / "last.ckpt").is_file()
    # best.ckpt only once the scheme is in its final form: Mix-and-Match's 20-step curriculum
    # outlasts these 4 steps, so its run has none and evaluation would take last.ckpt.
    final = objects["model"].conditioning.in_final_form()
    assert final == (name != "mixmatch") and (run_dir / "checkpoints" / "best.ckpt").is_file() == final
    assert (metrics["best_checkpoint"] is None) == (not final)
    assert sorted(p.name for p in (run_dir / "checkpoints" / "periodic").iterdir()) == [
        "step0000002.ckpt",
        "step0000004.ckpt",
    ]
    assert OmegaConf.load(run_dir / "config.yaml").seed == 0
    columns = set(read_csv(run_dir)[0])
    expected = {
        "train/loss_step",
        "train/rot_step",
        "train/skl_step",
        "train/kl_step",
        "train/grad_norm",
        "schedule/kl_weight",
        "schedule/p_tf",
        "val/elbo",
        "val/rot",
        "val/skl",
        "val/kl",
    }
    assert expected <= columns
    assert ("schedule/curriculum_c" in columns) == (name in ("mixmatch", "yan"))
    saved = json.loads((run_dir / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(metrics))
    assert {"val/elbo", "val/rot", "val/skl", "val/kl", "kl_train_final", "best_checkpoint"} <= set(saved)
    if name in ("barsoum", "none"):
        assert saved["kl_train_final"] == 0.0 and saved["val/kl"] == 0.0
        assert all(float(r["train/kl_step"]) == 0.0 for r in read_csv(run_dir) if r["train/kl_step"])
    else:
        assert saved["kl_train_final"] > 0.0


def test_checkpoint_round_trip(trained):
    name, run_dir, _, objects = trained
    model = objects["model"]
    loaded = Backbone.load_from_checkpoint(run_dir / "checkpoints" / "last.ckpt")
    state, state_loaded = model.state_dict(), loaded.state_dict()
    assert state.keys() == state_loaded.keys()
    assert all(torch.equal(state[k], state_loaded[k]) for k in state)
    # The rotations constant in the training data travel with the checkpoint (SPEC 3.1).
    assert loaded.network.constants == objects["datamodule"].constants and loaded.network.constants.joints
    assert torch.equal(loaded.network.held_joints, objects["datamodule"].constants.joint_mask())
    observed = next(iter(objects["datamodule"].val_dataloader()))["observed"][:2]
    model.eval()
    torch.manual_seed(1)
    expected = model.sample(observed, k=3)
    torch.manual_seed(1)
    assert torch.equal(loaded.sample(observed, k=3).quaternions, expected.quaternions)


def test_resume_restores_every_schedule_and_continues_in_place(tmp_path):
    straight, _ = train(compose_train(tmp_path / "straight", "conditioning=mixmatch"))
    # An interrupted run: the same config, stopped after its first epoch.
    interrupted = tmp_path / "interrupted"
    train(compose_train(interrupted, "conditioning=mixmatch", "trainer.max_epochs=1"))
    config = OmegaConf.load(interrupted / "config.yaml")
    config.trainer.max_epochs = 2
    OmegaConf.save(config, interrupted / "config.yaml")

    resumed, objects = train(OmegaConf.create({"resume": str(interrupted)}))
    assert objects["cfg"].run_dir == str(interrupted.resolve())
    assert resumed["global_step"] == straight["global_step"] == 4
    for key in ("val/elbo", "kl_train_final"):  # same weights, RNG and schedules
        assert resumed[key] == pytest.approx(straight[key], rel=1e-5)
    assert schedule_rows(interrupted) == schedule_rows(tmp_path / "straight")  # the log is appended to
    assert load_run_config(interrupted, ["trainer.max_epochs=5"]).trainer.max_epochs == 5
    with pytest.raises(ValueError, match="config group"):
        load_run_config(interrupted, ["conditioning=yan"])
    with pytest.raises(FileNotFoundError, match="last.ckpt"):
        train(OmegaConf.create({"resume": str(tmp_path)}))


@pytest.mark.compiled(1)
@pytest.mark.usefixtures("one_thread")
def test_the_compiled_path_resumes_and_matches_eager(tmp_path):
    """model.compile=true, interrupted and resumed, ends where the eager run ends.

    Walker et al. at the sizes of tests/model/test_compiled.py (13 frames: four compiled chunks
    of 3 steps and one eager step), whose training graphs are then in the cache.
    """
    options = (
        "conditioning=walker",
        f"data.n_predicted={COMPILED_FRAMES}",
        f"model.decode_chunk={COMPILED_CHUNK}",
        "trainer.max_time=null",
    )
    eager, _ = train(compose_train(tmp_path / "eager", *options, "model.compile=false"))
    interrupted = tmp_path / "compiled"
    train(compose_train(interrupted, *options, "model.compile=true", "trainer.max_epochs=1"))
    config = OmegaConf.load(interrupted / "config.yaml")
    assert config.model.compile is True
    config.trainer.max_epochs = 2
    OmegaConf.save(config, interrupted / "config.yaml")
    resumed, objects = train(OmegaConf.create({"resume": str(interrupted)}))
    assert "decode_steps" in objects["model"].network.__dict__["_compiled"]
    assert resumed["global_step"] == eager["global_step"] == 4
    for key in ("val/elbo", "kl_train_final"):
        assert resumed[key] == pytest.approx(eager[key], rel=1e-4)


def test_bf16_mixed_precision_trains_close_to_fp32_and_is_recorded(tmp_path):
    fp32, _ = train(compose_train(tmp_path / "fp32", "conditioning=mixmatch"))
    bf16, _ = train(compose_train(tmp_path / "bf16", "conditioning=mixmatch", "trainer.precision=bf16-mixed"))
    assert OmegaConf.load(tmp_path / "bf16" / "config.yaml").trainer.precision == "bf16-mixed"
    assert bf16["val/elbo"] != fp32["val/elbo"]  # the forward pass did run in bfloat16
    assert bf16["val/elbo"] == pytest.approx(fp32["val/elbo"], rel=0.03)


def test_mixmatch_uses_its_noise_and_the_deterministic_model_cannot(tmp_path):
    """After 300 steps, h_z differs across samples of one condition for M&M and not for `none`."""
    spreads = {}
    for name in ("mixmatch", "none"):
        cfg = compose_train(
            tmp_path / name,
            f"conditioning={name}",
            "trainer.max_epochs=-1",
            "trainer.max_steps=300",
            "data.windows_per_epoch=800",
            "trainer.check_val_every_n_epoch=10",
            "trainer.log_every_n_steps=50",
            "callbacks.periodic_checkpoint.every_n_train_steps=1000",
            "model.kl_annealing.midpoint=100",
            "model.kl_annealing.steepness=0.05",
            "model.curriculum.end_step=100",
            "trainer.max_time=null",  # 300 steps, not smoke's 90 s (a loaded machine may need longer)
        )
        metrics, objects = train(cfg)
        assert metrics["global_step"] == 300
        model = objects["model"].eval()
        observed = next(iter(objects["datamodule"].val_dataloader()))["observed"][:4]
        h_z = model.initial_states(observed, k=10)  # (4, 10, L)
        spreads[name] = torch.cdist(h_z, h_z).mean().item()
    assert spreads["none"] == 0.0
    assert spreads["mixmatch"] > 0.05


def test_configs_for_experiments_loggers_trainers_and_launchers(tmp_path):
    paper = compose_train(tmp_path, "experiment=paper_h36m", tiny=False)
    assert (paper.model.hidden_size, paper.data.batch_size, paper.model.lr) == (1024, 64, 1e-3)
    assert (paper.trainer.max_steps, paper.data.n_observed, paper.data.n_predicted) == (
        100_000,
        16,
        60,
    )
    assert paper.trainer.gradient_clip_val > 0 and paper.data.dataset == "h36m"
    assert compose_train(tmp_path, "experiment=paper_cmu", tiny=False).data.dataset == "cmu"
    small = compose_train(tmp_path, "experiment=cpu_small", tiny=False)
    assert small.data.dataset == "h36m" and small.trainer.max_time is None  # every run trains its 1500 steps
    # cpu_long: the paper configuration's schedules scaled by the ratio of iterations.
    ratio = lambda cfg: cfg.trainer.max_steps / paper.trainer.max_steps  # noqa: E731
    steps_per_epoch = lambda cfg: cfg.data.windows_per_epoch // cfg.data.batch_size  # noqa: E731
    long = compose_train(tmp_path, "experiment=cpu_long", tiny=False)
    assert long.trainer.max_steps >= 20_000 and long.data.dataset == "h36m" and long.trainer.max_time is None
    assert long.model.kl_annealing.midpoint == paper.model.kl_annealing.midpoint * ratio(long)
    assert long.model.kl_annealing.steepness == pytest.approx(paper.model.kl_annealing.steepness / ratio(long))
    assert long.model.curriculum.end_step == paper.model.curriculum.end_step * ratio(long)
    tf_end = lambda cfg: cfg.model.teacher_forcing_epochs * steps_per_epoch(cfg) / cfg.trainer.max_steps  # noqa: E731
    assert tf_end(long) == tf_end(paper) == 0.2
    short = compose_train(tmp_path, "experiment=cpu_long_short_tf", tiny=False)
    assert short.model.teacher_forcing_epochs == small.model.teacher_forcing_epochs == 2
    assert OmegaConf.masked_copy(short, ["data", "trainer"]) == OmegaConf.masked_copy(long, ["data", "trainer"])
    assert short.model.curriculum == long.model.curriculum and short.model.kl_annealing == long.model.kl_annealing
    assert compose_train(tmp_path, "trainer=ddp").trainer.strategy == "ddp"
    assert compose_train(tmp_path, "trainer=gpu").trainer.accelerator == "gpu"
    from hydra.utils import instantiate

    for logger, kind in (("wandb", "WandbLogger"), ("tensorboard", "TensorBoardLogger")):
        loggers = compose_train(tmp_path, f"logger={logger}").logger
        assert set(loggers) == {"csv", logger}
        assert type(instantiate(loggers[logger])).__name__ == kind
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for launcher, target in (("local_parallel", "JoblibLauncher"), ("slurm", "SlurmLauncher")):
            cfg = compose("train", overrides=[f"hydra/launcher={launcher}"], return_hydra_config=True)
            assert cfg.hydra.launcher._target_.endswith(target)


def test_train_py_runs_and_resumes_from_the_command_line(tmp_path):
    run_dir = tmp_path / "cli"
    command = [str(ROOT / "train.py")]
    env = {**os.environ, "WANDB_MODE": "disabled"}
    first = run_script(
        [*command, *TINY, "trainer.max_epochs=1", "conditioning=walker", f"hydra.run.dir={run_dir}"],
        cwd=tmp_path,
        env=env,
        timeout=120,
    )
    assert first.returncode == 0, first.stderr[-3000:]
    assert json.loads((run_dir / "metrics.json").read_text())["global_step"] == 2
    assert load_run_config(run_dir).conditioning._target_.endswith("PoseConditionedNoise")
    second = run_script([*command, f"resume={run_dir}", "trainer.max_epochs=2"], cwd=tmp_path, env=env, timeout=120)
    assert second.returncode == 0, second.stderr[-3000:]
    assert (run_dir / "resumed").is_dir() and not (tmp_path / "runs").exists()
    assert json.loads((run_dir / "metrics.json").read_text())["global_step"] == 4  # extended in place
    assert load_run_config(run_dir).trainer.max_epochs == 2
