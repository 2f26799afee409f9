"""evaluate.py end to end on a small release: output location, refusal to overwrite, bad input."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import small_h36m_files, write_release
from scripts import run_script

from stochmotion import scales

ROOT = Path(__file__).resolve().parents[1]


def evaluate(*overrides: str) -> subprocess.CompletedProcess:
    """evaluate.py without the learned evaluators (tested on their own), for speed."""
    return run_script(["evaluate.py", "inception=false", "quality=false", *overrides], cwd=ROOT)


def test_zero_velocity_metrics_land_in_the_run_dir_and_are_not_overwritten(small_h36m, tmp_path):
    out = tmp_path / "run"
    args = [
        "baseline=zero_velocity",
        "data=h36m",
        f"data.source={small_h36m}",
        f"data.cache_dir={tmp_path / 'c'}",
        f"hydra.run.dir={out}",
    ]
    first = evaluate(*args)
    assert first.returncode == 0, first.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["method"], metrics["dataset"]) == ("zero_velocity", "h36m")
    assert set(metrics["euler_error"]) == {"walking", "eating"}
    assert set(metrics["euler_error"]["walking"]) == {"80", "160", "320", "400", "560", "1000"}
    windows = np.load(out / "samples.npz")["euler_window_id"]
    assert len(windows) == 16 and windows[0].startswith("walking/1/")

    before = (out / "metrics.json").read_bytes()
    again = evaluate(*args)
    assert again.returncode == 1 and "already exists" in again.stderr
    assert (out / "metrics.json").read_bytes() == before
    assert evaluate(*args, "overwrite=true").returncode == 0


def test_bad_release_file_exits_non_zero_naming_file_and_line(tmp_path):
    files = small_h36m_files()
    files["S1/walking_2.txt"] = "0.1," * 98 + "oops\n"
    source = write_release(tmp_path / "src", files, as_zip=True)
    result = evaluate(
        "baseline=zero_velocity",
        "data=h36m",
        f"data.source={source}",
        f"data.cache_dir={tmp_path / 'c'}",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert result.returncode == 1
    assert "S1/walking_2.txt, line 1, column 99: expected a number, found 'oops'" in result.stderr
    assert not (tmp_path / "run" / "metrics.json").exists()
    assert not (tmp_path / "c").exists() or not any(p.name.startswith("h36m-") for p in (tmp_path / "c").iterdir())


@pytest.fixture(scope="module")
def deterministic_run(tmp_path_factory) -> Path:
    """A smoke-scale training run of the deterministic GRU (`conditioning=none`)."""
    run = tmp_path_factory.mktemp("runs") / "none"
    command = [
        "train.py",
        "experiment=smoke",
        "conditioning=none",
        f"hydra.run.dir={run}",
        "trainer.enable_progress_bar=false",
    ]
    result = run_script(command, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    return run


def test_a_deterministic_run_is_evaluated_with_the_same_schema(deterministic_run, tmp_path):
    run = tmp_path / "none"
    shutil.copytree(deterministic_run, run)
    result = evaluate(f"run_dir={run}", "k=4", "n_conditions=6")
    assert result.returncode == 0, result.stderr[-2000:]
    metrics = json.loads((run / "eval" / "metrics.json").read_text())
    assert (metrics["method"], metrics["dataset"]) == ("none", "synthetic")
    assert metrics["diversity"] == 0 and metrics["apd"] == 0
    # No posterior: KL and Tr KL are N/A, not 0 (the training log's 0 is kept under its own key).
    assert metrics["kl_test"] is None and metrics["kl_train"] is None and metrics["kl_train_log_last_epoch"] == 0
    assert metrics["cell_status"] == {"kl_test": "N/A", "kl_train": "N/A"}
    assert metrics["notes"]["kl_test"].startswith("N/A: none has no posterior")
    assert metrics["elbo"] > 0 and metrics["elbo"] == metrics["reconstruction_test"]
    assert metrics["latent_diversity"]["mean"] == 0
    # One model per row: the model at the end of training, with the parameters sampling uses.
    assert metrics["checkpoint_choice"] == "last" and metrics["checkpoint"] == str(run / "checkpoints" / "last.ckpt")
    assert 0 < metrics["parameters_sampling"] < metrics["parameters_total"]  # the future encoder is not used
    samples = np.load(run / "eval" / "samples.npz")
    assert samples["pred_quat"].shape[:2] == (6, 4)
    assert np.array_equal(samples["pred_quat"][:, 0], samples["pred_quat"][:, -1])  # best of K = the prediction


def test_run_dir_that_is_not_a_run_and_a_truncated_checkpoint_are_clear_errors(deterministic_run, tmp_path):
    result = evaluate(f"run_dir={tmp_path}")
    assert result.returncode == 1 and "is not a training run" in result.stderr

    run = tmp_path / "truncated"
    shutil.copytree(deterministic_run, run)
    best = run / "checkpoints" / "best.ckpt"
    best.write_bytes(best.read_bytes()[:1000])
    result = evaluate(f"run_dir={run}", f"checkpoint={best}")
    assert result.returncode == 1 and "best.ckpt: not a readable checkpoint" in result.stderr
    assert not (run / "eval" / "metrics.json").exists()


def test_the_position_protocol_s_data_is_sent_to_its_own_evaluation(tmp_path):
    result = evaluate("baseline=zero_velocity", "data=h36m_positions", f"hydra.run.dir={tmp_path / 'out'}")
    assert result.returncode == 1 and "python -m stochmotion.evaluation.positions --run RUN_DIR" in result.stderr
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_real_motion_gives_the_zero_velocity_schema_with_the_true_futures(small_h36m, tmp_path):
    common = ["data=h36m", f"data.source={small_h36m}", f"data.cache_dir={tmp_path / 'c'}", "k=3", "n_conditions=5"]
    for baseline in ("real_motion", "zero_velocity"):
        assert evaluate(f"baseline={baseline}", *common, f"hydra.run.dir={tmp_path / baseline}").returncode == 0
    real, zero = (json.loads((tmp_path / b / "metrics.json").read_text()) for b in ("real_motion", "zero_velocity"))
    assert set(real) == set(zero) and real["method"] == "real_motion"
    assert real["ade"] == real["fde"] == 0 < zero["ade"]
    samples = np.load(tmp_path / "real_motion" / "samples.npz")
    assert np.array_equal(samples["pred_quat"][:, 0], samples["gt_quat"])
    assert all(errors["80"] < 1e-5 for errors in real["euler_error"].values())


def test_a_run_is_evaluated_with_its_experiments_eval_block_unless_the_command_line_says(deterministic_run, tmp_path):
    run = tmp_path / "none"
    shutil.copytree(deterministic_run, run)
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["eval"] == scales.eval_block("smoke")  # saved by train.py with the rest of the config
    plain = run_script(["evaluate.py", f"run_dir={run}"], cwd=ROOT)  # no options: the run's own
    assert plain.returncode == 0, plain.stderr[-2000:]
    metrics = json.loads((run / "eval" / "metrics.json").read_text())
    assert (metrics["k"], metrics["n_conditions"]) == (4, 6) and metrics["config"]["inception"] is False
    assert metrics["quality"] is None and metrics["inception_score"] is None
    flagged = run_script(["evaluate.py", f"run_dir={run}", "k=3", "overwrite=true"], cwd=ROOT)
    assert flagged.returncode == 0, flagged.stderr[-2000:]
    metrics = json.loads((run / "eval" / "metrics.json").read_text())
    assert (metrics["k"], metrics["n_conditions"]) == (3, 6)  # the command line wins, the rest stays the run's
    # A run saved before there were `eval:` blocks takes an experiment's with scale=.
    (run / "config.yaml").write_text(yaml.safe_dump({k: v for k, v in config.items() if k != "eval"}))
    named = run_script(["evaluate.py", f"run_dir={run}", "scale=smoke", "n_conditions=5", "overwrite=true"], cwd=ROOT)
    assert named.returncode == 0, named.stderr[-2000:]
    metrics = json.loads((run / "eval" / "metrics.json").read_text())
    assert (metrics["k"], metrics["n_conditions"], metrics["quality"]) == (4, 5, None)
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "eval": {"n_condition": 5}}))
    typo = run_script(["evaluate.py", f"run_dir={run}", "overwrite=true"], cwd=ROOT)
    assert typo.returncode == 1 and "['n_condition'] in `eval:` are not options of evaluate.py" in typo.stderr


def test_a_baseline_takes_an_experiments_eval_block_with_scale(small_h36m, tmp_path):
    out = tmp_path / "zero_velocity"
    common = ["data=h36m", f"data.source={small_h36m}", f"data.cache_dir={tmp_path / 'c'}", f"hydra.run.dir={out}"]
    done = run_script(["evaluate.py", "baseline=zero_velocity", *common, "scale=smoke", "n_conditions=5"], cwd=ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert (metrics["k"], metrics["n_conditions"], metrics["inception_score"], metrics["quality"]) == (4, 5, None, None)
    assert np.load(out / "samples.npz")["euler_pred_expmap"].shape[1] == 4  # smoke's euler_k


def test_the_inception_score_records_the_classifier_it_read(small_h36m, tmp_path):
    out = tmp_path / "zero_velocity"
    tiny = ["evaluators.action.epochs=1", "evaluators.action.n_train_windows=64", "evaluators.action.n_val_windows=32"]
    tiny.append("data.val_fraction=0.5")  # validation windows of 76 frames in the small release
    common = ["data=h36m", f"data.source={small_h36m}", f"paths.cache_dir={tmp_path / 'c'}", f"hydra.run.dir={out}"]
    done = run_script(
        ["evaluate.py", "baseline=zero_velocity", *common, *tiny, "quality=false", "k=2", "n_conditions=4"], cwd=ROOT
    )
    assert done.returncode == 0, done.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    used = metrics["inception_classifier"]
    assert metrics["inception_score"]["mean"] >= 1.0 and used["key"] and 0.0 <= used["held_out_accuracy"] <= 1.0
    weights = Path(used["directory"]) / "model.pt"
    assert used["weights_sha256"] == hashlib.sha256(weights.read_bytes()).hexdigest()
