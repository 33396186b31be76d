"""The rail move over the workspace (``railflex map --method move``, issue 12).

The modal data of the map (omega, f = Phi^T M_ts, J_pos Phi) are held to an independent,
per-configuration Pinocchio reference: ``pin.crba`` of the augmented model (whose rail column
is M_ts), ``scipy.linalg.eigh(K, M_tt)`` and ``pin.computeFrameJacobian``; the frequencies to
``railflex.analyze``.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from railflex import analyze
from railflex.compliance import ElasticModel, default_spec
from railflex.errormap import JointSpace, SobolSampler
from railflex.errormap.move import batch_damping_ratios, move_modal_data, rail_axis
from railflex.exceptions import ConfigurationError
from railflex.methods.damping import Damping, DampingError
from railflex.robot import load_robot


@cache
def elastic(preset: str = "physical") -> ElasticModel:
    robot = load_robot("rail_arm")
    spec = default_spec(robot, "modal") if preset == "physical" else None
    if spec is None:
        from railflex.compliance.defaults import resolve_spec

        spec = resolve_spec(robot, preset, "modal", None)
    return ElasticModel(robot, spec)


def positions(n: int, seed: int = 3) -> np.ndarray:
    space = JointSpace.from_robot(elastic().robot)
    return SobolSampler(space, n, seed=seed).chunk(0, n)


def reference(model: ElasticModel, x: np.ndarray):
    """omega (n,), the per-mode tool responses f_n J_pos phi_n (3, n) [m per m/s^2] and the
    tool position (3,), from pin.crba, scipy's generalised eigh and the frame Jacobian."""
    q = model.embed(model.robot.q_from_positions(x))
    data = model.model.createData()
    full = pin.crba(model.model, data, q)
    idx, scale = model.elastic_index, model.coordinate_scale
    rail_v = int(model.model.idx_vs[model.model.getJointId("rail")])
    given = model.spec.given_inertia_kg_m2
    m_tt = np.diag(given) if given is not None else full[np.ix_(idx, idx)] * np.outer(scale, scale)
    m_ts = full[idx, rail_v] * scale
    w, phi = scipy.linalg.eigh(np.diag(model.spec.torsional_stiffness), m_tt)
    jac = (
        pin.computeFrameJacobian(
            model.model, data, q, model.tool_frame_id, pin.LOCAL_WORLD_ALIGNED
        )[:3, idx]
        * scale
    )
    pin.framesForwardKinematics(model.model, data, q)
    tool = data.oMf[model.tool_frame_id].translation.copy()
    return np.sqrt(w), (jac @ phi) * (phi.T @ m_ts), tool


@pytest.mark.parametrize("kernel", ["numpy", "loop"])
@pytest.mark.parametrize("preset", ["physical", "paper"])
def test_modal_data_match_crba_and_scipy_eigh(kernel, preset):
    model = elastic(preset)
    x = positions(40)
    got = move_modal_data(model, x, kernel)
    assert got.omega_rad_s.shape == (40, model.n_elements)
    assert got.tool_modes.shape == (40, 3, model.n_elements)
    for i in range(len(x)):
        omega, response, tool = reference(model, x[i])
        np.testing.assert_allclose(got.omega_rad_s[i], omega, rtol=1e-10)
        mine = got.tool_modes[i] * got.forcing[i]  # sign-free: phi -> -phi changes neither
        np.testing.assert_allclose(mine, response, rtol=0, atol=1e-9 * np.abs(response).max())
        np.testing.assert_allclose(got.tool_m[i], tool, rtol=0, atol=1e-12)


def test_frequencies_are_analyze_s():
    model = elastic()
    x = positions(5, seed=11)
    got = move_modal_data(model, x)
    for i in range(len(x)):
        result = analyze(model, model.robot.q_from_positions(x[i]), "modal")
        np.testing.assert_allclose(got.omega_rad_s[i], result.omega_rad_s, rtol=1e-12)


def test_rail_coupling_is_generalized_gravity_of_minus_rail_axis():
    """The contract's shortcut (issue 12): M_ts = Pinocchio's g(q) with gravity -u."""
    model = elastic()
    v, u = rail_axis(model)
    np.testing.assert_allclose(u, [1.0, 0.0, 0.0])  # the bundled arm's rail runs along x
    shifted = model.model.copy()
    shifted.gravity.linear = -u
    for x in positions(5, seed=5):
        q = model.embed(model.robot.q_from_positions(x))
        column = pin.crba(model.model, model.model.createData(), q)[:, v]
        g = pin.computeGeneralizedGravity(shifted, shifted.createData(), q)
        np.testing.assert_allclose(g[model.elastic_index], column[model.elastic_index], atol=1e-12)


def test_a_robot_without_rail_is_refused():
    robot = load_robot("ur5")
    model = ElasticModel(robot, default_spec(robot, "modal"))
    with pytest.raises(ConfigurationError, match="rail"):
        move_modal_data(model, np.zeros((1, robot.nv)))


def test_batch_damping_ratios():
    omega = np.array([[10.0, 100.0], [1.0, 1000.0]])
    np.testing.assert_allclose(batch_damping_ratios(Damping.modal(0.02), omega), 0.02)
    np.testing.assert_allclose(
        batch_damping_ratios(Damping.modal([0.01, 0.03]), omega), [[0.01, 0.03]] * 2
    )
    rayleigh = Damping.rayleigh(1.0, 1e-4)
    np.testing.assert_allclose(
        batch_damping_ratios(rayleigh, omega), 1.0 / (2 * omega) + 1e-4 * omega / 2
    )
    with pytest.raises(DampingError, match=r"configuration 1: mode 1 "):
        batch_damping_ratios(Damping.rayleigh(3.0, 0.0), omega)  # zeta = 1.5 at omega = 1
