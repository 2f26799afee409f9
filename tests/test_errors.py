"""Which failures train.py and evaluate.py report in one line (stochmotion.errors)."""

import numpy as np
import pytest
import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate

from stochmotion.data.readers import DataFormatError
from stochmotion.errors import raised_here, user_error
from stochmotion.mixmatch import MixAndMatch


def caught(action) -> BaseException:
    with pytest.raises(Exception) as info:
        action()
    return info.value


def test_a_value_error_the_platform_raises_is_a_user_error():
    error = caught(lambda: MixAndMatch(16, 12, alpha=1.5))  # the scheme refuses its option
    assert isinstance(error, ValueError) and raised_here(error)
    assert user_error(error) is error


@pytest.mark.parametrize(
    "action", [lambda: np.zeros(3).reshape(2, 2), lambda: torch.zeros(3).view(2, 2).sum(), lambda: int("three")]
)
def test_a_value_error_from_a_library_keeps_its_traceback(action):
    error = caught(action)
    assert not raised_here(error) and user_error(error) is None


def test_errors_that_hydra_wraps_are_judged_and_reported_by_their_cause():
    ours = caught(
        lambda: instantiate(
            {"_target_": "stochmotion.mixmatch.MixAndMatch", "hidden_size": 16, "pose_size": 12, "alpha": 1.5}
        )
    )
    assert isinstance(ours, InstantiationException)
    assert isinstance(user_error(ours), ValueError) and "\n" not in str(user_error(ours))
    theirs = caught(lambda: instantiate({"_target_": "numpy.zeros", "shape": -1}))
    assert isinstance(theirs, InstantiationException) and user_error(theirs) is None


def test_input_and_run_faults_are_user_errors_whoever_raises_them():
    for error in (DataFormatError("walking_1.txt, line 3: expected 99 numbers"), FileNotFoundError("x.zip")):
        assert user_error(error) is error
    assert user_error(RuntimeError("a defect")) is None and user_error(AssertionError()) is None
