"""The rail move over the workspace: ``railflex map --method move`` (issue 12).

Per configuration q, with the arm held and the rail driven by the profile s(t), the elastic
coordinates obey M_tt theta'' + D theta' + K theta = -M_ts s''(t) with M constant (model.md,
section 6). A map needs, per configuration, only the modal data of that equation:

- omega_n and the mass-normalised modes phi_n of K phi = omega^2 M_tt phi (the eigensolve of
  the modal map: :func:`railflex.methods.modal.scaled_eigenproblem`, so the frequencies are
  ``railflex analyze``'s);
- the modal forcing per unit rail acceleration f_n = phi_n^T M_ts [kg^1/2 m], with M_ts the
  column of the augmented model's CRBA that couples the elastic coordinates to the rail. Every
  body rides on the rail (a prismatic joint at the root with world axis u), so
  M_ts = sum_b m_b J_lin,com_b,theta^T u: the generalised "gravity" force on theta of a
  gravity field equal to u, which the numpy kernel's composite-body pass gives at no extra
  cost (the same pass that gives M_tt; a test holds it to ``pin.crba``);
- the tool's image of each mode, J_theta,pos phi_n, shape (3, n) [m].

:func:`railflex.error.move.move_figures` turns them into the figures of the move, in closed
form, for the whole chunk at once: the same routine as ``railflex move``, so the rows agree
with it.

With a shaper (``--shaper``), each configuration's shaper is designed from that configuration's
own frequencies and damping ratios (its lowest ``shaper_modes`` modes), so each row is the move
shaped as ``railflex move --shaper`` would shape it at that configuration.
"""

from __future__ import annotations

import copy
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from railflex.error.batch import _check_mass, batch_context, effective_kernel
from railflex.exceptions import ConfigurationError
from railflex.methods.damping import Damping, DampingError, OverdampedModeError, damping_ratios
from railflex.methods.modal import modes_from_scaled, scaled_eigenproblem

if TYPE_CHECKING:
    from railflex.compliance.elastic_model import ElasticModel

#: Columns of a move map after the joints (all float64): the nominal tool position [m], the
#: lowest natural frequency [rad/s], the peak tool error during the move [m], the residual
#: error (largest |e| after the move ends) [m], the settling time after the move's end [s]
#: (NaN: it does not stay within the tolerance within ``after_s``).
MOVE_COLUMNS = (
    "tool_x_m",
    "tool_y_m",
    "tool_z_m",
    "omega_min_rad_s",
    "move_peak_error_m",
    "move_residual_m",
    "move_settling_s",
)
#: The column the map's summary and plot are about.
MOVE_ERROR_COLUMN = "move_residual_m"
#: Default modal damping ratio of a move (issue 12).
DEFAULT_MOVE_ZETA = 0.02

_LOCAL = threading.local()


@dataclass(frozen=True)
class MoveModalData:
    """The modal data of the rail move at N configurations.

    Attributes:
        omega_rad_s: Natural frequencies, ascending, shape (N, n) [rad/s].
        forcing: f_n = phi_n^T M_ts, modal forcing per unit rail acceleration, (N, n)
            [kg^1/2 m] (the modal equation is eta'' + ... = -f s'').
        tool_modes: J_theta,pos phi_n, the tool displacement per unit modal coordinate,
            (N, 3, n) [m per kg^1/2 m].
        tool_m: Nominal tool position, (N, 3) [m].
    """

    omega_rad_s: np.ndarray
    forcing: np.ndarray
    tool_modes: np.ndarray
    tool_m: np.ndarray


