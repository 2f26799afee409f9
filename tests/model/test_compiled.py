"""The exact fast path (`model.compile`, docs/performance.md) against eager, at small size.

The compiled decoder steps, losses and forward kinematics must give eager's results up to
floating-point reassociation, and take exactly eager's random draws: teacher-forcing coins,
per-step noise and index sets are all drawn outside the compiled graphs. Each test compiles
graphs of a few decoder steps (about a minute on 2 cores with a cold inductor cache); the
later stages (`compiled(1)`, `compiled(2)`: tests/test_train_cli.py, tests/distributed) train
at these sizes and find most of their graphs in the cache.
"""

import pytest
import torch
from conftest import COMPILED_FRAMES

from stochmotion.geometry import quat_normalize
from stochmotion.model import DECODE_CHUNK, Backbone

B, t, J, H = 16, 4, 32, 16  # the per-process batch and hidden size of the later stages
T = COMPILED_FRAMES  # one compiled chunk and an eager remainder, as in the later stages
assert DECODE_CHUNK < T < 2 * DECODE_CHUNK
SCHEMES = {
    "mixmatch": "stochmotion.mixmatch.MixAndMatch",
    "walker": "stochmotion.baselines.walker.PoseConditionedNoise",
}


def make(name: str, compiled: bool) -> Backbone:
    torch.manual_seed(0)
    model = Backbone(
        {"_target_": SCHEMES[name]},
        skeleton="h36m",
        n_predicted=T,
        hidden_size=H,
        teacher_forcing_epochs=2,
        kl_annealing={"steepness": 0.5, "midpoint": 5},
        curriculum={"start_step": 0, "end_step": 10},
        compile=compiled,
    )
    torch.nn.init.normal_(model.pose_head.weight, std=0.1)  # not the zero residual: samples move
    return model


def batches(n: int) -> list[dict]:
    generator = torch.Generator().manual_seed(1)
    windows = quat_normalize(torch.randn(n, B, t + T, J, 4, generator=generator))
    return [{"observed": w[:, :t].contiguous(), "future": w[:, t:].contiguous()} for w in windows]  # as collated


def train(model: Backbone, data: list[dict], p_tf: float) -> tuple[list[float], torch.Tensor]:
    """Plain training steps (the training step's arithmetic); the losses and the RNG state after."""
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    torch.manual_seed(2)
    losses = []
    for step, batch in enumerate(data):
        model.conditioning.set_variation(model.curriculum(step))
        predicted, kl = model(batch["observed"], batch["future"], p_tf)
        terms = model.losses(predicted, batch["future"], kl)
        loss = model.reconstruction(terms) + model.kl_annealing(step) * terms["kl"]
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
        optimizer.step()
        losses.append(loss.item())
    return losses, torch.get_rng_state()


def relative(a, b) -> float:
    a, b = torch.as_tensor(a, dtype=torch.float64), torch.as_tensor(b, dtype=torch.float64)
    return float((a - b).abs().max() / b.abs().max())


@pytest.mark.compiled(0)
@pytest.mark.usefixtures("one_thread")
@pytest.mark.parametrize("name", SCHEMES)
def test_compiled_training_gives_eager_losses_with_the_same_draws(name):
    data = batches(12)
    eager_losses, eager_rng = train(make(name, compiled=False), data, p_tf=0.5)
    model = make(name, compiled=True)
    compiled_losses, compiled_rng = train(model, data, p_tf=0.5)
    assert "decode_steps" in model.__dict__["_compiled"]  # the compiled graphs did run
    assert torch.equal(compiled_rng, eager_rng)  # the same number of draws, in the same order
    assert relative(compiled_losses, eager_losses) < 1e-4
    assert compiled_losses[-1] != compiled_losses[0]  # the model did train


@pytest.mark.compiled(0)
@pytest.mark.usefixtures("one_thread")
def test_compiled_sampling_gives_eager_samples():
    observed = batches(1)[0]["observed"]
    eager, compiled = make("walker", compiled=False), make("walker", compiled=True)
    torch.manual_seed(3)
    expected = eager.sample(observed, k=5)
    torch.manual_seed(3)
    got = compiled.sample(observed, k=5)
    assert relative(got.quaternions, expected.quaternions) < 1e-5
    assert relative(got.positions, expected.positions) < 1e-5
    assert not torch.allclose(got.quaternions[:, 0], got.quaternions[:, 1])  # the K futures differ


def test_compile_off_runs_the_plain_methods():
    model = make("mixmatch", compiled=False)
    assert model.fast("decode_steps") == model.decode_steps
    assert "_compiled" not in model.__dict__
