"""A committed checkpoint of every scheme samples and reconstructs as the code that wrote it did.

tests/fixtures/schemes holds a tiny checkpoint of each scheme of conf/conditioning (ablations
included) and a fingerprint of what the code of fingerprints.json's commit computed from it
(tests/fixtures/make_scheme_checkpoints.py writes both). A change to the network, its
checkpoint layout or its sampling that alters a scheme's outputs fails here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from stochmotion import methods
from stochmotion.model import Backbone

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "schemes"
SCHEMES = methods.schemes(ablations=True)
N_CONDITIONS, N_OBSERVED, K, STEPS = 3, 10, 4, 5
DIRECTIONS = 8


def project(x: torch.Tensor) -> list[float]:
    """`x` on DIRECTIONS seeded normal directions: a short summary that any change of x moves."""
    x = x.detach().double().flatten()
    directions = torch.randn(x.numel(), DIRECTIONS, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    return (x @ directions).tolist()


def fingerprint(checkpoint: Path) -> dict[str, list[float]]:
    """What a scheme's checkpoint gives: K samples of STEPS frames for N_CONDITIONS seeded pasts
    (after `torch.manual_seed(1)`), and the posterior reconstruction and KL of seeded futures
    (after `torch.manual_seed(2)`), each projected (`project`) and averaged per sequence."""
    model = Backbone.load(checkpoint).eval()
    generator = torch.Generator().manual_seed(0)
    shape = (N_CONDITIONS, N_OBSERVED, model.n_joints, 4)
    observed = torch.nn.functional.normalize(torch.randn(shape, generator=generator), dim=-1)
    future = torch.nn.functional.normalize(torch.randn(N_CONDITIONS, STEPS, *shape[2:], generator=generator), dim=-1)
    with torch.no_grad():
        torch.manual_seed(1)
        samples = model.sample(observed, K, steps=STEPS).quaternions  # (N, K, T, J, 4)
        torch.manual_seed(2)
        predicted, kl = model(observed, future)
    return {
        "samples": project(samples),
        "sample_means": samples.double().mean(dim=(2, 3, 4)).flatten().tolist(),
        "reconstruction": project(predicted),
        "kl": kl.double().tolist(),
    }


@pytest.fixture(scope="module")
def reference() -> dict:
    return json.loads((FIXTURES / "fingerprints.json").read_text())


def test_every_scheme_has_a_committed_checkpoint(reference):
    assert set(reference["schemes"]) == set(SCHEMES), "rerun tests/fixtures/make_scheme_checkpoints.py"
    assert all((FIXTURES / f"{scheme}.ckpt").is_file() for scheme in SCHEMES)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_a_committed_checkpoint_gives_the_samples_it_gave_when_written(scheme, reference):
    today, then = fingerprint(FIXTURES / f"{scheme}.ckpt"), reference["schemes"][scheme]
    assert today.keys() == then.keys()
    # Up to float32 rounding: another CPU's kernels give other last bits (tests/fixtures/README.md).
    for key in ("samples", "reconstruction"):
        assert today[key] == pytest.approx(then[key], abs=1e-3), key
    for key in ("sample_means", "kl"):
        assert today[key] == pytest.approx(then[key], abs=1e-5, rel=1e-5), key
