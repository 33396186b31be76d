"""Identification against independent references.

The synthetic measurements come from a "truth" model whose stiffnesses differ from the nominal
by known factors, through railflex's static deflection (dtheta = K^-1 (g + J^T W)) and the
elastic Jacobian (first order) or the full forward kinematics (exact), never through the
observation matrix that the identification builds.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest
from scipy import stats

from railflex.calibration import select_parameters
from railflex.calibration.calibrated import calibrated_spec, write_calibrated
from railflex.calibration.identify import fit, identifiable_columns, identify, linear_problem
from railflex.calibration.measurements import Measurements, MeasurementsError
from railflex.calibration.observation import observation_matrix
from railflex.calibration.parameters import Parameter, all_parameters
from railflex.compliance import ElasticModel, resolve_spec
from railflex.error import analyze
from railflex.error.analysis import static_deflection
from railflex.exceptions import ParameterError
from railflex.robot import Robot, load_robot


@cache
def arm() -> Robot:
    return load_robot("rail_arm")


@cache
def vjm() -> ElasticModel:
    return ElasticModel(arm(), resolve_spec(arm(), "vjm"))


def truth_model(
    elastic: ElasticModel, parameters: list[Parameter], factors: np.ndarray
) -> ElasticModel:
    """The nominal model with each parameter's elements' stiffness multiplied by its factor."""
    scale = np.ones(elastic.n_elements)
    for p, f in zip(parameters, factors, strict=True):
        scale[list(p.members)] = f
    spec = elastic.spec.with_stiffness(elastic.spec.stiffness_n_per_m * scale)
    return ElasticModel(elastic.robot, spec)


def truth_values(truth: ElasticModel, nominal: ElasticModel, parameters: list[Parameter]):
    """The truth's value of every parameter in its reported unit: kappa or k, or the factor
    on the compliance (nominal stiffness / truth stiffness of its first element)."""
    out = []
    for p in parameters:
        e = truth.spec.elements[p.members[0]]
        if p.kind == "factor":
            k0 = nominal.spec.elements[p.members[0]].torsional_stiffness_nm_per_rad
            out.append(k0 / e.torsional_stiffness_nm_per_rad)
        elif p.unit == "N/m":
            out.append(e.stiffness_n_per_m)
        else:
            out.append(e.torsional_stiffness_nm_per_rad)
    return np.array(out)


def displacements(
    truth: ElasticModel, positions: np.ndarray, wrenches: np.ndarray, exact: bool = False
) -> np.ndarray:
    """Tool displacement under each wrench relative to the same pose unloaded, (N, 3) [m]."""
    robot = truth.robot
    out = []
    for pos, w in zip(positions, wrenches, strict=True):
        q = robot.q_from_positions(pos)
        loaded = static_deflection(truth, q, w)[0]
        unloaded = static_deflection(truth, q, np.zeros(3))[0]
        if exact:
            d = truth.tool_pose(q, loaded).translation - truth.tool_pose(q, unloaded).translation
        else:
            d = truth.elastic_jacobian(q)[:3] @ (loaded - unloaded)
        out.append(d)
    return np.array(out)


def random_poses(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    positions = rng.uniform(robot.lower_limits, robot.upper_limits, (n, robot.nv))
    wrenches = np.hstack([rng.normal(0, 60, (n, 3)), rng.normal(0, 6, (n, 3))])
    return positions, wrenches


def measurements(positions, wrenches, d, sigma=None, rotation=None) -> Measurements:
    return Measurements("synthetic", positions, wrenches, d, rotation, sigma, True)


def recovered(elastic: ElasticModel, factor_seed: int, pose_seed: int, rows: int):
    """(params, truth, result): every parameter's stiffness scaled by a seeded factor in
    [0.5, 2], identified from noise-free first-order displacements at random poses."""
    params = all_parameters(elastic)
    factors = np.random.default_rng(factor_seed).uniform(0.5, 2.0, len(params))
    truth = truth_model(elastic, params, factors)
    positions, wrenches = random_poses(arm(), rows, seed=pose_seed)
    data = measurements(positions, wrenches, displacements(truth, positions, wrenches))
    return params, truth, identify(elastic, data, params)


def relative_error(result, truth_vals):
    values = np.array([row["value"] for row in result.parameter_rows()])
    return np.abs(values / truth_vals - 1)


def test_parameters_of_the_vjm_preset():
    params = all_parameters(vjm())
    names = [p.name for p in params]
    assert names[:4] == ["rail_drive", "carriage", "g_yaw1", "l0"]
    by = {p.name: p for p in params}
    assert by["g_yaw1"].unit == "N m/rad" and by["g_yaw1"].nominal == 18000.0
    assert by["rail_drive"].unit == "N/m" and by["rail_drive"].group == "joints"
    assert by["carriage"].kind == "factor" and by["carriage"].group == "mount"
    assert len(by["l0"].members) == 6 and by["l0"].group == "links"
    joints = select_parameters(vjm(), "joints")
    assert [p.name for p in joints] == [n for n in names if n.startswith(("g_", "rail"))]
    assert [p.name for p in select_parameters(vjm(), "mount,g_roll")] == ["carriage", "g_roll"]


def test_observation_matrix_against_the_static_deflection():
    """Each column: the first-order displacement of the truth model per unit x, by finite
    difference of J dtheta over the parameter's compliance (exact: the model is linear)."""
    elastic = vjm()
    params = all_parameters(elastic)
    positions, wrenches = random_poses(arm(), 3, seed=4)
    base = displacements(elastic, positions, wrenches)
    for j, p in enumerate(params):
        factors = np.ones(len(params))
        factors[j] = 1 / 1.5  # stiffness / 1.5: the compliance x 1.5
        d = displacements(truth_model(elastic, params, factors), positions, wrenches)
        for i, (pos, w) in enumerate(zip(positions, wrenches, strict=True)):
            a = observation_matrix(elastic, arm().q_from_positions(pos), w, params)
            np.testing.assert_allclose(d[i] - base[i], a[:, j] * 0.5 * p.nominal_x, atol=1e-18)


