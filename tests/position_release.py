"""The position protocol's miniature release, built by the tests (tests/data)."""

from __future__ import annotations

import numpy as np
from conftest import H36M_CONSTANT, release_rows

SUBJECTS = (1, 5, 6, 7, 8, 9, 11)
ACTIONS = ("walking", "sittingdown", "directions")


def miniature_files() -> dict[str, np.ndarray]:
    """Three actions of every subject at 50 Hz, with this copy's defects in small:
    S9/walking_2 missing, S11/sittingdown_2 a byte copy of S5's, S11/directions_2 present."""
    files = {}
    for i, subject in enumerate(SUBJECTS):
        for j, action in enumerate(ACTIONS):
            for sub in (1, 2):
                n_frames = 260 + 23 * i + 11 * j + 7 * sub
                files[f"S{subject}/{action}_{sub}.txt"] = release_rows(
                    n_frames, 99, 100 * i + 10 * j + sub, H36M_CONSTANT
                )
    del files["S9/walking_2.txt"]
    files["S11/sittingdown_2.txt"] = files["S5/sittingdown_2.txt"]
    return files
