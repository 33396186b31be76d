"""Experiment planning: the D-optimal poses against random ones, the predicted standard errors
against the spread of actual identifications, the box and the exchange's local optimum."""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from scipy.stats import qmc

from railflex.calibration.identify import fit, linear_problem
from railflex.calibration.measurements import Measurements
from railflex.calibration.observation import observation_matrix
from railflex.calibration.parameters import all_parameters, select_parameters
from railflex.calibration.plan import Plan, plan_experiment
from railflex.compliance import ElasticModel, resolve_spec
from railflex.error.analysis import static_deflection
from railflex.exceptions import ParameterError
from railflex.robot import load_robot

LOAD = np.array([50.0, 50.0, -100.0])
NOISE = 10e-6


@cache
def vjm() -> ElasticModel:
    robot = load_robot("rail_arm")
    return ElasticModel(robot, resolve_spec(robot, "vjm"))


@cache
def planned(count: int = 12, seed: int = 0) -> Plan:
    elastic = vjm()
    return plan_experiment(elastic, all_parameters(elastic), LOAD, count, NOISE, 1024, None, seed)


def relative_std(elastic, positions, parameters):
    """noise sqrt(diag((A^T A)^-1)) / nominal x, A stacked from the observation matrix."""
    robot = elastic.robot
    a = np.vstack(
        [
            observation_matrix(elastic, robot.q_from_positions(p), LOAD, parameters)
            for p in positions
        ]
    )
    scale = np.array([p.nominal_x for p in parameters])
    return NOISE * np.sqrt(np.diag(np.linalg.inv(a.T @ a))) / scale


def test_planned_poses_beat_random_poses_by_1_5():
    """Mean over parameters of random std / planned std, against the median of 15 random sets
    of the same count (each also the plan's own random comparison)."""
    plan = planned()
    elastic = vjm()
    robot = elastic.robot
    own = relative_std(elastic, plan.planned.positions, plan.parameters)
    np.testing.assert_allclose(plan.planned.relative_std, own, rtol=1e-9)
    rng = np.random.default_rng(2024)
    ratios = []
    for _ in range(15):
        poses = rng.uniform(robot.lower_limits, robot.upper_limits, (plan.count, robot.nv))
        ratios.append(np.mean(relative_std(elastic, poses, plan.parameters) / own))
    assert np.median(ratios) >= 1.5
    assert plan.std_ratio >= 1.5
    mean_std = np.mean(plan.planned.relative_std)
    assert mean_std < np.mean(plan.random.relative_std)


def test_predicted_std_matches_the_spread_of_identifications():
    """Simulate the planned experiment 200 times (first-order truth = nominal, Gaussian noise
    of the planned sigma) and compare the spread of the identified x with the prediction."""
    plan = planned()
    elastic = vjm()
    robot = elastic.robot
    positions = plan.planned.positions
    d = []
    for pos in positions:
        q = robot.q_from_positions(pos)
        dtheta = static_deflection(elastic, q, LOAD)[0] - static_deflection(elastic, q, 0 * LOAD)[0]
        d.append(elastic.elastic_jacobian(q)[:3] @ dtheta)
    d = np.array(d)
    wrench = np.tile(np.concatenate([LOAD, np.zeros(3)]), (len(d), 1))
    data = Measurements("plan", positions, wrench, d, None, np.full(len(d), NOISE), False)
    # a small noise keeps every fit off the bound x >= 0 (the prediction scales with it)
    small = NOISE * 1e-3
    problem = linear_problem(elastic, data, plan.parameters)
    rng = np.random.default_rng(5)
    x = np.array([fit(problem, d + rng.normal(0, small, d.shape), folds=0).x for _ in range(200)])
    spread = x.std(axis=0, ddof=1) / problem.nominal_x
    np.testing.assert_allclose(spread, plan.planned.relative_std * 1e-3, rtol=0.15)


def test_no_single_exchange_improves_the_plan():
    """The Fedorov exchange's end point: swapping any chosen pose for any Sobol candidate
    (the same scrambled set, drawn here) does not increase det(A^T A)."""
    plan = planned()
    elastic = vjm()
    robot = elastic.robot
    scale = np.array([p.nominal_x for p in plan.parameters])

    def blocks(poses):
        return np.array(
            [
                observation_matrix(elastic, robot.q_from_positions(p), LOAD, plan.parameters)
                * scale
                for p in poses
            ]
        )

    chosen = blocks(plan.planned.positions)
    info = np.einsum("kip,kiq->pq", chosen, chosen)
    best = np.linalg.slogdet(info)[1]
    sobol = qmc.Sobol(d=robot.nv, scramble=True, seed=0).random_base2(10)
    candidates = blocks(qmc.scale(sobol, robot.lower_limits, robot.upper_limits))
    outer = np.einsum("kip,kiq->kpq", candidates, candidates)
    for slot in range(plan.count):
        reduced = info - chosen[slot].T @ chosen[slot]
        trial = np.linalg.slogdet(reduced[None] + outer)[1]
        assert trial.max() <= best + 1e-9


def test_box_and_joint_limits_hold():
    elastic = vjm()
    robot = elastic.robot
    box = np.array([[-0.2, 1.2], [-0.3, 0.6], [0.3, 0.9]])
    plan = plan_experiment(elastic, select_parameters(elastic, "joints"), LOAD, 8, box=box)
    assert plan.candidates < plan.drawn  # the box removed some
    fid = robot.model.getFrameId(robot.tool_frame)
    for poses in (plan.planned.positions, plan.random.positions):
        assert len(poses) == 8
        for p in poses:
            assert np.all(p >= robot.lower_limits) and np.all(p <= robot.upper_limits)
            pin.framesForwardKinematics(robot.model, robot.data, robot.q_from_positions(p))
            point = robot.data.oMf[fid].translation
            assert np.all(point >= box[:, 0]) and np.all(point <= box[:, 1])


def test_seeded_and_reproducible():
    a, b = planned(), plan_experiment(vjm(), all_parameters(vjm()), LOAD, 12, NOISE, 1024)
    np.testing.assert_array_equal(a.planned.positions, b.planned.positions)
    np.testing.assert_array_equal(a.random.positions, b.random.positions)


def test_bad_plans_are_refused():
    elastic = vjm()
    params = all_parameters(elastic)
    with pytest.raises(ParameterError, match="--count = 3 poses give 9 equations"):
        plan_experiment(elastic, params, LOAD, 3)
    with pytest.raises(ParameterError, match="--load is zero"):
        plan_experiment(elastic, params, 0 * LOAD, 10)
    with pytest.raises(ParameterError, match="--noise"):
        plan_experiment(elastic, params, LOAD, 10, noise_m=-1.0)
    with pytest.raises(ParameterError, match="keep the tool inside --box"):
        plan_experiment(elastic, params, LOAD, 10, box=np.array([[5.0, 6], [5, 6], [5, 6]]))
