"""Noise placed by position, never by rank (SPEC 3.2), and the rank ablation."""

import pytest
import torch

from stochmotion.baselines.yan import Concatenation
from stochmotion.mixmatch import MixAndMatch

L, P, B = 16, 12, 3


def scheme(cls=MixAndMatch, **options) -> MixAndMatch:
    torch.manual_seed(0)
    made = cls(L, P, **options)
    made.set_variation(1.0)
    return made


def two_index_sets(made: MixAndMatch) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Two different index sets of the scheme's size that share some units of I and of I'."""
    torch.manual_seed(3)
    while True:
        sets = [made.draw_indices(), made.draw_indices()]
        (i1, c1), (i2, c2) = sets
        if not torch.equal(i1, i2) and len(common(i1, i2)) > 1 and len(common(c1, c2)) > 1:
            return sets


def common(a: torch.Tensor, b: torch.Tensor) -> list[int]:
    return sorted(set(a.tolist()) & set(b.tolist()))


def captured_resblock_io(made: MixAndMatch, h_t, z, index_set, fixed_output=None):
    """(v, w): ResBlock2's input and the VAE decoder's input of one decode, optionally with
    ResBlock2's output replaced by `fixed_output` cut to the size it has."""
    seen = {}

    def grab_input(module, args):
        seen["v"] = args[0].detach().clone()

    def replace_output(module, args, output):
        return fixed_output[..., : output.shape[-1]] if fixed_output is not None else output

    def grab_w(module, args):
        seen["w"] = args[0].detach().clone()

    handles = [
        made.resblock.register_forward_pre_hook(grab_input),
        made.resblock.register_forward_hook(replace_output),
        made.decoder.register_forward_pre_hook(grab_w),
    ]
    try:
        made.decode(h_t, z, *index_set)
    finally:
        for handle in handles:
            handle.remove()
    return seen["v"], seen["w"]


def test_every_unit_outside_both_index_sets_receives_the_same_noise_value():
    made = scheme()
    (i1, c1), (i2, c2) = two_index_sets(made)
    h_t, z = torch.randn(B, L), torch.randn(B, made.noise_size)
    v1, _ = captured_resblock_io(made, h_t, z, (i1, c1))
    v2, _ = captured_resblock_io(made, h_t, z, (i2, c2))
    shared = common(c1, c2)
    assert v1[:, shared].abs().sum() > 0  # the noise values compared are not all zero
    assert torch.equal(v1[:, shared], v2[:, shared])
    assert torch.equal(v1[:, shared], made.latent_map(z)[:, shared].detach())  # g(z) at those units


def test_every_unit_in_both_index_sets_receives_the_same_resblock_value():
    made = scheme()
    (i1, c1), (i2, c2) = two_index_sets(made)
    h_t, z = torch.randn(B, L), torch.randn(B, made.noise_size)
    r = torch.randn(B, L)  # ResBlock2's output, the same in both decodes
    _, w1 = captured_resblock_io(made, h_t, z, (i1, c1), fixed_output=r)
    _, w2 = captured_resblock_io(made, h_t, z, (i2, c2), fixed_output=r)
    shared = common(i1, i2)
    assert torch.equal(w1[:, shared], w2[:, shared]) and torch.equal(w1[:, shared], r[:, shared])
    assert torch.equal(w1[:, c1], h_t[:, c1])  # the past everywhere else


def test_yan_keeps_fixed_slots_in_every_batch():
    made = scheme(Concatenation)
    i0, c0 = made.canonical_indices()
    h_t = torch.randn(B, L)
    for _ in range(4):  # every "batch" draws its index set, which stays I0
        index_set = made.draw_indices()
        assert torch.equal(index_set[0], i0)
        z1, z2 = torch.randn(B, made.noise_size), torch.randn(B, made.noise_size)
        v1, _ = captured_resblock_io(made, h_t, z1, index_set)
        v2, _ = captured_resblock_io(made, h_t, z2, index_set)
        changed = (v1 != v2).any(0).nonzero().squeeze(-1)
        assert len(changed) > 0 and set(changed.tolist()) <= set(c0.tolist())  # noise only at I0'
        v3, _ = captured_resblock_io(made, torch.randn(B, L), z1, index_set)
        changed = (v1 != v3).any(0).nonzero().squeeze(-1)
        assert torch.equal(changed, i0)  # the past only at I0