def rail_axis(elastic: ElasticModel) -> tuple[int, np.ndarray]:
    """(v index of the rail joint in the augmented model, its unit world axis u (3,)).

    Raises:
        ConfigurationError: The robot has no prismatic rail, or the rail is not at the root of
            the chain (then not every body rides on it and M_ts is not the sum above).
    """
    q_rail = rail_joint(elastic)
    rigid = elastic.robot.model
    joint = next(j for j in range(1, rigid.njoints) if int(rigid.idx_qs[j]) == q_rail)
    model = elastic.model
    jid = int(model.getJointId(rigid.names[joint]))
    if int(model.parents[jid]) != 0:
        raise ConfigurationError(
            f"the rail joint {rigid.names[joint]!r} is not at the root of the chain: the rail "
            "move needs every body to ride on the rail; mount the arm on a rail (--rail x|y|z)"
        )
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    v = int(model.idx_vs[jid])
    axis = np.array(data.J[:3, v], dtype=float)
    return v, axis / np.linalg.norm(axis)


def rail_joint(elastic: ElasticModel) -> int:
    """q index of the rail (the robot's first joint, prismatic) in the rigid model."""
    rigid = elastic.robot.model
    if rigid.njoints > 1 and rigid.joints[1].shortname().startswith("JointModelP"):
        return int(rigid.idx_qs[1])
    raise ConfigurationError(
        f"{elastic.robot.name} has no prismatic rail as its first joint; mount it on a rail "
        "(--rail x|y|z) for a rail move"
    )