def test_noise_free_recovery_first_order():
    elastic = vjm()
    params = all_parameters(elastic)
    factors = np.random.default_rng(1).uniform(0.5, 2.0, len(params))
    truth = truth_model(elastic, params, factors)
    positions, wrenches = random_poses(arm(), 30, seed=2)
    d = displacements(truth, positions, wrenches)
    result = identify(elastic, measurements(positions, wrenches, d), params)
    assert result.unidentifiable == []
    assert np.max(relative_error(result, truth_values(truth, elastic, params))) < 1e-8
    assert result.rms_after_m < 1e-14
    assert result.explained_fraction == pytest.approx(1.0, abs=1e-12)
    d0 = displacements(elastic, positions, wrenches)  # the nominal model's prediction
    np.testing.assert_allclose(
        result.rms_before_m, np.sqrt(np.mean(np.sum((d - d0) ** 2, axis=1))), rtol=1e-10
    )


def test_noise_free_recovery_exact_model_needs_refine():
    elastic = vjm()
    params = select_parameters(elastic, "joints,carriage,l1")
    factors = np.random.default_rng(3).uniform(0.5, 2.0, len(params))
    truth = truth_model(elastic, params, factors)
    positions, wrenches = random_poses(arm(), 20, seed=5)
    d = displacements(truth, positions, wrenches, exact=True)
    data = measurements(positions, wrenches, d)
    expected = truth_values(truth, elastic, params)
    linear = identify(elastic, data, params, folds=2)
    assert np.max(relative_error(linear, expected)) > 1e-4  # the first-order fit is biased
    assert linear.rms_after_m > 1e-7  # the exact model's part the first order cannot fit
    assert linear.linearisation_gap_m > 0.5 * linear.rms_after_m
    refined = identify(elastic, data, params, refine=True, folds=2)
    assert np.max(relative_error(refined, expected)) < 1e-8
    assert refined.rms_after_m < 1e-12


