"""One model per Table 1 row (SPEC 5): Tr KL measured on the evaluated checkpoint, which checkpoint that
is, and the KL columns that a scheme makes N/A or not comparable."""

from __future__ import annotations

import json

import pytest
import torch

from stochmotion.evaluation.conditions import build_conditions
from stochmotion.evaluation.predictors import TrainedPredictor, load_run
from stochmotion.evaluation.scoring import EvaluationOptions, evaluate_method, training_kl
from stochmotion.model import Backbone

SCHEMES = {
    "mixmatch": "stochmotion.mixmatch.MixAndMatch",
    "walker": "stochmotion.baselines.walker.PoseConditionedNoise",
    "barsoum": "stochmotion.baselines.barsoum.AdditiveNoise",
}


def model_for(name: str, n_predicted: int = 30) -> Backbone:
    torch.manual_seed(0)
    return Backbone({"_target_": SCHEMES[name]}, skeleton="h36m", n_predicted=n_predicted, hidden_size=16).eval()


def test_tr_kl_is_the_evaluated_model_s_kl_on_seeded_training_windows(release_module):
    model = model_for("mixmatch")
    model.conditioning.set_variation(1.0)
    torch.manual_seed(123)
    before = torch.rand(3)
    torch.manual_seed(123)
    value, note = training_kl(model.network, release_module, n_windows=40, seed=7, batch=16)
    assert torch.equal(torch.rand(3), before)  # the other metrics' draws are untouched
    assert training_kl(model.network, release_module, n_windows=40, seed=7, batch=16)[0] == value  # reproducible
    assert training_kl(model.network, release_module, n_windows=40, seed=8, batch=16)[0] != pytest.approx(value)
    # By hand: the same 40 windows in one batch (one index set per batch, as in training), the
    # posterior's KL without any annealing weight.
    one_batch, _ = training_kl(model.network, release_module, n_windows=40, seed=7, batch=40)
    picks = torch.randint(len(release_module.train_set), (40,), generator=torch.Generator().manual_seed(7))
    items = [release_module.train_set[int(i)] for i in picks]
    torch.manual_seed(7)
    with torch.no_grad():
        _, kl = model(torch.stack([i["observed"] for i in items]), torch.stack([i["future"] for i in items]))
    assert one_batch == pytest.approx(float(kl.double().mean()), rel=1e-6) and one_batch > 0
    assert "40 training windows drawn with seed 7" in note


def evaluate(model: Backbone, module, name: str) -> dict:
    predictor = TrainedPredictor(model.network, name)
    options = EvaluationOptions(k=3, n_conditions=4, stride=15, euler_k=2, inception=False, quality=False)
    extras = {"training_kl": lambda: training_kl(model.network, module, 16, 0), "kl_train_log": 1.5}
    return evaluate_method(predictor, module, options, extras)[0]


def test_walker_s_kl_tr_kl_and_elbo_are_not_comparable_and_keep_their_per_step_values(release_module):
    metrics = evaluate(model_for("walker"), release_module, "walker")
    assert metrics["kl_test"] is None and metrics["kl_train"] is None and metrics["elbo"] is None
    assert metrics["cell_status"] == {key: "not comparable" for key in ("elbo", "kl_test", "kl_train")}
    steps = 30
    assert metrics["kl_test_per_step_sum"] > 0 and metrics["kl_train_per_step_sum"] > 0
    note = metrics["notes"]["kl_test"]
    assert f"a sum over the {steps} decoder steps of per-step latents (of size 32)" in note
    assert f"{metrics['kl_test_per_step_sum'] / steps:.4g} per step" in note
    assert metrics["elbo_per_step_sum"] == pytest.approx(
        metrics["reconstruction_test"] + metrics["kl_test_per_step_sum"]
    )
    assert metrics["kl_train_log_last_epoch"] == 1.5  # the training log's value, under its own key


def test_a_scheme_without_posterior_has_n_a_kl_and_an_elbo_of_its_reconstruction(release_module):
    metrics = evaluate(model_for("barsoum"), release_module, "barsoum")
    assert metrics["cell_status"] == {"kl_test": "N/A", "kl_train": "N/A"}
    assert metrics["kl_test"] is None and metrics["kl_train"] is None
    assert metrics["elbo"] == metrics["reconstruction_test"] > 0
    assert metrics["parameters_sampling"] == model_for("barsoum").network.parameter_counts()["sampling"]
    assert metrics["noise_weight_norms"]["noise_initial"] > 0  # Table 1's note: ||W|| at initialisation


def test_a_single_latent_scheme_has_all_its_kl_columns(release_module):
    model = model_for("mixmatch")
    metrics = evaluate(model, release_module, "mixmatch")
    assert metrics["cell_status"] == {} and metrics["kl_test"] > 0 and metrics["kl_train"] > 0
    assert metrics["elbo"] == pytest.approx(metrics["reconstruction_test"] + metrics["kl_test"])
    conditions = build_conditions(release_module, 4, 15)
    assert len(conditions.pool_obs_quat) > 0


def write_run(run, model: Backbone) -> None:
    """A run directory as train.py leaves it, with both checkpoints (different weights)."""
    import lightning as L

    (run / "checkpoints").mkdir(parents=True)
    config = {"data": {"_target_": "stochmotion.data.datamodule.MotionDataModule", "dataset": "synthetic"}}
    (run / "config.yaml").write_text(json.dumps({**config, "conditioning": {}, "seed": 0, "run_dir": str(run)}))
    trainer = L.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False, max_epochs=0)
    trainer.strategy.connect(model)
    trainer.save_checkpoint(run / "checkpoints" / "last.ckpt")
    with torch.no_grad():
        model.network.pose_head.bias.add_(1.0)
    trainer.save_checkpoint(run / "checkpoints" / "best.ckpt")
    (run / "metrics.json").write_text(json.dumps({"best_checkpoint": "/elsewhere/best.ckpt"}))


def test_the_model_at_the_end_of_training_is_evaluated_unless_best_is_asked_for(tmp_path):
    run = tmp_path / "run"
    write_run(run, Backbone({"_target_": SCHEMES["mixmatch"]}, skeleton="synthetic", hidden_size=8))
    last, *_ = load_run(run, None, None)
    best, *_ = load_run(run, None, None, "best")
    assert last.checkpoint == run / "checkpoints" / "last.ckpt" and best.checkpoint == run / "checkpoints" / "best.ckpt"
    assert torch.equal(best.network.pose_head.bias, last.network.pose_head.bias + 1.0)
    (run / "checkpoints" / "last.ckpt").unlink()
    with pytest.raises(ValueError, match="has no last checkpoint .* checkpoint_choice=best evaluates the other one"):
        load_run(run, None, None)
    with pytest.raises(ValueError, match="checkpoint_choice='worst'"):
        load_run(run, None, None, "worst")
