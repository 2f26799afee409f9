"""Conditioning schemes (SPEC 3.2) on small random tensors."""

import math

import pytest
import torch

from stochmotion.baselines.barsoum import AdditiveNoise
from stochmotion.baselines.deterministic import Deterministic
from stochmotion.baselines.walker import PoseConditionedNoise
from stochmotion.baselines.yan import Concatenation
from stochmotion.conditioning import resample
from stochmotion.mixmatch import MixAndMatch

L, P, B = 10, 12, 4


def test_resample_places_a_at_indices_and_b_at_complement():
    a, b = torch.arange(10.0), -torch.arange(10.0) - 1
    indices, complement = torch.tensor([1, 4, 7]), torch.tensor([0, 2, 3, 5, 6, 8, 9])
    out = resample(a, b, indices, complement)
    assert torch.equal(out[indices], a[indices]) and torch.equal(out[complement], b[complement])
    short = resample(a, torch.full((7,), 5.0), indices, complement)  # b given as |I'| values
    assert torch.equal(short[complement], torch.full((7,), 5.0))
    rows = resample(
        a.expand(2, 10),
        b.expand(2, 10),
        torch.tensor([[0], [9]]),
        torch.stack([torch.arange(1, 10), torch.arange(9)]),
    )
    assert rows[0, 0] == 0.0 and rows[1, 9] == 9.0 and rows[0, 9] == -10.0


@pytest.mark.parametrize("alpha", [0.5, 0.3, 0.75])
def test_index_count_and_complement(alpha):
    scheme = MixAndMatch(L, P, alpha=alpha)
    scheme.set_variation(1.0)
    indices, complement = scheme.draw_indices()
    n = math.ceil(alpha * L)
    assert indices.shape == (n,) and complement.shape == (L - n,)
    assert sorted(torch.cat([indices, complement]).tolist()) == list(range(L))
    h_z, kl = scheme.posterior(torch.randn(B, L), torch.randn(B, L))
    assert h_z.shape == (B, L) and kl.shape == (B,)


def test_index_set_changes_between_batches_and_is_shared_within_one():
    torch.manual_seed(0)
    scheme = MixAndMatch(64, P)
    scheme.set_variation(1.0)
    seen = set()
    for _ in range(5):
        scheme.posterior(torch.randn(B, 64), torch.randn(B, 64))
        assert scheme.last_indices.shape == (32,)  # one set for the whole mini-batch
        seen.add(tuple(scheme.last_indices.tolist()))
    assert len(seen) == 5


def test_curriculum_fixed_at_zero_partial_in_between_fully_random_at_n():
    torch.manual_seed(0)
    scheme = MixAndMatch(L, P)  # n = 5, I0 = {0..4}
    assert int(scheme.c) == 0
    draws = scheme.draw_indices(n_sets=2000)[0]
    assert (draws == torch.arange(5)).all()  # c = 0: I0 every time

    scheme.set_variation(0.4)  # c = 2: at least n - c members of I0 stay
    draws = scheme.draw_indices(n_sets=2000)[0]
    kept = (draws < 5).sum(-1)
    assert kept.min() >= 3 and (kept < 5).any()

    scheme.set_variation(1.0)  # c = n: every index equally likely, I0 no longer favoured
    draws = scheme.draw_indices(n_sets=4000)[0]
    frequency = torch.bincount(draws.flatten(), minlength=L).float() / 4000
    assert torch.allclose(frequency, torch.full((L,), 0.5), atol=0.04)
    assert len({tuple(d) for d in draws.tolist()}) > 200  # close to all C(10, 5) = 252 sets


