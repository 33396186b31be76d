"""A seeded Sobol sample of joint configurations over the joint limits (scipy.stats.qmc)."""

from __future__ import annotations

import numpy as np

from railflex.exceptions import RailflexError
from railflex.robot import Robot

#: Default number of configurations of a workspace sample.
DEFAULT_SAMPLES = 256


def workspace_sample(robot: Robot, samples: int = DEFAULT_SAMPLES, seed: int = 0) -> np.ndarray:
    """``samples`` joint configurations inside the limits, shape (samples, nv) [rad or m].

    The scrambled Sobol sequence of ``railflex map --samples`` (seeded, so reproducible; see
    :class:`railflex.errormap.SobolSampler`), so that a study and a map of the same seed see
    the same configurations.
    """
    from railflex.errormap import JointSpace, SobolSampler

    if isinstance(samples, bool) or int(samples) != samples or samples < 1:
        raise RailflexError(f"a workspace sample needs at least 1 configuration, got {samples!r}")
    return SobolSampler(JointSpace.from_robot(robot), int(samples), seed).chunk(0, int(samples))