def _repetitions(sigma_given: bool, reps: int = 200):
    """(x (reps, P), std (reps, P), ci (reps, P, 2), truth x (P,), predicted std (P,))."""
    elastic = vjm()
    params = select_parameters(elastic, "joints,carriage")
    factors = np.random.default_rng(7).uniform(0.5, 2.0, len(params))
    truth = truth_model(elastic, params, factors)
    # 5 rows: 15 equations, 8 parameters, 7 degrees of freedom (Student-t differs from normal)
    positions, wrenches = random_poses(arm(), 5, seed=8)
    d = displacements(truth, positions, wrenches)
    noise = 0.2e-6
    sigma = np.full(len(d), noise) if sigma_given else None
    problem = linear_problem(elastic, measurements(positions, wrenches, d, sigma), params)
    rng = np.random.default_rng(9)
    results = [fit(problem, d + rng.normal(0, noise, d.shape), folds=0) for _ in range(reps)]
    x = np.array([r.x for r in results])
    std = np.array([r.std_x for r in results])
    ci = np.array([r.ci_x for r in results])
    values = truth_values(truth, elastic, params)  # x: the factor, or 1 / (k L^2) = 1 / kappa
    truth_x = np.array(
        [
            v if p.kind == "factor" else 1.0 / (v * p.length_m**2)
            for p, v in zip(params, values, strict=True)
        ]
    )
    a = problem.matrix
    predicted = noise * np.sqrt(np.diag(np.linalg.inv(a.T @ a)))
    return x, std, ci, truth_x, predicted


@pytest.mark.parametrize("sigma_given", [False, True])
def test_coverage_and_standard_errors(sigma_given):
    x, std, ci, truth_x, predicted = _repetitions(sigma_given)
    assert np.all(x > 0)  # no bound active: the linear theory applies
    covered = (ci[:, :, 0] <= truth_x) & (truth_x <= ci[:, :, 1])
    assert 0.93 <= covered.mean() <= 0.97
    spread = x.std(axis=0, ddof=1)
    np.testing.assert_allclose(std.mean(axis=0), spread, rtol=0.15)
    np.testing.assert_allclose(predicted, spread, rtol=0.15)
    if sigma_given:  # sigma known: the reported std is the predicted one, every time
        np.testing.assert_allclose(std, np.broadcast_to(predicted, std.shape), rtol=1e-9)


def _roll_axis_forces(positions: np.ndarray, magnitude: float) -> np.ndarray:
    """Forces along the roll joint's axis (world axes): they torque every joint but roll."""
    robot = arm()
    jid = robot.joint_id("roll")
    out = []
    for pos in positions:
        pin.forwardKinematics(robot.model, robot.data, robot.q_from_positions(pos))
        axis = robot.data.oMi[jid].rotation @ robot.joint_axis(jid)
        out.append(np.concatenate([magnitude * axis, np.zeros(3)]))
    return np.array(out)


def test_a_joint_no_load_torques_is_named_and_kept_nominal(tmp_path):
    elastic = vjm()
    params = select_parameters(elastic, "joints")
    factors = np.linspace(0.5, 2.0, len(params))
    truth = truth_model(elastic, params, factors)
    positions, _ = random_poses(arm(), 20, seed=11)
    wrenches = _roll_axis_forces(positions, 80.0)
    d = displacements(truth, positions, wrenches)
    result = identify(elastic, measurements(positions, wrenches, d), params)
    assert result.unidentifiable == ["g_roll"]
    rows = {row["name"]: row for row in result.parameter_rows()}
    assert rows["g_roll"]["value"] == rows["g_roll"]["nominal"]
    assert rows["g_roll"]["std_error"] is None and rows["g_roll"]["ci95"] is None
    ok = [i for i, p in enumerate(params) if p.name != "g_roll"]
    expected = truth_values(truth, elastic, params)
    assert np.max(relative_error(result, expected)[ok]) < 1e-8
    spec = calibrated_spec(elastic.spec, params, result.x, result.identifiable)
    roll = params[[p.name for p in params].index("g_roll")].members[0]
    assert spec.elements[roll] == elastic.spec.elements[roll]