def test_each_sample_draws_its_own_index_set():
    torch.manual_seed(0)
    scheme = MixAndMatch(64, P)
    scheme.set_variation(1.0)
    drawn = []
    original = scheme.draw_indices

    def spy(n_sets=None):
        drawn.append(original(n_sets))
        return drawn[-1]

    scheme.draw_indices = spy
    h_z = scheme.prior(torch.randn(B, 64), k=6)
    assert h_z.shape == (B, 6, 64)
    indices = drawn[0][0].view(B, 6, -1)
    assert all(len({tuple(s) for s in indices[b].tolist()}) == 6 for b in range(B))
    only_indices = scheme.prior(torch.randn(1, 64).expand(B, -1), k=6, share_noise=True)
    assert not torch.allclose(only_indices[:, 0], only_indices[:, 1])  # z shared, I differs


def test_gradients_reach_noise_and_past_paths():
    torch.manual_seed(0)
    scheme = MixAndMatch(L, P)
    scheme.set_variation(1.0)
    h_t = torch.randn(B, L, requires_grad=True)
    h_future = torch.randn(B, L, requires_grad=True)
    h_z, kl = scheme.posterior(h_t, h_future)
    (h_z.square().sum() + kl.sum()).backward()
    assert h_t.grad.abs().sum() > 0  # past-encoding path
    assert h_future.grad.abs().sum() > 0  # noise path: h_T -> q(z) -> z -> ResBlock2
    complement = torch.tensor(sorted(set(range(L)) - set(scheme.last_indices.tolist())))
    assert scheme.resblock.hidden.weight.grad[:, complement].abs().sum() > 0  # weights acting on z


def test_yan_keeps_the_first_indices_for_ever():
    scheme = Concatenation(L, P)
    scheme.set_variation(1.0)
    scheme.posterior(torch.randn(B, L), torch.randn(B, L))
    assert scheme.last_indices.tolist() == [0, 1, 2, 3, 4]
    norms = scheme.noise_weight_norms()
    assert norms["noise"] > 0 and norms["condition"] > 0


@pytest.mark.parametrize("scheme", [AdditiveNoise(L, P), Deterministic(L, P)])
def test_no_kl_without_posterior(scheme):
    h_z, kl = scheme.posterior(torch.randn(B, L), torch.randn(B, L))
    assert h_z.shape == (B, L) and torch.equal(kl, torch.zeros(B))
    assert scheme.prior(torch.randn(B, L), 3).shape == (B, 3, L)


def test_barsoum_samples_differ_and_none_samples_coincide():
    h_t = torch.randn(B, L)
    noisy = AdditiveNoise(L, P).prior(h_t, 3)
    assert not torch.allclose(noisy[:, 0], noisy[:, 1])
    same = Deterministic(L, P).prior(h_t, 3)
    assert torch.equal(same[:, 0], same[:, 2]) and torch.equal(same[:, 0], h_t)


def test_walker_per_step_posterior_and_prior():
    scheme = PoseConditionedNoise(L, P, noise_size=6)
    prev, nxt = torch.randn(B, P), torch.randn(B, P)
    z, kl = scheme.step_input(prev, nxt)
    assert z.shape == (B, 6) and kl.shape == (B,) and (kl > 0).all()
    z1, kl1 = scheme.step_input(prev, None)
    z2, _ = scheme.step_input(prev, None)
    assert torch.equal(kl1, torch.zeros(B)) and not torch.allclose(z1, z2)
    h_t = torch.randn(B, L)
    assert torch.equal(scheme.posterior(h_t, torch.randn(B, L)).h_z, h_t)


@pytest.mark.parametrize("make", [MixAndMatch, Concatenation, AdditiveNoise, PoseConditionedNoise, Deterministic])
def test_every_scheme_takes_the_prior_options_of_the_interface(make):
    """share_indices / share_noise are part of `Conditioning.prior`; schemes without index sets ignore them."""
    scheme = make(L, P)
    scheme.set_variation(1.0)
    h_t = torch.randn(B, L)
    for options in ({}, {"share_indices": True}, {"share_noise": True}):
        assert scheme.prior(h_t, 3, **options).shape == (B, 3, L)
    if not scheme.samples_index_sets:
        torch.manual_seed(0)
        plain = scheme.prior(h_t, 3)
        torch.manual_seed(0)
        assert torch.equal(plain, scheme.prior(h_t, 3, share_indices=True, share_noise=True))
