"""The exact fast path (`model.compile`, docs/performance.md) against eager, at small size.

The compiled decoder steps, losses and forward kinematics must give eager's results up to
floating-point reassociation, and take exactly eager's random draws: teacher-forcing coins,
per-step noise and index sets are all drawn outside the compiled graphs. Each test compiles
graphs of 3 decoder steps (the first one about 1.5 minutes on 2 cores from an empty inductor
cache); the later stages (`compiled(1)`, `compiled(2)`: tests/test_train_cli.py,
tests/distributed) train at these sizes and find most of their graphs in the cache.
"""

import pytest
import torch
from conftest import COMPILED_CHUNK, COMPILED_FRAMES

from stochmotion.geometry import quat_normalize
from stochmotion.model import Backbone

B, t, J, H = 16, 4, 32, 16  # the per-process batch and hidden size of the later stages
T = COMPILED_FRAMES  # compiled chunks, then an eager remainder, as in the later stages
assert T > 2 * COMPILED_CHUNK and T % COMPILED_CHUNK
SCHEMES = {
    "mixmatch": "stochmotion.mixmatch.MixAndMatch",
    "walker": "stochmotion.baselines.walker.PoseConditionedNoise",
}


def make(name: str, compiled: bool, chunk: int = COMPILED_CHUNK) -> Backbone:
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
        decode_chunk=chunk,
    )
    torch.nn.init.normal_(model.network.pose_head.weight, std=0.1)  # not the zero residual: samples move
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
        terms = model.network.losses(predicted, batch["future"], kl)
        loss = model.network.reconstruction(terms) + model.kl_annealing(step) * terms["kl"]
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
    torch._dynamo.reset()  # forget the graphs of other models: a second model's graph counts as a recompile
    model.skeleton._offsets_cache.clear()  # as in a fresh process: the eager twin filled the shared skeleton's
    with torch._dynamo.config.patch(error_on_recompile=True):  # one size: every graph compiles once
        compiled_losses, compiled_rng = train(model, data, p_tf=0.5)
    assert "decode_steps" in model.network.__dict__["_compiled"]  # the compiled graphs did run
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


def test_the_chunk_length_changes_no_result():
    """Chunks of 3 or 10 steps, or all 13 at once: the same states pass between them, the same KL adds up.

    The poses are identical; the KL is a sum of per-step terms in another grouping.
    """
    batch = batches(1)[0]
    results = []
    for chunk in (COMPILED_CHUNK, 10, T):
        torch.manual_seed(4)
        predicted, kl = make("walker", compiled=False, chunk=chunk)(batch["observed"], batch["future"], 0.5)
        results.append((predicted, kl))
    for predicted, kl in results[1:]:
        assert torch.equal(predicted, results[0][0])
        torch.testing.assert_close(kl, results[0][1], rtol=1e-6, atol=0)
    with pytest.raises(ValueError, match="model.decode_chunk=0"):
        make("walker", compiled=False, chunk=0)


def test_compile_off_runs_the_plain_methods():
    network = make("mixmatch", compiled=False).network
    assert network.fast("decode_steps") == network.decode_steps
    assert "_compiled" not in network.__dict__