def test_collinear_columns_are_both_named():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(30, 4))
    a[:, 2] = -3.0 * a[:, 1]
    keep, rank = identifiable_columns(a, np.ones(30))
    assert rank == 3
    assert keep.tolist() == [True, False, False, True]
    a[:, 3] = 0.0
    keep, rank = identifiable_columns(a, np.ones(30))
    assert keep.tolist() == [True, False, False, False] and rank == 2


def test_cross_validation_against_a_plain_lstsq_split():
    elastic = vjm()
    params = select_parameters(elastic, "joints")
    positions, wrenches = random_poses(arm(), 20, seed=12)
    truth = truth_model(elastic, params, np.linspace(0.6, 1.8, len(params)))
    d = displacements(truth, positions, wrenches)
    d = d + np.random.default_rng(13).normal(0, 1e-6, d.shape)
    result = identify(elastic, measurements(positions, wrenches, d), params, folds=4, seed=3)
    # the reference: plain lstsq on each fold, the observation rows by finite differences
    # of the nominal model's displacements (independent of the observation matrix)
    base = displacements(elastic, positions, wrenches)
    columns = []
    for j in range(len(params)):
        factors = np.ones(len(params))
        factors[j] = 0.5  # compliance doubled: + one nominal compliance
        columns.append(
            (
                displacements(truth_model(elastic, params, factors), positions, wrenches) - base
            ).ravel()
        )
    a = np.column_stack(columns)  # per unit relative compliance
    order = np.random.default_rng(3).permutation(20)
    total = 0.0
    rest = d.ravel() - base.ravel() + a.sum(axis=1)  # d = sum_j a_j r_j, r_j = x_j / x_j0
    for fold in np.array_split(order, 4):
        test = np.repeat(np.isin(np.arange(20), fold), 3)
        r = np.linalg.lstsq(a[~test], rest[~test], rcond=None)[0]
        total += np.sum((rest[test] - a[test] @ r) ** 2)
    np.testing.assert_allclose(result.cv_rms_m, np.sqrt(total / 20), rtol=1e-6)
    assert result.cv_rms_m > result.rms_after_m


def test_round_trip_calibrated_toml_to_analyze(tmp_path):
    elastic = vjm()
    params, truth, result = recovered(elastic, 14, 15, 30)
    spec = calibrated_spec(elastic.spec, params, result.x, result.identifiable)
    path = write_calibrated(tmp_path / "calibrated.toml", spec, result)
    text = path.read_text()
    assert "# measurements: synthetic" in text and "explained fraction" in text
    back = ElasticModel(arm(), resolve_spec(arm(), str(path)))
    assert back.spec.names == elastic.spec.names
    analysis = analyze(back, arm().home_positions(), "static")
    kappa = np.array([e["torsional_stiffness_nm_per_rad"] for e in analysis.to_dict()["elements"]])
    np.testing.assert_allclose(kappa, truth.spec.torsional_stiffness, rtol=1e-8)
    rows = {row["name"]: row for row in result.parameter_rows()}
    for p in params:
        if p.kind == "stiffness":
            e = back.spec.elements[p.members[0]]
            got = e.stiffness_n_per_m if p.unit == "N/m" else e.torsional_stiffness_nm_per_rad
            np.testing.assert_allclose(got, rows[p.name]["value"], rtol=1e-12)


