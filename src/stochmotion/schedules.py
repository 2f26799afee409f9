"""Training schedules of the backbone (SPEC 3.1, 3.2).

Each schedule is a pure function of the trainer's progress counters (epoch or
global step), so resuming from a checkpoint, which restores those counters,
restores every schedule with no extra state.
"""

import math
from dataclasses import dataclass


@dataclass
class TeacherForcing:
    """P_tf: 1 at epoch 0, falling linearly per epoch to 0 at `epochs` (SPEC 3.1)."""

    epochs: int = 10

    def __call__(self, epoch: int) -> float:
        if self.epochs <= 0:
            return 0.0
        return max(0.0, 1.0 - epoch / self.epochs)


@dataclass
class KLAnnealing:
    """lambda: logistic curve from 0 to 1 in the global step (SPEC 3.1).

    lambda(step) = 1 / (1 + exp(-steepness * (step - midpoint))).
    """

    steepness: float = 0.0025
    midpoint: int = 2500

    def __call__(self, step: int) -> float:
        x = -self.steepness * (step - self.midpoint)
        if x > 700:  # exp overflow: the weight is 0 to double precision
            return 0.0
        return 1.0 / (1.0 + math.exp(x))


@dataclass
class Curriculum:
    """Curriculum of variation (SPEC 3.2): the fraction c / n of replaced indices.

    0 until `start_step`, then linear to 1 at `end_step`; with end_step <=
    start_step there is no curriculum (1 from the first step: fully random I).
    """

    start_step: int = 0
    end_step: int = 2000

    def __call__(self, step: int) -> float:
        if self.end_step <= self.start_step:
            return 1.0
        return min(1.0, max(0.0, (step - self.start_step) / (self.end_step - self.start_step)))
