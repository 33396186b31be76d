"""Deflection compensation (``railflex.error.compensation``) against independent references:
the deflected pose rebuilt from Pinocchio's rnea, frame Jacobian and FK in the test, the rigid
robot's own FK for the target, the closed-form weighted least-norm step, and the first-order
prediction of the residual left by a wrong compliance model with a bound on its second-order
remainder."""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from simulate_measurements import scaled_spec, simulate

from railflex.calibration.calibrated import calibrated_spec
from railflex.calibration.identify import identify
from railflex.calibration.measurements import Measurements
from railflex.calibration.parameters import select_parameters
from railflex.compliance import ElasticModel, resolve_spec
from railflex.error.compensation import compensate, static_error
from railflex.exceptions import ConfigurationError, ParameterError
from railflex.robot import load_robot

WRENCH = np.array([10.0, -20.0, -50.0, 1.0, 2.0, -0.5])  # [N, N m]


@cache
def arm(preset: str = "vjm") -> ElasticModel:
    robot = load_robot("rail_arm")
    return ElasticModel(robot, resolve_spec(robot, preset, "static"))


def targets(elastic: ElasticModel, n: int, seed: int = 1) -> np.ndarray:
    """n configurations inside the limits (10 % margin), shape (n, nv)."""
    robot = elastic.robot
    lo, hi = robot.lower_limits, robot.upper_limits
    u = np.random.default_rng(seed).random((n, robot.nv))
    return lo + (0.1 + 0.8 * u) * (hi - lo)


def reference_pose(elastic: ElasticModel, positions: np.ndarray, wrench: np.ndarray) -> pin.SE3:
    """p(q, dtheta) with dtheta = K^-1 (g_e + J_e^T W), built from Pinocchio calls here: the
    gravity torque from rnea at zero velocity and acceleration, the frame Jacobian, exact FK."""
    model = elastic.model
    data = model.createData()
    q = elastic.robot.q_from_positions(positions)
    q0 = elastic.embed(q)
    zero = np.zeros(model.nv)
    idx, scale = elastic.elastic_index, elastic.coordinate_scale
    gravity = -pin.rnea(model, data, q0, zero, zero)[idx] * scale
    fid = model.getFrameId(elastic.robot.tool_frame)
    jac = pin.computeFrameJacobian(model, data, q0, fid, pin.LOCAL_WORLD_ALIGNED)[:, idx] * scale
    force = gravity + jac[:3].T @ wrench[:3] + jac[3:].T @ wrench[3:]
    pin.framesForwardKinematics(
        model, data, elastic.embed(q, force / elastic.spec.torsional_stiffness)
    )
    return data.oMf[fid].copy()


def rigid_pose(elastic: ElasticModel, positions: np.ndarray) -> pin.SE3:
    """The nominal tool pose from the rigid robot's own model."""
    robot = elastic.robot
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_from_positions(positions))
    return data.oMf[robot.tool_frame_id].copy()


@pytest.mark.parametrize("preset", ["vjm", "physical"])
def test_the_deflected_command_reaches_the_target_on_the_same_model(preset):
    elastic = arm(preset)
    q_t = targets(elastic, 6)
    result = compensate(elastic, q_t, WRENCH)
    assert result.orientation and result.converged.all()
    for command, target in zip(result.commands, q_t, strict=True):
        reached, planned = reference_pose(elastic, command, WRENCH), rigid_pose(elastic, target)
        np.testing.assert_allclose(reached.translation, planned.translation, rtol=0, atol=1e-9)
        rotation = pin.log3(planned.rotation.T @ reached.rotation)
        np.testing.assert_allclose(rotation, 0.0, rtol=0, atol=1e-9)
        before = reference_pose(elastic, target, WRENCH).translation - planned.translation
        assert np.linalg.norm(before) > 1e-6  # there was something to compensate
    before = [
        np.linalg.norm(
            reference_pose(elastic, t, WRENCH).translation - rigid_pose(elastic, t).translation
        )
        for t in q_t
    ]
    np.testing.assert_allclose(result.error_before_m, before, rtol=1e-9)
    assert result.error_after_m.max() <= 1e-12
    assert result.rotation_after_rad.max() <= 1e-12


