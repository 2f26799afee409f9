"""The shared backbone (SPEC 3.1) on random unit quaternions, every scheme."""

from pathlib import Path
from typing import cast

import pytest
import torch
from omegaconf import OmegaConf

from stochmotion import methods
from stochmotion.geometry import quat_normalize
from stochmotion.network import MotionNetwork

CONF = Path(__file__).resolve().parents[2] / "conf"
SCHEMES = methods.schemes(conf=CONF)  # every conf/conditioning/*.yaml
B, t, T, J, H = 3, 5, 7, 32, 16


def make(name: str) -> MotionNetwork:
    """The scheme as conf/conditioning/<name>.yaml builds it, `report:` block included."""
    torch.manual_seed(0)
    config = cast(dict, OmegaConf.to_container(OmegaConf.load(CONF / "conditioning" / f"{name}.yaml")))
    return MotionNetwork(config, skeleton="h36m", n_predicted=T, hidden_size=H)


def poses(frames: int) -> torch.Tensor:
    return quat_normalize(torch.randn(B, frames, J, 4))


@pytest.mark.parametrize("name", SCHEMES)
def test_sample_shapes_and_unit_quaternions(name):
    model = make(name)
    samples = model.sample(poses(t), k=4)
    assert samples.quaternions.shape == (B, 4, T, J, 4)
    assert samples.positions.shape == (B, 4, T, J, 3)
    assert torch.allclose(samples.quaternions.norm(dim=-1), torch.ones(()), atol=1e-5)
    assert model.initial_states(poses(t), k=4).shape == (B, 4, H)
    assert set(model.noise_weight_norms()) >= {"noise", "condition", "ratio"}


def test_the_samples_forward_kinematics_runs_when_first_read_and_once(monkeypatch):
    model = make("mixmatch")
    calls = []
    original = model.positions
    monkeypatch.setattr(model, "positions", lambda quat: calls.append(quat.shape) or original(quat))
    samples = model.sample(poses(t), k=3)
    assert calls == []  # an evaluation reading only the quaternions pays nothing for positions
    first = samples.positions
    assert samples.positions is first and calls == [(B, 3, T, J, 4)]
    assert torch.allclose(first, model.skeleton.forward_kinematics(samples.quaternions))


def test_sampling_is_vectorised_over_k():
    model = make("mixmatch")
    calls = []
    original = model.decode

    def spy(h_z, *args, **kwargs):
        calls.append(h_z.shape)
        return original(h_z, *args, **kwargs)

    model.decode = spy
    model.sample(poses(t), k=5)
    assert calls == [(B * 5, H)]  # one decoding pass over all B x K sequences


@pytest.mark.parametrize("name", SCHEMES)
def test_training_losses_and_kl(name):
    model = make(name)
    future = poses(T)
    predicted, kl = model(poses(t), future, p_tf=0.5)
    assert predicted.shape == (B, T, J, 4) and kl.shape == (B,)
    terms = model.losses(predicted, future, kl)
    if name in ("barsoum", "none"):
        assert terms["kl"].item() == 0.0
    else:
        assert terms["kl"].item() > 0.0
    (terms["rot"] + terms["skl"] + terms["kl"]).backward()
    for encoder in (model.past_encoder, model.decoder):
        assert all(p.grad is not None for p in encoder.parameters())


def test_losses_are_sign_aware_and_zero_at_the_truth():
    model = make("none")
    future = poses(T)
    terms = model.losses(-future, future, torch.zeros(B))
    assert terms["rot"].item() == pytest.approx(0.0, abs=1e-6)
    assert terms["skl"].item() == pytest.approx(0.0, abs=1e-6)


def test_teacher_forcing_feeds_the_ground_truth():
    model = make("none")  # h_z = h_t: the future reaches the output only through teacher forcing
    observed, future = poses(t), poses(T)
    changed = future.clone()
    changed[:, 3] = quat_normalize(torch.randn(B, J, 4))
    forced, _ = model(observed, future, p_tf=1.0)
    forced_changed, _ = model(observed, changed, p_tf=1.0)
    assert torch.equal(forced[:, :4], forced_changed[:, :4])
    assert not torch.allclose(forced[:, 4], forced_changed[:, 4])
    free, _ = model(observed, future, p_tf=0.0)
    free_changed, _ = model(observed, changed, p_tf=0.0)
    assert torch.equal(free, free_changed)
