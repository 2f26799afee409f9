"""The Quality metric's windows (SPEC 5): real class and conditions share no frame; whole sequences are held out."""

from __future__ import annotations

from collections import Counter

import pytest

from stochmotion.evaluators.windows import quality_split

LENGTHS = {"a/1": 1000, "b/1": 400, "c/1": 160, "d/1": 90, "e/1": 80, "f/1": 50}
T_OBS, T_FUT = 16, 60


def frames(window) -> set[tuple[str, int]]:
    """Every frame a window covers: its t observed and T future frames."""
    return {(window.sequence, f) for f in range(window.future_start - T_OBS, window.future_start + T_FUT)}


def test_no_condition_shares_a_frame_with_the_real_class():
    split = quality_split(LENGTHS, T_OBS, T_FUT, n=10_000, stride=3)
    real = set().union(*map(frames, split.real))
    assert split.real and split.generated
    assert not any(frames(w) & real for w in split.generated)
    for window in (*split.real, *split.generated):  # wholly inside its sequence and its block
        lo, hi = window.block
        assert lo <= window.future_start - T_OBS and window.future_start + T_FUT <= min(hi, LENGTHS[window.sequence])


def test_both_classes_draw_the_same_share_of_every_sequence():
    split = quality_split(LENGTHS, T_OBS, T_FUT, n=10_000, stride=1)
    real, generated = Counter(w.sequence for w in split.real), Counter(w.sequence for w in split.generated)
    for sequence in ("a/1", "b/1", "c/1"):  # cut into pairs of equal blocks (the larger class thinned to n)
        assert 0 < real[sequence] and abs(real[sequence] - generated[sequence]) <= 0.05 * real[sequence]
    # d and e hold one block each (too short for two) and are paired, one in each class;
    # f is shorter than a window and holds none
    assert {"d/1", "e/1"} == (set(real) | set(generated)) - {"a/1", "b/1", "c/1"}
    assert len({"d/1", "e/1"} & set(real)) == len({"d/1", "e/1"} & set(generated)) == 1


def test_every_pair_is_one_real_and_one_generated_block_of_as_many_windows():
    for n in (10_000, 37):
        split = quality_split(LENGTHS, T_OBS, T_FUT, n=n)
        blocks: dict[int, set] = {}
        for label, windows in (("real", split.real), ("generated", split.generated)):
            for w in windows:
                blocks.setdefault(w.pair, set()).add((label, w.sequence, w.block))
        for members in blocks.values():
            assert sorted(label for label, *_ in members) == ["generated", "real"]
        # as many real as generated windows in every pair, so any held-out pairs are balanced
        assert Counter(w.pair for w in split.real) == Counter(w.pair for w in split.generated)


def test_a_sequence_is_held_out_whole():
    """A held-out window then has no neighbour, no continuation of its motion, trained on."""
    split = quality_split(LENGTHS, T_OBS, T_FUT, n=10_000)
    group_of: dict[str, set] = {}
    for w in (*split.real, *split.generated):
        group_of.setdefault(w.sequence, set()).add(w.group)
    assert all(len(groups) == 1 for groups in group_of.values())
    assert split.n_groups == 4  # a, b, c, and d with e (one block each)
    groups = split.groups()
    assert len(groups) == 2 * len(split.real) and groups[: len(split.real)].tolist() == [w.group for w in split.real]


def test_n_windows_each_evenly_spread_and_fewer_if_fewer_exist():
    split = quality_split(LENGTHS, T_OBS, T_FUT, n=20)
    assert len(split.real) == len(split.generated) == 20
    assert split.available["real"] > 20 and len(set(split.real)) == 20
    assert {w.sequence for w in split.real} >= {"a/1", "b/1"}  # spread, not the first 20 windows
    small = quality_split({"x": 200}, T_OBS, T_FUT, n=10_000)
    assert len(small.real) == min(small.available.values()) > 0
    with pytest.raises(ValueError, match="no test sequence is long enough"):
        quality_split({"x": 70}, T_OBS, T_FUT, n=5)
    with pytest.raises(ValueError, match="block_frames"):
        quality_split(LENGTHS, T_OBS, T_FUT, n=5, block_frames=50)


def test_synthetic_sequences_are_one_block_each_paired():
    split = quality_split({f"synthetic/test/{i}": T_OBS + T_FUT for i in range(9)}, T_OBS, T_FUT, n=100)
    assert len(split.real) == len(split.generated) == 4 and split.n_groups == 4  # the ninth has no partner
    assert not {w.sequence for w in split.real} & {w.sequence for w in split.generated}