def test_sigma_column_gives_normal_intervals():
    elastic = vjm()
    params = select_parameters(elastic, "joints")
    positions, wrenches = random_poses(arm(), 10, seed=16)
    d = displacements(elastic, positions, wrenches)
    result = identify(elastic, measurements(positions, wrenches, d, np.full(10, 1e-6)), params)
    assert result.interval == "normal" and result.sigma_given
    row = result.parameter_rows()[2]
    x = 1 / row["value"]
    lo = x - stats.norm.ppf(0.975) * row["std_error"] * x**2  # the compliance's interval
    np.testing.assert_allclose(row["ci95"][1], 1 / lo, rtol=1e-9)


def test_too_few_rows_and_dead_rows_are_named():
    elastic = vjm()
    params = all_parameters(elastic)
    positions, wrenches = random_poses(arm(), 4, seed=17)
    d = displacements(elastic, positions, wrenches)
    with pytest.raises(MeasurementsError, match="4 rows give 12 equations, fewer than the 14"):
        identify(elastic, measurements(positions, wrenches, d), params)
    roll = select_parameters(elastic, "g_roll")
    positions, wrenches = random_poses(arm(), 5, seed=18)
    wrenches[2] = _roll_axis_forces(positions[2:3], 50.0)[0]
    d = displacements(elastic, positions, wrenches)
    with pytest.raises(MeasurementsError, match="row 3: its wrench has no effect"):
        identify(elastic, measurements(positions, wrenches, d), roll)


def test_params_selection_errors():
    with pytest.raises(ParameterError, match="one direction of 'l0'"):
        select_parameters(vjm(), "l0.ry")
    with pytest.raises(ParameterError, match="neither all, joints, links, mount nor"):
        select_parameters(vjm(), "nope")


def test_coupled_spring_and_paper_elements_round_trip(tmp_path):
    """A coupled 6x6 guide (one factor on K^-1) with joint springs, and the paper preset's
    bending/tensile elements (k [N/m]): noise-free recovery and the TOML read back."""
    from railflex.compliance.spec_file import spec_from_dict

    matrix = np.diag([5e7, 3e7, 3e7, 2e6, 2e6, 1.5e6])
    matrix[1, 5] = matrix[5, 1] = 2e6  # lateral force couples with yaw
    rows = [
        {"name": "guide", "kind": "spring", "joint": "rail", "stiffness_matrix": matrix.tolist()}
    ]
    for joint, k in (("yaw1", 18000.0), ("yaw2", 11000.0), ("pitch1", 34000.0), ("pitch2", 9000.0)):
        rows.append(
            {"name": f"g_{joint}", "kind": "joint", "joint": joint,
             "torsional_stiffness_n_m_per_rad": k}
        )  # fmt: skip
    for spec in (
        spec_from_dict({"name": "coupled", "element": rows}),
        resolve_spec(arm(), "physical"),
    ):
        elastic = ElasticModel(arm(), spec)
        params, truth, result = recovered(elastic, 21, 22, 25)
        expected = truth_values(truth, elastic, params)
        assert np.max(relative_error(result, expected)) < 1e-8
        path = write_calibrated(
            tmp_path / "c.toml",
            calibrated_spec(elastic.spec, params, result.x, result.identifiable),
            result,
        )
        back = ElasticModel(arm(), resolve_spec(arm(), str(path)))
        np.testing.assert_allclose(
            back.spec.torsional_stiffness, truth.spec.torsional_stiffness, rtol=1e-8
        )


def test_paper_elements_are_reported_in_newton_per_metre():
    elastic = ElasticModel(arm(), resolve_spec(arm(), "physical"))
    for p in all_parameters(elastic):
        e = elastic.spec.elements[p.members[0]]
        assert e.kind in ("bending", "tensile") and p.unit == "N/m"
        assert p.nominal == e.stiffness_n_per_m  # k = 3 E I / L^3 or E A / L
        np.testing.assert_allclose(p.value(p.nominal_x), e.stiffness_n_per_m, rtol=1e-14)