def test_a_payload_enters_the_compensation():
    base = arm("vjm")
    robot = base.robot
    from railflex.compliance.payload import Payload

    loaded = ElasticModel(robot, base.spec.with_payload(Payload(3.0, (0.0, 0.0, 0.05))))
    q_t = targets(base, 3, seed=4)
    with_payload = compensate(loaded, q_t)
    without = compensate(base, q_t)
    assert with_payload.error_before_m.min() > without.error_before_m.min()
    for command, target in zip(with_payload.commands, q_t, strict=True):
        reached = reference_pose(loaded, command, np.zeros(6)).translation
        np.testing.assert_allclose(reached, rigid_pose(base, target).translation, atol=1e-9)


def test_fewer_than_six_joints_hold_the_position_only():
    robot = load_robot("so100")
    elastic = ElasticModel(robot, resolve_spec(robot, "auto", "static"))
    q_t = np.array([[0.3, 0.4, -0.8, 0.5, 0.2], [-0.5, 1.0, -1.2, -0.3, 0.0]])
    result = compensate(elastic, q_t, np.array([0.0, 0.0, -2.0]))
    assert not result.orientation and result.converged.all()
    for command, target in zip(result.commands, q_t, strict=True):
        reached = reference_pose(elastic, command, np.array([0.0, 0.0, -2.0, 0, 0, 0]))
        np.testing.assert_allclose(
            reached.translation, rigid_pose(elastic, target).translation, atol=1e-9
        )


def test_the_correction_is_the_weighted_least_norm_one():
    """To first order the correction dq solves J dq = -e (e the deflection error, 6 rows) with
    the least sum w_i dq_i^2: dq = -W^-1 J^T (J W^-1 J^T)^-1 e (closed form, no pinv); the
    neglected terms are of the order |dq|^2 and the compliance's change with q."""
    elastic = arm("vjm")
    robot = elastic.robot
    q_t = targets(elastic, 3, seed=7)
    for weights in (np.ones(robot.nv), np.array([50.0, 1, 1, 2, 1, 1, 1])):
        result = compensate(elastic, q_t, WRENCH, weights=weights)
        for command, target in zip(result.commands, q_t, strict=True):
            planned = rigid_pose(elastic, target)
            deflected = reference_pose(elastic, target, WRENCH)
            e = np.concatenate(
                [
                    deflected.translation - planned.translation,
                    pin.log3(deflected.rotation @ planned.rotation.T),
                ]
            )
            data = robot.model.createData()
            jac = pin.computeFrameJacobian(
                robot.model,
                data,
                robot.q_from_positions(target),
                robot.tool_frame_id,
                pin.LOCAL_WORLD_ALIGNED,
            )
            w_inv = np.diag(1.0 / weights)
            expected = -w_inv @ jac.T @ np.linalg.solve(jac @ w_inv @ jac.T, e)
            np.testing.assert_allclose(
                command - target, expected, rtol=0, atol=0.02 * np.abs(expected).max()
            )
    light = compensate(elastic, q_t, WRENCH).commands - q_t
    heavy = compensate(elastic, q_t, WRENCH, weights=[1e6, 1, 1, 1, 1, 1, 1]).commands - q_t
    assert np.all(np.abs(heavy[:, 0]) < 0.2 * np.abs(light[:, 0]))


