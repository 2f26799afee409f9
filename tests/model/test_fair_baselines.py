"""The baselines as their authors built them (SPEC 3.2): Barsoum's HP-GAN noise, what each scheme's KL
is, the parameters sampling uses, and the capacity block of the ablations."""

from __future__ import annotations

import pytest
import torch

from stochmotion.baselines.barsoum import AdditiveNoise
from stochmotion.baselines.deterministic import Deterministic
from stochmotion.baselines.walker import PoseConditionedNoise
from stochmotion.baselines.yan import Concatenation
from stochmotion.conditioning import CapacityBlock
from stochmotion.mixmatch import MixAndMatch
from stochmotion.network import MotionNetwork


def backbone(target: str, hidden: int = 16, **options) -> MotionNetwork:
    return MotionNetwork({"_target_": target, **options}, skeleton="synthetic", n_predicted=5, hidden_size=hidden)


def test_barsoum_starts_from_hp_gan_s_perturbation_of_about_6e_4_per_unit_at_128_units():
    torch.manual_seed(0)
    scheme = AdditiveNoise(128, 12)
    assert scheme.noise_size == 128 and scheme.noise == "uniform"
    weight = scheme.noise_transform.weight
    assert weight.abs().max() <= 2e-3  # truncated at two standard deviations of 1e-3
    perturbation = scheme.prior(torch.zeros(64, 128), 64)  # h_t = 0: h_z is W z alone
    std = float(perturbation.std())
    assert 6e-4 / 2 <= std <= 6e-4 * 2, std
    # The ablation of earlier versions: N(0, I) of size L through PyTorch's default W, ~900x larger.
    old = AdditiveNoise(128, 12, noise_size=None, noise="normal", init_std=None)
    assert float(old.prior(torch.zeros(64, 128), 64).std()) > 300 * std


def test_barsoum_draws_z_from_u_minus_to_plus_0_1_in_training_and_sampling():
    scheme = AdditiveNoise(8, 12, noise_size=8)
    with torch.no_grad():
        scheme.noise_transform.weight.copy_(torch.eye(8))  # h_z - h_t = z
    h_t = torch.randn(500, 8)
    for h_z in (scheme.posterior(h_t, None).h_z, scheme.prior(h_t, 3)[:, 1]):
        z = h_z - h_t
        assert z.abs().max() <= 0.1 + 1e-6 and z.abs().max() > 0.09
        assert abs(float(z.std()) - 0.1 / 3**0.5) < 0.005  # the std of U(-0.1, 0.1)
    with pytest.raises(ValueError, match="conditioning.noise='gauss'"):
        AdditiveNoise(8, 12, noise="gauss")


def test_barsoum_keeps_w_s_initial_norm_through_a_checkpoint_and_logs_w_over_training(tmp_path):
    model = backbone("stochmotion.baselines.barsoum.AdditiveNoise")
    scheme = model.conditioning
    initial = float(scheme.initial_weight_norm)
    assert initial == pytest.approx(float(scheme.noise_transform.weight.norm()))
    with torch.no_grad():
        scheme.noise_transform.weight.mul_(3.0)
    norms = model.noise_weight_norms()
    assert norms["noise_initial"] == pytest.approx(initial) and norms["noise"] == pytest.approx(3 * initial, rel=1e-5)
    assert set(scheme.diagnostics()) == {"noise_weight_norm"}  # logged at every training step (Backbone.training_step)
    assert isinstance(scheme.diagnostics()["noise_weight_norm"], torch.Tensor)  # no host read in the step
    fresh = AdditiveNoise(16, model.pose_size)
    fresh.load_state_dict(scheme.state_dict())
    assert float(fresh.initial_weight_norm) == pytest.approx(initial)
    old_state = {k: v for k, v in scheme.state_dict().items() if k != "initial_weight_norm"}
    fresh.load_state_dict(old_state)  # a checkpoint from before the buffer: loads, the initial norm unknown
    assert torch.isnan(fresh.initial_weight_norm)


def test_a_barsoum_checkpoint_from_before_the_noise_options_loads_as_it_was_trained():
    options = {"_target_": "stochmotion.baselines.barsoum.AdditiveNoise", "noise_size": None}
    upgraded = AdditiveNoise.upgrade_options(options, {"noise_transform.weight"})
    assert upgraded["noise"] == "normal" and upgraded["noise_size"] is None and upgraded["init_std"] is None
    now = {**options, "noise": "uniform"}
    assert AdditiveNoise.upgrade_options(now, {"initial_weight_norm"}) == now


@pytest.mark.parametrize(
    ("make", "kind"),
    [
        (MixAndMatch, "latent"),
        (Concatenation, "latent"),
        (PoseConditionedNoise, "per_step"),
        (AdditiveNoise, "none"),
        (Deterministic, "none"),
    ],
)
def test_each_scheme_says_what_its_kl_is(make, kind):
    assert make(16, 12).kl_kind == kind


def test_the_parameters_of_sampling_leave_out_the_future_encoder_and_the_posterior_only_modules():
    for target, posterior in (
        ("stochmotion.mixmatch.MixAndMatch", "encoder"),
        ("stochmotion.baselines.walker.PoseConditionedNoise", "step_encoder"),
    ):
        model = backbone(target)
        counts = model.parameter_counts()
        unused = sum(p.numel() for p in model.future_encoder.parameters())
        unused += sum(p.numel() for p in getattr(model.conditioning, posterior).parameters())
        assert counts["total"] == sum(p.numel() for p in model.parameters())
        assert counts["sampling"] == counts["total"] - unused


@pytest.mark.parametrize(
    "target", ["stochmotion.baselines.deterministic.Deterministic", "stochmotion.baselines.barsoum.AdditiveNoise"]
)
def test_the_capacity_block_gives_a_scheme_mix_and_match_s_h_to_h_z_block(target):
    size = 16
    plain, blocked = backbone(target, size), backbone(target, size, capacity_block=True)
    added = blocked.parameter_counts()["sampling"] - plain.parameter_counts()["sampling"]
    assert added == sum(p.numel() for p in CapacityBlock(size).parameters()) == 4 * size * size + 4 * size
    mixmatch = MixAndMatch(size, 12)
    mixmatch_path = sum(p.numel() for m in (mixmatch.resblock, mixmatch.decoder) for p in m.parameters())
    assert added == mixmatch_path  # the same ResBlock2 and VAE decoder as Mix-and-Match's
    h_t = torch.randn(3, size)
    assert not torch.allclose(blocked.conditioning.prior(h_t, 2)[:, 0], h_t)
    assert blocked.conditioning.posterior(h_t, None).h_z.abs().max() <= 1.0  # tanh: a decoder state