def test_rank_placement_writes_z_into_the_sorted_complement():
    made = scheme(placement="rank")
    assert made.latent_map is None and made.resblock.out.out_features == made.n_sampled
    (i1, c1), _ = two_index_sets(made)
    h_t, z = torch.randn(B, L), torch.randn(B, made.noise_size)
    v, _ = captured_resblock_io(made, h_t, z, (i1, c1))
    assert torch.equal(v[:, c1], z)  # j-th entry of z at the j-th smallest unit of I'
    with pytest.raises(ValueError, match="conditioning.latent_size"):
        MixAndMatch(L, P, placement="rank", latent_size=3)
    with pytest.raises(ValueError, match="conditioning.placement"):
        MixAndMatch(L, P, placement="sorted")


def test_latent_size_is_an_option_and_sampling_uses_it():
    made = scheme(latent_size=5)
    assert made.latent_map[0].in_features == 5
    h_z, kl = made.posterior(torch.randn(B, L), torch.randn(B, L))
    assert h_z.shape == (B, L) and kl.shape == (B,)
    assert made.prior(torch.randn(B, L), 4).shape == (B, 4, L)


def test_noise_weight_norms_act_through_the_latent_map_its_bias_and_its_gate():
    made = scheme()
    before = made.noise_weight_norms()
    with torch.no_grad():
        made.latent_map[0].weight.mul_(2.0)
        made.latent_map[0].bias.mul_(2.0)  # the gate relu(W_g z + b) opens for the same z: the Jacobian doubles
    after = made.noise_weight_norms()
    assert after["noise"] == pytest.approx(2 * before["noise"], rel=1e-6)
    assert after["noise_linear"] == pytest.approx(2 * before["noise_linear"], rel=1e-6)
    assert after["condition"] == before["condition"]
    with torch.no_grad():
        made.latent_map[0].bias.fill_(-1e3)  # g switches every z off: nothing reaches ResBlock2
    switched_off = made.noise_weight_norms()
    assert switched_off["noise"] == 0.0 and switched_off["noise_linear"] == after["noise_linear"]
    with torch.no_grad():
        made.latent_map[0].bias.fill_(1e3)  # every gate open: the norm is the gate-free product's
    assert made.noise_weight_norms()["noise"] == pytest.approx(after["noise_linear"], rel=1e-5)
    with torch.no_grad():
        made.latent_map[0].weight.zero_()
    assert made.noise_weight_norms()["noise"] == 0.0


@pytest.mark.parametrize("cls", [MixAndMatch, Concatenation])
def test_the_gate_fraction_counts_the_units_a_prior_z_opens_among_those_that_carry_it(cls):
    made = scheme(cls)
    g = made.latent_map[0]
    opened = made.gate_open()
    assert 0.0 < opened < 1.0 and made.noise_weight_norms()["gate_open"] == opened
    indices, carriers = made.canonical_indices()
    with torch.no_grad():
        g.bias[carriers] = 1e3  # the units of I0' always open,
        g.bias[indices] = -1e3  # those of I0 always shut
    # Yan's z reaches I0' only; Mix-and-Match's index sets move it across every unit.
    assert made.gate_open() == (1.0 if cls is Concatenation else pytest.approx(len(carriers) / L))
    with torch.no_grad():
        g.bias.fill_(-1e3)
    assert made.gate_open() == 0.0
    assert scheme(cls, placement="rank").gate_open() is None  # no g
