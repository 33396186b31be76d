"""A seeded Sobol sample of joint configurations over the joint limits (scipy.stats.qmc)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import qmc

from railflex.exceptions import RailflexError
from railflex.robot import Robot

#: Default number of configurations of a workspace sample.
DEFAULT_SAMPLES = 256


def workspace_sample(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> np.ndarray:
    """``samples`` joint configurations inside the limits, shape (samples, nv) [rad or m].

    A scrambled Sobol sequence (seeded, so reproducible) scaled to each joint's
    [lower, upper] limits (continuous joints: [-pi, pi]). A power of two keeps the sequence's
    balance; other sizes are accepted.
    """
    if isinstance(samples, bool) or int(samples) != samples or samples < 1:
        raise RailflexError(f"a workspace sample needs at least 1 configuration, got {samples!r}")
    lo, hi = robot.lower_limits, robot.upper_limits
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise RailflexError(f"{robot.name} has a joint without finite limits; cannot sample it")
    sobol = qmc.Sobol(d=robot.nv, scramble=True, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "balance properties" for non powers of 2
        unit = sobol.random(int(samples))
    return lo + unit * (hi - lo)