def move_modal_data(
    elastic: ElasticModel, positions: np.ndarray, kernel: str = "numpy"
) -> MoveModalData:
    """omega, f = Phi^T M_ts and J_pos Phi at configurations ``positions`` (N, nv) [rad, m].

    ``kernel`` ``numpy`` (the vectorised chain of :mod:`railflex.error.vectorized`, which falls
    back to ``loop`` where it does not cover the model) or ``loop`` (per configuration
    ``pin.crba`` of the augmented model, which holds M_tt and M_ts, and the tool Jacobian).
    M_tt is the spec's diag(J_e) where it gives the element inertias (as analyze); M_ts always
    comes from the model.

    Raises:
        ConfigurationError: No rail at the root, positions not (N, nv) or not finite.
        SingularMassMatrixError: Where M_tt(q) is singular (as analyze).
    """
    robot = elastic.robot
    x = np.asarray(positions, dtype=float)
    if x.ndim != 2 or x.shape[1] != robot.nv:
        raise ConfigurationError(
            f"expected joint positions of shape (N, {robot.nv}) "
            f"({', '.join(robot.joint_names)}), got {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(x), axis=1))[0])
        raise ConfigurationError(f"joint positions must be finite; row {bad}: {x[bad].tolist()}")
    k = batch_context(elastic)
    v_rail, u = _rail(elastic)
    if effective_kernel(elastic, kernel) == "numpy":
        chain = _rail_chain(elastic, u)
        state = chain.nominal(x, mass=True, gravity=True)
        mass = state["mass"]  # (N, n_e, n_e)
        coupling = state["gravity"]  # (N, n_e): the "gravity" of a field u is M_ts
        jac = np.transpose(state["jac"], (2, 1, 0))  # (N, 3, n_e)
        tool = state["tool_p"].T
    else:
        mass, coupling, jac, tool = _loop_terms(elastic, x, v_rail)
    if k.given_inertia is not None:
        mass = np.broadcast_to(np.diag(k.given_inertia), mass.shape)
    s, mu, psi = scaled_eigenproblem(k.kappa, mass, outer=True)
    if k.given_inertia is None:
        _check_mass(elastic, k, mass, lambda i: robot.q_from_positions(x[i]), mu)
    modal = modes_from_scaled(s, mu, psi)
    forcing = np.einsum("nkm,nk->nm", modal.modes, coupling)
    tool_modes = np.matmul(jac, modal.modes)
    return MoveModalData(modal.omega_rad_s, forcing, tool_modes, np.ascontiguousarray(tool))


def _rail(elastic: ElasticModel) -> tuple[int, np.ndarray]:
    cache: dict[int, tuple[Any, tuple[int, np.ndarray]]] | None = getattr(_LOCAL, "rails", None)
    if cache is None:
        cache = _LOCAL.rails = {}
    hit = cache.get(id(elastic))
    if hit is None or hit[0] is not elastic:
        hit = cache[id(elastic)] = (elastic, rail_axis(elastic))
    return hit[1]


def _rail_chain(elastic: ElasticModel, u: np.ndarray) -> Any:
    """The batch context's vectorised chain with its gravity field replaced by u: its
    ``gravity`` output is then sum_b m_b J_com_b^T u = M_ts (scaled as M_tt)."""
    cache: dict[int, tuple[Any, Any]] | None = getattr(_LOCAL, "chains", None)
    if cache is None:
        cache = _LOCAL.chains = {}
    hit = cache.get(id(elastic))
    if hit is None or hit[0] is not elastic:
        base = batch_context(elastic).chain
        assert base is not None  # effective_kernel chose numpy
        chain = copy.copy(base)
        chain.gravity = np.array(u, dtype=float)
        hit = cache[id(elastic)] = (elastic, chain)
    return hit[1]


def _loop_terms(
    elastic: ElasticModel, x: np.ndarray, v_rail: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M_tt (N, n_e, n_e), M_ts (N, n_e), J_pos (N, 3, n_e) and the tool (N, 3) by Pinocchio,
    one ``crba`` and one frame Jacobian per configuration."""
    k = batch_context(elastic)
    model, data, fid = k.model, model_data(elastic), k.tool_frame_id
    idx = k.elastic_v_index
    scale = k.coordinate_scale
    q_aug = k.configurations(x)
    n = len(x)
    mass = np.empty((n, len(idx), len(idx)))
    coupling = np.empty((n, len(idx)))
    jac = np.empty((n, 3, len(idx)))
    tool = np.empty((n, 3))
    outer = np.outer(scale, scale)
    for i in range(n):
        full = pin.crba(model, data, q_aug[i])
        mass[i] = full[np.ix_(idx, idx)] * outer
        coupling[i] = full[idx, v_rail] * scale
        j = pin.computeFrameJacobian(model, data, q_aug[i], fid, pin.LOCAL_WORLD_ALIGNED)
        jac[i] = j[:3, idx] * scale
        tool[i] = pin.updateFramePlacement(model, data, fid).translation
    return mass, coupling, jac, tool


def model_data(elastic: ElasticModel) -> pin.Data:
    """Pinocchio data of ``elastic``'s augmented model, one per thread."""
    cache: dict[int, tuple[Any, pin.Data]] | None = getattr(_LOCAL, "data", None)
    if cache is None:
        cache = _LOCAL.data = {}
    hit = cache.get(id(elastic))
    if hit is None or hit[0] is not elastic:
        hit = cache[id(elastic)] = (elastic, elastic.model.createData())
    return hit[1]


def batch_damping_ratios(damping: Damping, omega: np.ndarray) -> np.ndarray:
    """zeta (N, n) [-] of :func:`railflex.methods.damping.damping_ratios` for frequencies
    (N, n) [rad/s]; an overdamped mode is reported with its configuration (row)."""
    omega = np.asarray(omega, dtype=float)
    if damping.ratios is not None:  # validated in [0, 1): nothing can be overdamped
        return damping_ratios(damping, omega)
    try:
        return damping_ratios(damping, omega.reshape(-1)).reshape(omega.shape)
    except OverdampedModeError as exc:
        row = (exc.mode - 1) // omega.shape[-1]
        mode = (exc.mode - 1) % omega.shape[-1] + 1
        raise DampingError(
            f"configuration {row}: mode {mode} (omega = {exc.omega_rad_s:.6g} rad/s) has "
            f"damping ratio zeta = {exc.zeta:.6g} >= 1 (critically or overdamped), which "
            "railflex does not model; give --damping ratios in [0, 1) or a smaller Rayleigh "
            "alpha, beta"
        ) from None
