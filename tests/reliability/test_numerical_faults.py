"""Numerical faults (issue point 3): a NaN or inf in the loss or the gradients stops the run
with a message naming the step and the last good checkpoint, which stays byte-identical.

The faults are injected by the test-only callbacks of `faults` (a NaN in one batch, an inf
in one gradient), added to the run's config like any callback. That train.py prints such
an error as one line with status 1 is checked in test_bad_input.py (same code path).
"""

from __future__ import annotations

import pytest
import torch
from harness import STEPS_PER_EPOCH, compose_train, in_process, read_json
from omegaconf import OmegaConf

from stochmotion.training.callbacks import NonFiniteError
from stochmotion.training.run import train
from stochmotion.training.rundir import run_status

# Each fault, the step it strikes at (epoch 1, after last.ckpt of epoch 0 exists) and the
# start of the error it must cause.
FAULTS = {
    "NaNInBatch": (
        STEPS_PER_EPOCH + 3,
        "the training loss is nan and the gradient norm is nan at global step 11 "
        "(epoch 1); training stopped before the optimiser step",
    ),
    "InfGradient": (
        STEPS_PER_EPOCH + 3,
        "the gradient norm is inf at global step 11 (epoch 1); training stopped before the optimiser step",
    ),  # the loss is finite
    "NaNWeightsBeforeValidation": (
        2 * STEPS_PER_EPOCH,
        "val/rot is nan and val/skl is nan and val/kl is nan and "
        "val/elbo is nan and the weights network.past_encoder.weight_ih_l0 are not finite at "
        "global step 16 (epoch 1); training stopped before this validation's checkpoints",
    ),
}


@pytest.mark.parametrize("name", FAULTS)
def test_a_non_finite_loss_gradient_or_weight_stops_the_run_and_spares_the_last_checkpoint(name, tmp_path):
    step, expected = FAULTS[name]
    run_dir, snapshot = tmp_path / "run", tmp_path / "last-before-fault.ckpt"
    overrides = [
        f"+callbacks.fault._target_=faults.{name}",
        f"+callbacks.fault.at_step={step}",
        f"+callbacks.fault.snapshot={snapshot}",
    ]
    with in_process(), pytest.raises(NonFiniteError) as error:
        train(compose_train(run_dir, *overrides))
    message = str(error.value)
    last = run_dir / "checkpoints" / "last.ckpt"
    assert message.startswith(expected) and f"the last good checkpoint is {last}, left untouched" in message
    assert last.read_bytes() == snapshot.read_bytes()  # copied just before the fault
    # Nothing saved from the broken state: the newest checkpoint is the state before the fault.
    steps = sorted(int(p.stem[4:]) for p in (run_dir / "checkpoints" / "periodic").glob("step*.ckpt"))
    assert steps[-1] == step and torch.load(last, weights_only=True)["global_step"] == STEPS_PER_EPOCH
    assert not (run_dir / "metrics.json").exists()
    status = run_status(run_dir)
    assert status["status"] == "failed" and status["error"] == f"NonFiniteError: {message}"
    assert "Traceback" in read_json(run_dir / "failure.json")["traceback"]
    assert OmegaConf.load(run_dir / "config.yaml").seed == 0  # a failed run records its seed too
