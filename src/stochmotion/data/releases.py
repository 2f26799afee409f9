"""The two real releases: file layouts, actions and splits (SPEC 2.1, 2.2).

A `ReleaseLayout` knows which files a complete release holds, how to find
them inside an archive or folder whatever the prefix above them, and which
split each belongs to. Sequence keys are the release's own relative paths
without the extension, e.g. ``S5/walking_1`` or ``test/walking/walking_1``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

H36M_ACTIONS = (
    "walking",
    "eating",
    "smoking",
    "discussion",
    "directions",
    "greeting",
    "phoning",
    "posing",
    "purchases",
    "sitting",
    "sittingdown",
    "takingphoto",
    "waiting",
    "walkingdog",
    "walkingtogether",
)
H36M_TRAIN_SUBJECTS = (1, 6, 7, 8, 9, 11)
H36M_TEST_SUBJECTS = (5,)

CMU_ACTIONS = (
    "basketball",
    "basketball_signal",
    "directing_traffic",
    "jumping",
    "running",
    "soccer",
    "walking",
    "washwindow",
)
CMU_TRAIN_FILES = (1, 2, 3, 4, 5)
CMU_TEST_FILES = (1,)


@dataclass(frozen=True)
class SequenceInfo:
    """One release file's identity. `subject` is "S5" on Human3.6M and "" on CMU."""

    key: str
    split: str  # "train" | "test"
    subject: str
    action: str
    subaction: int


def _h36m_info(subject: str, action: str, subaction: str) -> SequenceInfo | None:
    number = int(subject)
    if action not in H36M_ACTIONS:
        return None
    if number in H36M_TRAIN_SUBJECTS:
        split = "train"
    elif number in H36M_TEST_SUBJECTS:
        split = "test"
    else:
        return None
    return SequenceInfo(f"S{number}/{action}_{int(subaction)}", split, f"S{number}", action, int(subaction))


def _cmu_info(split: str, action: str, number: str) -> SequenceInfo | None:
    if action not in CMU_ACTIONS:
        return None
    return SequenceInfo(f"{split}/{action}/{action}_{int(number)}", split, "", action, int(number))


def _expected(info: SequenceInfo | None) -> SequenceInfo:
    """An entry of a layout's `expected` files: built from its own constants, never None."""
    assert info is not None
    return info


@dataclass(frozen=True)
class ReleaseLayout:
    name: str
    n_columns: int
    expected_layout: str  # for error messages
    pattern: re.Pattern
    parse: Callable[..., SequenceInfo | None]  # the pattern's groups -> identity
    expected: tuple[SequenceInfo, ...]  # every file of a complete release
    actions: tuple[str, ...]

    def identify(self, member: str) -> SequenceInfo | None:
        """The sequence a member path holds, or None when it is not a release file."""
        match = self.pattern.search(member)
        return None if match is None else self.parse(*match.groups())


H36M = ReleaseLayout(
    name="h36m",
    n_columns=99,
    expected_layout="S{subject}/{action}_{subaction}.txt (e.g. h3.6m/dataset/S1/walking_1.txt)",
    pattern=re.compile(r"(?:^|/)S(\d+)/([a-z]+)_(\d+)\.txt$"),
    parse=_h36m_info,
    expected=tuple(
        _expected(_h36m_info(str(subject), action, str(subaction)))
        for subject in sorted(H36M_TRAIN_SUBJECTS + H36M_TEST_SUBJECTS)
        for action in H36M_ACTIONS
        for subaction in (1, 2)
    ),
    actions=H36M_ACTIONS,
)
CMU = ReleaseLayout(
    name="cmu",
    n_columns=117,
    expected_layout="{train,test}/{action}/{action}_{n}.txt (e.g. cmu_mocap/test/walking/walking_1.txt)",
    pattern=re.compile(r"(?:^|/)(train|test)/([a-z_]+)/\2_(\d+)\.txt$"),
    parse=_cmu_info,
    expected=tuple(
        _expected(_cmu_info(split, action, str(number)))
        for split, numbers in (("train", CMU_TRAIN_FILES), ("test", CMU_TEST_FILES))
        for action in CMU_ACTIONS
        for number in numbers
    ),
    actions=CMU_ACTIONS,
)
RELEASES = {"h36m": H36M, "cmu": CMU}


def release_layout(name: str) -> ReleaseLayout:
    try:
        return RELEASES[name]
    except KeyError:
        raise ValueError(f"unknown release {name!r}; expected one of {sorted(RELEASES)}") from None
