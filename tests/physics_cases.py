"""Elastic models and configurations shared by the tests of the batched physics."""

from __future__ import annotations

import numpy as np

from railflex.compliance import ElasticModel, auto_spec, preset
from railflex.robot import load_robot


def elastic_models() -> dict[str, ElasticModel]:
    """The rail arm with the physical, paper and physical-with-given-J specs, and ur5 on a rail
    with the automatic spec."""
    arm = load_robot("rail_arm")
    ur5 = load_robot("ur5", rail="x")
    given = preset("paper").given_inertia_kg_m2
    assert given is not None
    return {
        "physical": ElasticModel(arm, preset("physical")),
        "paper": ElasticModel(arm, preset("paper")),
        "physical_given_j": ElasticModel(arm, preset("physical").with_inertia(list(given))),
        "ur5_auto": ElasticModel(ur5, auto_spec(ur5.model, ur5.tool_frame, radius_m=0.03)),
    }


def random_positions(elastic: ElasticModel, n: int, seed: int = 7) -> np.ndarray:
    """``n`` seeded uniform joint positions within the limits (clipped to +-pi), (n, nv)."""
    robot = elastic.robot
    lo = np.maximum(robot.lower_limits, -np.pi)
    hi = np.minimum(robot.upper_limits, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, robot.nv))
