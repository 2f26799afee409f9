"""A Mix-and-Match checkpoint from before `conditioning.placement` (tests/fixtures/README.md)."""

from pathlib import Path

import numpy as np
import pytest
import torch

from stochmotion.model import Backbone

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
CHECKPOINT = FIXTURES / "mixmatch_rank_placement.ckpt"
# What the code that wrote the checkpoint sampled from it (tests/fixtures/README.md). Compared up to
# float32 rounding: the kernels of another CPU give other last bits, for that code and for today's.
SAMPLES = FIXTURES / "mixmatch_rank_placement_samples.npy"


def test_an_old_checkpoint_loads_with_rank_placement_and_samples_as_before():
    model = Backbone.load(CHECKPOINT).eval()
    assert model.conditioning.placement == "rank"
    generator = torch.Generator().manual_seed(0)
    observed = torch.nn.functional.normalize(torch.randn(3, 16, 32, 4, generator=generator), dim=-1)
    torch.manual_seed(1)
    samples = model.sample(observed, 4, steps=5).quaternions
    assert samples.shape == (3, 4, 5, 32, 4) and samples.dtype == torch.float32
    assert np.allclose(samples.numpy(), np.load(SAMPLES), rtol=0, atol=1e-5)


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
    assert type(model.conditioning).upgrade_options(dict(model.hparams.conditioning), set(state["state_dict"])) == dict(
        model.hparams.conditioning
    )