def assert_first_order_residual(model: ElasticModel, truth: ElasticModel, q_t: np.ndarray):
    """Commands from ``model`` (compliances c_m) sent to ``truth`` (c_t): the truth's tool
    misses by r = p(q_c, dtheta_t) - p(q_c, dtheta_m) (the model reaches the target), with
    dtheta_x = C_x f(q_c), f = g_e + J_e^T W the same for both (it does not depend on the
    stiffness). First order: r ~ J_e(q_c, dtheta_m) (C_t - C_m) f. The remainder is at most
    1/2 |H| (sum |Delta_e|)^2, Delta = dtheta_t - dtheta_m, with |d^2 p / d theta_i d theta_j|
    at most the largest lever: the distance from the tool to a revolute virtual joint, or a
    prismatic one's L_e; the check takes twice that bound, and needs the first-order term
    100 times above it."""
    result = compensate(model, q_t, WRENCH)
    residual, _ = static_error(truth, result.commands, q_t, WRENCH)
    for i, (command, target) in enumerate(zip(result.commands, q_t, strict=True)):
        q = model.robot.q_from_positions(command)
        force = model.gravity_force(q) + model.elastic_jacobian(q).T @ WRENCH
        d_model = force / model.spec.torsional_stiffness
        delta = force / truth.spec.torsional_stiffness - d_model
        predicted = model.elastic_jacobian(q, d_model)[:3] @ delta
        planned = rigid_pose(model, target).translation
        actual = reference_pose(truth, command, WRENCH).translation - planned
        data = model.model.createData()
        pin.forwardKinematics(model.model, data, model.embed(q, d_model))
        levers = [
            np.linalg.norm(planned - data.oMi[j].translation) for j in model.elastic_joint_ids
        ]
        lever = max(levers) + model.coordinate_scale.max()
        bound = 2 * 0.5 * lever * np.abs(delta).sum() ** 2
        assert np.linalg.norm(predicted) > 100 * bound  # the test separates the orders
        np.testing.assert_allclose(actual, predicted, rtol=0, atol=bound)
        assert residual[i] == pytest.approx(np.linalg.norm(actual), rel=1e-6)


def test_a_wrong_model_leaves_the_first_order_residual_on_the_truth():
    model = arm("physical")
    factors = np.array([1.0, 0.7, 1.3, 0.8, 1.0, 1.25, 0.9])
    truth_spec = model.spec.with_stiffness(model.spec.stiffness_n_per_m * factors)
    assert_first_order_residual(model, ElasticModel(model.robot, truth_spec), targets(model, 5, 3))


def identified_model(
    truth: ElasticModel, noise_m: float, seed: int = 0, params: str = "all"
) -> ElasticModel:
    """The model that calibration.identify (exact refinement) finds from 40 simulated
    measurements of ``truth`` (scripts/simulate_measurements.simulate) at random poses."""
    nominal = arm("physical")
    rng = np.random.default_rng(seed)
    positions = targets(nominal, 40, seed=seed + 11)
    loads = rng.normal(0.0, 80.0, (40, 3))
    shift = simulate(truth, positions, loads, noise_m, seed)
    sigma = np.full(40, noise_m) if noise_m > 0 else None
    data = Measurements(
        "<memory>", positions, np.c_[loads, np.zeros((40, 3))], shift, None, sigma, False
    )
    parameters = select_parameters(nominal, params)
    found = identify(nominal, data, parameters, refine=True)
    assert found.identifiable.all()
    spec = calibrated_spec(nominal.spec, parameters, found.x, found.identifiable)
    return ElasticModel(nominal.robot, spec)


@cache
def physical_truth() -> ElasticModel:
    nominal = arm("physical")
    factors = {"e1": 0.5, "e2": 2.0, "e3": 1.4, "e4": 0.6, "e5": 1.5, "e6": 0.8, "e7": 1.2}
    return ElasticModel(nominal.robot, scaled_spec(nominal.spec, factors, nominal.robot))


def test_a_noise_free_identified_model_removes_the_deflection():
    """Identified from noise-free measurements of a truth whose stiffnesses are 0.5x to 2x the
    nominal, the model's commands remove at least 99 % of the truth's static error."""
    truth = physical_truth()
    model = identified_model(truth, 0.0)
    q_t = targets(truth, 6, seed=21)
    result = compensate(model, q_t, WRENCH)
    before, _ = static_error(truth, q_t, q_t, WRENCH)
    after, _ = static_error(truth, result.commands, q_t, WRENCH)
    nominal_after, _ = static_error(
        truth, compensate(arm("physical"), q_t, WRENCH).commands, q_t, WRENCH
    )
    assert np.all(after <= 0.01 * before)
    assert np.all(nominal_after > 0.05 * before)  # the nominal model would not do it
    assert 1 - after.sum() / before.sum() >= 0.99


def test_a_noisy_identified_model_leaves_the_residual_its_error_predicts():
    """From noisy measurements (sigma 5 um) of the bending elements only (the tensile ones are
    too stiff for that noise: they would reach the bound 0) the identified compliances miss the
    truth's; the residual on the truth is the first-order prediction from that error."""
    truth = physical_truth()
    model = identified_model(truth, 5e-6, seed=2, params="e1,e3,e4,e6")
    error = np.abs(model.spec.torsional_stiffness / truth.spec.torsional_stiffness - 1)
    assert error.max() > 1e-4  # the identification's error is not zero
    assert_first_order_residual(model, truth, targets(truth, 4, seed=8))


