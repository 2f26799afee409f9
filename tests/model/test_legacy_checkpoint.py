"""A Mix-and-Match checkpoint from before `conditioning.placement` (tests/fixtures/README.md)."""

from pathlib import Path

import pytest
import torch

from stochmotion.model import Backbone, scheme_keys

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
CHECKPOINT = FIXTURES / "mixmatch_rank_placement.ckpt"
# A fingerprint of what the code that wrote the checkpoint sampled from it (tests/fixtures/README.md):
# the samples projected on 8 seeded normal directions, and their mean per (condition, sample).
# Compared up to float32 rounding: another CPU's kernels give other last bits, to that code and today's.
PROJECTIONS = (-66.060051, -47.905348, 71.818671, -21.021786, -45.413107, 37.089753, -58.352382, 40.637161)
MEANS = (
    -0.0295007,
    -0.028728,
    -0.0286935,
    -0.028935,
    -0.0288352,
    -0.0288724,
    -0.028885,
    -0.0288186,
    -0.0370701,
    -0.03707,
    -0.0370626,
    -0.0371376,
)


def fingerprint(samples: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    x = samples.double()
    directions = torch.randn(x.numel(), 8, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    return x.flatten() @ directions, x.mean(dim=(2, 3, 4)).flatten()


def test_an_old_checkpoint_loads_with_rank_placement_and_samples_as_before():
    model = Backbone.load(CHECKPOINT).eval()
    assert model.conditioning.placement == "rank"
    generator = torch.Generator().manual_seed(0)
    observed = torch.nn.functional.normalize(torch.randn(3, 16, 32, 4, generator=generator), dim=-1)
    torch.manual_seed(1)
    samples = model.sample(observed, 4, steps=5).quaternions
    assert samples.shape == (3, 4, 5, 32, 4) and samples.dtype == torch.float32
    projections, means = fingerprint(samples)
    assert torch.allclose(projections, torch.tensor(PROJECTIONS, dtype=torch.float64), rtol=0, atol=1e-3)
    assert torch.allclose(means, torch.tensor(MEANS, dtype=torch.float64), rtol=0, atol=1e-6)


def test_continuing_an_old_checkpoint_under_todays_defaults_is_refused_naming_the_option():
    state = torch.load(CHECKPOINT, map_location="cpu", weights_only=True)
    options = {k: v for k, v in state["hyper_parameters"].items() if k != "conditioning"}
    model = Backbone(conditioning=state["hyper_parameters"]["conditioning"], **options)
    assert model.conditioning.placement == "position"
    with pytest.raises(ValueError, match=r"conditioning\.placement=rank") as error:
        model.on_load_checkpoint(state)
    assert "\n" not in str(error.value)


def test_a_new_checkpoint_needs_no_upgrade(tmp_path):
    model = Backbone({"_target_": "stochmotion.mixmatch.MixAndMatch"}, hidden_size=8, n_predicted=3)
    state = {"state_dict": model.state_dict()}
    model.on_load_checkpoint(state)  # no error
    assert type(model.conditioning).upgrade_options(
        dict(model.hparams.conditioning), scheme_keys(state["state_dict"])
    ) == dict(model.hparams.conditioning)