def test_the_truth_as_identified_model_removes_the_deflection():
    """Stand-in for 'a noise-free identification removes at least 99 %': the identified model
    equals the truth here (no identification code in this branch), so the commands computed
    with it remove the truth's static error to the solver's tolerance."""
    truth = arm("vjm")
    q_t = targets(truth, 5, seed=9)
    result = compensate(truth, q_t, WRENCH)
    before, _ = static_error(truth, q_t, q_t, WRENCH)
    after, _ = static_error(truth, result.commands, q_t, WRENCH)
    np.testing.assert_allclose(before, result.error_before_m, rtol=1e-12)
    assert after.max() <= 1e-3 * before.min()
    assert 1 - after.sum() / before.sum() >= 0.99


def test_a_command_outside_a_limit_is_named_not_clipped():
    elastic = arm("vjm")
    robot = elastic.robot
    at_limit = [0.5, 0.0, 0.0, 0.5, robot.upper_limits[4], 0.0, 0.0]
    q_t = np.array([at_limit, [0.5, 0, 0, 0.5, 0, 0, 0]])
    result = compensate(elastic, q_t, np.array([0.0, 0.0, -50.0]))
    outside = (result.commands < robot.lower_limits) | (result.commands > robot.upper_limits)
    assert outside[0, 4] and not outside[1].any()
    assert result.outside == ("pitch2", "")
    assert result.converged.all()  # the computed command, not a clipped one
    assert result.error_after_m.max() <= 1e-12
    failures = result.failures()
    assert [(f["row"], f["reason"], f["joint"]) for f in failures] == [
        (0, "outside_limits", "pitch2")
    ]


def test_rows_that_do_not_converge_are_reported():
    elastic = arm("vjm")
    q_t = targets(elastic, 3)
    result = compensate(elastic, q_t, WRENCH, max_iterations=1)
    assert not result.converged.any()
    np.testing.assert_array_equal(result.iterations, 1)
    assert result.error_after_m.min() > 1e-12
    assert result.error_after_m.max() < result.error_before_m.min()  # one step helps
    summary = result.summary()
    assert [f["row"] for f in summary["not_converged"]] == [0, 1, 2]
    assert summary["rows"] == 3
    assert summary["error_before_max_m"] == result.error_before_m.max()
    np.testing.assert_allclose(
        summary["error_after_rms_m"], np.sqrt(np.mean(result.error_after_m**2)), rtol=1e-15
    )


def test_without_compliance_change_the_model_alone_is_evaluated():
    """static_error with commands = targets is the uncompensated deflection (reference FK)."""
    elastic = arm("physical")
    q_t = targets(elastic, 2, seed=5)
    error, rotation = static_error(elastic, q_t, q_t, WRENCH[:3])
    for i, target in enumerate(q_t):
        reached = reference_pose(elastic, target, np.r_[WRENCH[:3], 0, 0, 0])
        planned = rigid_pose(elastic, target)
        assert error[i] == pytest.approx(np.linalg.norm(reached.translation - planned.translation))
        assert rotation[i] == pytest.approx(
            np.linalg.norm(pin.log3(planned.rotation.T @ reached.rotation))
        )


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"q_targets": np.zeros((2, 6))}, ConfigurationError, "one column per joint"),
        ({"q_targets": np.full((1, 7), np.nan)}, ConfigurationError, "target row 0"),
        ({"q_targets": np.full((1, 7), 2.0)}, ConfigurationError, "outside its limits"),
        ({"weights": [1.0, 2.0]}, ParameterError, "one per joint"),
        ({"weights": [1, 1, 1, -1, 1, 1, 1]}, ParameterError, "'pitch1'"),
        ({"load": [1.0, 2.0]}, ParameterError, "three finite numbers"),
    ],
)
def test_bad_input_is_named(kwargs, error, words):
    elastic = arm("physical")
    args = {"q_targets": np.full((1, 7), 0.5), **kwargs}
    with pytest.raises(error, match=words):
        compensate(elastic, **args)
