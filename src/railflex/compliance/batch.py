"""The three methods over N configurations at once: the fast path behind error maps.

:func:`evaluate_batch` returns, for joint positions (N, nv), the columns of a map (tool
position, elastic error, rotation error, lowest frequency, dominant element), the same
numbers as :func:`railflex.compliance.analyze` at each configuration. It calls Pinocchio once
or twice per configuration (the kinematics must be Pinocchio's own, operation for operation:
the error is the small difference of two tool positions, p(q + dtheta) - p(q), about 1e-4 of
them, so a different rounding of p alone would change it at 1e-12 relative) and does
everything else for the whole batch in numpy:

- one ``crba`` per configuration gives M(q) (analyze's LOCAL convention by default, then
  ``computeJointJacobians``; or one WORLD-convention crba, which also leaves the joint
  placements and world Jacobians in data), ``getFrameJacobian`` the tool's
  LOCAL_WORLD_ALIGNED Jacobian, one ``forwardKinematics`` at q + dtheta the deflected pose;
  ``computeJointJacobians`` alone when M is not needed (J_e given: M = diag(J) is the same
  for every q, so are the modes and, for the paper's method and the modal bound, dtheta);
- the eigenproblem of S M S (S = K^-1/2) by numpy's batched LAPACK eigh (the routine analyze
  uses, so the loop path is analyze's arithmetic bit for bit), the bound, the log3 of the
  rotation error and the dominant element are array operations over the batch.

Measured on the 2-core machine (14-dof augmented rail arm, per process): crba about 3-4 us,
LAPACK eigh about 4-5 us per 7x7 matrix (a batched Jacobi in numpy was tried: 10-17 us);
scripts/bench_batch.py prints
the throughputs.

``kernel="numpy"`` replaces the Pinocchio calls by :mod:`railflex.compliance.vectorized`:
the kinematics, M(q), the gravity force and the tool error of a whole block as long numpy
vector operations (about 0.4 us per configuration for the kinematics, 1.1 us with M(q)), so
that the modal method is then mostly the batched eigh. Its modal bounds come from the
eigenvectors psi of S M S without forming the modes (:func:`_deviations_scaled`). It is
the default and agrees with analyze to rounding, not bit for bit (M to ~2e-15 of its
largest entry; its tool error is closer to the exact difference than analyze's own, see
the module); ``loop`` is analyze's arithmetic bit for bit.

:class:`PhysicsEvaluator` wraps it as the picklable chunk evaluator of
:mod:`railflex.errormap`; :func:`benchmark` times it against a plain per-configuration loop.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import pinocchio as pin

from railflex.compliance.analysis import METHODS, dominant_index
from railflex.compliance.modal import (
    ModalSolution,
    bound_from_amplitudes,
    modal_coordinates,
    paper_frequencies,
    paper_max_deviation,
    solve_modes,
    tool_bound_from_amplitudes,
)
from railflex.compliance.spec import ComplianceSpec
from railflex.compliance.vectorized import ChainKernel, UnsupportedModel
from railflex.exceptions import ConfigurationError, RailflexError

if TYPE_CHECKING:
    import pyarrow as pa

    from railflex.compliance.elastic_model import ElasticModel

#: Columns of :func:`evaluate_batch`, in order (all float64 except ``dominant_element``, int).
BATCH_COLUMNS = (
    "tool_x_m",
    "tool_y_m",
    "tool_z_m",
    "error_x_m",
    "error_y_m",
    "error_z_m",
    "error_norm_m",
    "error_bound_m",
    "rotation_error_rad",
    "omega_min_rad_s",
    "dominant_element",
)

#: Configurations per inner block (bounds the temporaries: about 3 kB per configuration).
BLOCK = 4096
#: The same for the numpy kernel (about 3.3 kB per configuration, 33 MB a block; it divides
#: the map's default chunk of 50000). With two threads, ``paper`` measured fastest at 10000
#: of 6250-20000 (2.3 against 2.1 million/s at 20000: the kinematics' (3, N) arrays stay in
#: the cache), ``modal`` alike from 6000 to 25000; smaller blocks take more Python steps.
NUMPY_BLOCK = 10_000
#: Kernels of :func:`evaluate_batch`.
KERNELS = ("loop", "numpy")


# -- per-model constants -------------------------------------------------------------------


class _Kernel:
    """What evaluate_batch needs of one ElasticModel, computed once (own Pinocchio Data)."""

    def __init__(self, elastic: ElasticModel):
        spec = elastic.spec
        model = elastic.model
        self.robot = elastic.robot
        self.model = model
        self.data = model.createData()
        self.nq_aug = model.nq
        self.neutral = pin.neutral(model)
        self.q_index = np.asarray(elastic.q_index)
        self.elastic_q_index = np.asarray(elastic.elastic_q_index)
        self.elastic_v_index = np.asarray(elastic.elastic_index)
        self.scale = np.asarray(elastic.scale, dtype=float)
        self.n_e = len(spec.elements)
        self.tool_frame_id = elastic.tool_frame_id
        frame = model.frames[self.tool_frame_id]
        self.tool_joint_id = int(frame.parentJoint)
        self.kappa = spec.torsional_stiffness
        self.s = 1.0 / np.sqrt(self.kappa)  # S = K^-1/2 of the scaled eigenproblem
        self.s_outer = self.s[:, None] * self.s[None, :]
        self.dtheta0, self.rate0 = spec.initial.vectors(spec.lengths_m)
        self.sign0 = np.where(self.dtheta0 < 0, -1.0, 1.0)  # the bound takes dtheta0's sign
        self.initial_over_s = np.stack([self.dtheta0, self.rate0], axis=1) / self.s[:, None]
        self.given_inertia = spec.given_inertia_kg_m2
        self.gravity_model: pin.Model | None = None
        try:
            self.vector: ChainKernel | None = ChainKernel(elastic)
        except UnsupportedModel:
            self.vector = None  # evaluate_batch falls back to the Pinocchio kernel

    def configurations(self, positions: np.ndarray) -> np.ndarray:
        """Augmented configurations (N, nq_aug) with dtheta = 0."""
        n = len(positions)
        out = np.empty((n, self.nq_aug))
        out[:] = self.neutral
        if self.robot.nq == self.robot.nv:
            out[:, self.q_index] = positions
        else:  # continuous joints: (cos, sin), exactly as analyze
            for i in range(n):
                out[i, self.q_index] = self.robot.q_from_positions(positions[i])
        return out


_KERNELS: weakref.WeakKeyDictionary[Any, _Kernel] = weakref.WeakKeyDictionary()
_KERNEL_LOCK = threading.Lock()


def _kernel(elastic: ElasticModel) -> _Kernel:
    with _KERNEL_LOCK:
        kernel = _KERNELS.get(elastic)
        if kernel is None:
            kernel = _KERNELS[elastic] = _Kernel(elastic)
        return kernel


# -- the batched eigenproblem --------------------------------------------------------------


def _modes_from_scaled(s: np.ndarray, mu: np.ndarray, psi: np.ndarray) -> ModalSolution:
    """As :func:`railflex.compliance.solve_modes` after its eigh (the same operations)."""
    mu, psi = mu[..., ::-1], psi[..., ::-1]
    omega = 1.0 / np.sqrt(mu)
    modes = s[..., :, None] * psi * omega[..., None, :]
    return ModalSolution(omega, modes)


def solve_modes_batch(kappa: np.ndarray, mass: np.ndarray) -> ModalSolution:
    """:func:`railflex.compliance.solve_modes` for masses (N, n, n)."""
    s = 1.0 / np.sqrt(kappa)
    scaled = mass * s[..., :, None] * s[..., None, :]
    mu, psi = np.linalg.eigh(scaled)
    return _modes_from_scaled(s, mu, psi)


# -- Pinocchio loops -----------------------------------------------------------------------


def _kinematics_loop(
    k: _Kernel, q_aug: np.ndarray, mass_convention: str | None
) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """Per configuration: the M block (N, n_e, n_e) (None when ``mass_convention`` is None),
    the tool pose (N, 4, 4) and the tool's LOCAL_WORLD_ALIGNED Jacobian w.r.t. dtheta
    (N, 6, n_e).

    ``mass_convention`` ``local`` is analyze's crba, bit for bit, followed by
    computeJointJacobians; ``world`` is one crba in the WORLD convention, which leaves the
    joint placements and world Jacobians in data as well (M then differs from analyze's by
    rounding, about 1e-16 relative).
    """
    model, data, fid = k.model, k.data, k.tool_frame_id
    n = len(q_aug)
    poses = np.empty((n, 4, 4))
    jac = np.empty((n, 6, model.nv))
    full = np.empty((n, model.nv, model.nv)) if mass_convention else None
    crba = pin.crba
    jj = pin.computeJointJacobians
    ufp = pin.updateFramePlacement
    gfj = pin.getFrameJacobian
    lwa = pin.LOCAL_WORLD_ALIGNED
    if mass_convention == "world":
        world = pin.Convention.WORLD
        for i in range(n):
            full[i] = crba(model, data, q_aug[i], world)  # type: ignore[index]
            jac[i] = gfj(model, data, fid, lwa)
            poses[i] = ufp(model, data, fid).homogeneous
    elif mass_convention == "local":
        local = pin.Convention.LOCAL
        for i in range(n):
            q = q_aug[i]
            full[i] = crba(model, data, q, local)  # type: ignore[index]
            jj(model, data, q)
            jac[i] = gfj(model, data, fid, lwa)
            poses[i] = ufp(model, data, fid).homogeneous
    else:
        for i in range(n):
            jj(model, data, q_aug[i])
            jac[i] = gfj(model, data, fid, lwa)
            poses[i] = ufp(model, data, fid).homogeneous
    idx = k.elastic_v_index
    elastic_jac = jac[:, :, idx] * k.scale
    mass = None
    if full is not None:
        mass = full[:, idx[:, None], idx[None, :]] * np.outer(k.scale, k.scale)
    return mass, poses, elastic_jac


def _deflected_loop(k: _Kernel, q_aug: np.ndarray) -> np.ndarray:
    """Tool pose (N, 4, 4) at the given augmented configurations."""
    model, data, fid = k.model, k.data, k.tool_frame_id
    poses = np.empty((len(q_aug), 4, 4))
    fk = pin.forwardKinematics
    ufp = pin.updateFramePlacement
    for i in range(len(q_aug)):
        fk(model, data, q_aug[i])
        poses[i] = ufp(model, data, fid).homogeneous
    return poses


def _gravity(k: _Kernel, q_aug: np.ndarray) -> np.ndarray:
    """Generalised force of gravity on the elastic coordinates, (N, n_e) [N m per rad]."""
    model, data = k.model, k.data
    idx = k.elastic_v_index
    out = np.empty((len(q_aug), model.nv))
    gg = pin.computeGeneralizedGravity
    for i in range(len(q_aug)):
        out[i] = gg(model, data, q_aug[i])
    return -out[:, idx] * k.scale


# -- batched geometry ----------------------------------------------------------------------


def log3_norm(rotations: np.ndarray) -> np.ndarray:
    """|log3(R)| for rotations (N, 3, 3) [rad], Pinocchio's log3 step by step (batched)."""
    r = rotations
    c0 = r[:, :, 0] / np.linalg.norm(r[:, :, 0], axis=1)[:, None]
    c1 = r[:, :, 1] / np.linalg.norm(r[:, :, 1], axis=1)[:, None]
    c2 = np.cross(c0, c1)
    c0 = np.cross(c1, c2)
    rn = np.stack([c0, c1, c2], axis=2)
    tr = rn[:, 0, 0] + rn[:, 1, 1] + rn[:, 2, 2]
    cos_value = (tr - 1.0) / 2.0
    eps = np.finfo(float).eps
    prec = eps ** (1.0 / 3.0)
    with np.errstate(invalid="ignore"):
        expansion = np.sqrt(2.0 * (1.0 - cos_value) + eps * eps)
        nominal = np.where(
            tr <= 3.0 - prec,
            np.where(tr >= -1.0 + prec, np.arccos(np.clip(cos_value, -1, 1)), np.pi - expansion),
            expansion,
        )
    skew = 0.5 * np.stack(
        [rn[:, 2, 1] - rn[:, 1, 2], rn[:, 0, 2] - rn[:, 2, 0], rn[:, 1, 0] - rn[:, 0, 1]], axis=1
    )
    sq = np.einsum("ij,ij->i", skew, skew)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(
            nominal >= prec, nominal / np.sin(nominal), 1.0 + sq / 6.0 + sq * sq * 3.0 / 40.0
        )
    out = np.abs(t) * np.sqrt(sq)
    near_pi = cos_value < -1.0 + prec
    if np.any(near_pi):  # rare: the exact routine
        for i in np.flatnonzero(near_pi):
            out[i] = float(np.linalg.norm(pin.log3(rotations[i])))
    return out


# -- the public function -------------------------------------------------------------------


def _check_mass(
    elastic: ElasticModel,
    k: _Kernel,
    mass: np.ndarray,
    rigid_q: Callable[[int], np.ndarray],
    mu: np.ndarray | None = None,
) -> None:
    """Raise as analyze does (SingularMassMatrixError) where M(q) is not positive definite.

    analyze rejects lambda_min(M) <= 1e-12 lambda_max(M). A cheap screen over the batch flags
    a superset of those configurations, and only the flagged ones get analyze's exact test:
    with the eigenvalues ``mu`` (N, n) of S M S (S = K^-1/2) at hand, lambda_min(M) >=
    mu_min kappa_min and lambda_max(M) <= mu_max kappa_max; otherwise the determinant of the
    diagonally normalised C = D^-1/2 M D^-1/2, det(C) <= 1e-12 n^n dmax/dmin.
    """
    n = mass.shape[-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        if mu is not None:
            ratio = 1e-12 * float(k.kappa.max() / k.kappa.min())
            flagged = ~(mu.min(axis=1) > ratio * mu.max(axis=1))
        else:
            diag = np.einsum("nii->ni", mass)
            dmin, dmax = diag.min(axis=1), diag.max(axis=1)
            d = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))
            det = np.linalg.det(mass * d[:, :, None] * d[:, None, :])
            flagged = (dmin <= 0) | ~(det > 1e-12 * n**n * dmax / np.where(dmin > 0, dmin, 1.0))
    for i in np.flatnonzero(flagged):
        elastic.check_positive_definite(mass[i], rigid_q(int(i)))


def evaluate_batch(
    elastic: ElasticModel,
    positions: np.ndarray,
    method: str = "modal",
    load_n: Sequence[float] | np.ndarray | None = None,
    convention: str = "local",
    kernel: str = "numpy",
) -> dict[str, np.ndarray]:
    """The map columns at N configurations, equal to :func:`analyze` at each one.

    Args:
        elastic: The robot with its compliance elements.
        positions: Joint positions, shape (N, nv) [rad or m], model order.
        method: ``paper``, ``modal`` or ``static`` (as :func:`analyze`).
        load_n: Force on the tool [N], world axes, shape (3,) (static only; default zero).
        convention: How M(q) is computed: ``local`` (analyze's crba, bit for bit, then
            computeJointJacobians; the modal error is then analyze's bit for bit)
            or ``world`` (one crba in the WORLD convention, which also leaves the poses and
            Jacobians in data: about 20% faster; M equal to rounding, so the error differs from
            analyze's by a few roundings of the tool position, ~1e-16 m).
        kernel: ``loop`` (the Pinocchio loops above) or ``numpy`` (:mod:`.vectorized`: the
            kinematics, M(q) and gravity of the whole block in numpy, 4-10x faster; equal to
            analyze to rounding: M to ~1e-15 relative, the tool error to 1e-12 relative or a
            few roundings of the tool position; ``convention`` does not apply). ``numpy``
            falls back to ``loop`` for a model it does not handle (not a serial chain of
            revolute, prismatic and continuous joints).

    Returns:
        Columns of length N (:data:`BATCH_COLUMNS`): ``tool_{x,y,z}_m`` nominal tool position
        [m]; ``error_{x,y,z}_m`` p(q + dtheta) - p(q) [m], world axes; ``error_norm_m`` [m];
        ``rotation_error_rad`` |log3(R(q)^T R(q + dtheta))| [rad]; ``omega_min_rad_s`` the
        lowest natural frequency [rad/s]; ``dominant_element`` (int32) the index into
        ``elastic.spec.elements`` of argmax_e |J_pos[:, e] dtheta_e|.

    Raises:
        RailflexError: Unknown method, bad positions; SingularMassMatrixError where M(q) is
            singular (as analyze).
    """
    if method not in METHODS:
        raise RailflexError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if convention not in ("local", "world"):
        raise RailflexError(f"unknown crba convention {convention!r}; choose local or world")
    if kernel not in KERNELS:
        raise RailflexError(f"unknown kernel {kernel!r}; choose {' or '.join(KERNELS)}")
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
    load = np.zeros(3) if load_n is None else np.asarray(load_n, dtype=float).reshape(3)
    k = _kernel(elastic)
    if kernel == "numpy" and k.vector is not None:
        parts = [
            _evaluate_block_numpy(elastic, k, x[s : s + NUMPY_BLOCK], method, load)
            for s in range(0, len(x), NUMPY_BLOCK)
        ]
    else:
        parts = [
            _evaluate_block(elastic, k, x[s : s + BLOCK], method, load, convention)
            for s in range(0, len(x), BLOCK)
        ]
    if not parts:
        return {
            name: np.empty(0, dtype=np.int32 if name == "dominant_element" else float)
            for name in BATCH_COLUMNS
        }
    if len(parts) == 1:
        return parts[0]
    return {name: np.concatenate([p[name] for p in parts]) for name in BATCH_COLUMNS}


def _deviations(
    elastic: ElasticModel,
    k: _Kernel,
    n: int,
    method: str,
    mass: np.ndarray | None,
    rigid_q: Callable[[int], np.ndarray],
    scaled_form: bool = False,
) -> tuple[np.ndarray | None, np.ndarray, _ModalBound | None]:
    """(dtheta (N, n_e) or (n_e,) when the same for every q, None for ``static``; the lowest
    frequency (N,); for ``modal`` the :class:`_ModalBound`, else None) from M(q)
    (N, n_e, n_e), or None when J_e is given.

    ``scaled_form`` takes the modal quantities from the eigenvectors psi of S M S without
    forming the modes (:func:`_deviations_scaled`); otherwise they are analyze's operations.
    """
    given = k.given_inertia
    dtheta = None
    modal = None
    if given is not None:  # M = diag(J_e): the same for every q, solved once as analyze does
        constant_mass = np.diag(given)
        if method == "paper":
            omega = paper_frequencies(k.kappa, given)
            dtheta = paper_max_deviation(omega, k.dtheta0, k.rate0)
        else:
            solution = solve_modes(k.kappa, constant_mass)
            omega = solution.omega_rad_s
            if method == "modal":
                a, b = modal_coordinates(solution, constant_mass, k.dtheta0, k.rate0)
                modal = _ModalBound(solution.modes, np.hypot(a, b))
                dtheta = k.sign0 * modal.deviation()
        return dtheta, np.full(n, omega.min()), modal
    assert mass is not None
    if method == "paper":
        _check_mass(elastic, k, mass, rigid_q)
        inertia = np.einsum("nii->ni", mass)
        omega = paper_frequencies(k.kappa, inertia)
        return paper_max_deviation(omega, k.dtheta0, k.rate0), omega.min(axis=1), None
    s = k.s
    if scaled_form:
        mu, psi = np.linalg.eigh(mass * k.s_outer)
        _check_mass(elastic, k, mass, rigid_q, mu)
        return _deviations_scaled(k, mu, psi, method)
    mu, psi = np.linalg.eigh(mass * s[:, None] * s[None, :])  # solve_modes's operations
    _check_mass(elastic, k, mass, rigid_q, mu)
    solution = _modes_from_scaled(s, mu, psi)
    if method == "modal":
        a, b = modal_coordinates(solution, mass, k.dtheta0, k.rate0)
        modal = _ModalBound(solution.modes, np.hypot(a, b))
        dtheta = k.sign0 * modal.deviation()
    return dtheta, solution.omega_rad_s.min(axis=1), modal


def _deviations_scaled(
    k: _Kernel, mu: np.ndarray, psi: np.ndarray, method: str
) -> tuple[np.ndarray | None, np.ndarray, _ModalBound | None]:
    """:func:`_deviations` from S M S = Psi diag(mu) Psi^T (S = K^-1/2), modes not formed.

    With phi_n = S psi_n omega_n and mu_n = 1 / omega_n^2, S M = Psi diag(mu) Psi^T S^-1 gives
    a_n = phi_n^T M dtheta0 = psi_n . (dtheta0 / s) / omega_n and b_n = psi_n . (rate0 / s)
    / omega_n^2, so omega_n A_n = hypot(psi_n . (dtheta0 / s), sqrt(mu_n) psi_n . (rate0 /
    s)), and every bound is a sum over psi_n with these weights: two (N, n) products instead
    of forming the modes (N, n, n) and Phi^T M (two (N, n, n) products). It also does not
    amplify psi's rounding by |M| / mu_n as Phi^T M does: against 35-digit references it
    is ~5x closer on typical configurations, as close where two modes nearly cross.
    """
    omega_min = 1.0 / np.sqrt(mu[:, -1])
    if method != "modal":
        return None, omega_min, None
    uv = psi.swapaxes(1, 2) @ k.initial_over_s  # (N, n, 2): psi_n . (dtheta0, rate0) / s
    modal = _ModalBound(psi, np.hypot(uv[..., 0], uv[..., 1] * np.sqrt(mu)), k.s)
    return k.sign0 * modal.deviation(), omega_min, modal


@dataclass(frozen=True)
class _ModalBound:
    """The modal response bounds: dtheta_e <= scale_e sum_n |modes_en| amplitude_n and
    |e(t)| <= sum_n |J_pos diag(scale) modes_n| amplitude_n.

    Either the modes phi (N, n, n) or (n, n) with A_n = sqrt(a_n^2 + b_n^2) [rad] and no
    scale, or the eigenvectors psi of S M S with omega_n A_n and scale s = K^-1/2
    (:func:`_deviations_scaled`).
    """

    modes: np.ndarray
    amplitude: np.ndarray
    scale: np.ndarray | None = None

    def deviation(self) -> np.ndarray:
        """sum_n |phi_en| A_n [rad], shape (N, n) or (n,)."""
        bound = bound_from_amplitudes(self.modes, self.amplitude)
        return bound if self.scale is None else bound * self.scale

    def tool_error(self, jac_pos: np.ndarray) -> np.ndarray:
        """sum_n |J_pos phi_n| A_n [m] for jac_pos (N, 3, n) [m/rad], shape (N,)."""
        if self.scale is not None:
            jac_pos = jac_pos * self.scale
        return tool_bound_from_amplitudes(jac_pos, self.modes, self.amplitude)


def _error_bound(jac_pos: np.ndarray, modal: _ModalBound | None) -> np.ndarray:
    """Rigorous first-order bound of |e(t)| [m] per configuration, shape (N,):
    sum_n |J_pos phi_n| sqrt(a_n^2 + b_n^2) (as ``Analysis.error_bound_m``); NaN unless modal.

    Args:
        jac_pos: Linear rows of the elastic Jacobian, shape (N, 3, n_e) [m/rad].
        modal: The modal bounds from :func:`_deviations`.
    """
    if modal is None:
        return np.full(len(jac_pos), np.nan)
    return modal.tool_error(jac_pos)


def _evaluate_block(
    elastic: ElasticModel,
    k: _Kernel,
    x: np.ndarray,
    method: str,
    load: np.ndarray,
    convention: str,
) -> dict[str, np.ndarray]:
    n = len(x)
    q_aug = k.configurations(x)
    given = k.given_inertia
    mass, pose0, jac = _kinematics_loop(k, q_aug, None if given is not None else convention)
    dtheta, omega_min, modal = _deviations(
        elastic, k, n, method, mass, lambda i: q_aug[i, k.q_index]
    )
    if method == "static":
        force = _gravity(k, q_aug) + np.einsum("nie,i->ne", jac[:, :3], load)
        dtheta = force / k.kappa
    assert dtheta is not None
    dtheta = np.broadcast_to(dtheta, (n, k.n_e))
    q_def = q_aug.copy()
    q_def[:, k.elastic_q_index] = k.scale * dtheta
    pose1 = _deflected_loop(k, q_def)
    tool = pose0[:, :3, 3]
    error = pose1[:, :3, 3] - tool
    relative = np.matmul(np.swapaxes(pose0[:, :3, :3], 1, 2), pose1[:, :3, :3])
    contribution = np.linalg.norm(jac[:, :3] * dtheta[:, None, :], axis=1)
    return {
        "tool_x_m": tool[:, 0].copy(),
        "tool_y_m": tool[:, 1].copy(),
        "tool_z_m": tool[:, 2].copy(),
        "error_x_m": error[:, 0].copy(),
        "error_y_m": error[:, 1].copy(),
        "error_z_m": error[:, 2].copy(),
        "error_norm_m": np.linalg.norm(error, axis=1),
        "error_bound_m": _error_bound(jac[:, :3], modal),
        "rotation_error_rad": log3_norm(relative),
        "omega_min_rad_s": np.asarray(omega_min, dtype=float),
        "dominant_element": dominant_index(contribution).astype(np.int32),
    }


def _evaluate_block_numpy(
    elastic: ElasticModel,
    k: _Kernel,
    x: np.ndarray,
    method: str,
    load: np.ndarray,
) -> dict[str, np.ndarray]:
    """As :func:`_evaluate_block` with the vectorised kernel (:mod:`.vectorized`)."""
    vector = k.vector
    assert vector is not None
    n = len(x)
    state = vector.nominal(x, mass=k.given_inertia is None, gravity=method == "static")
    robot = elastic.robot
    dtheta, omega_min, modal = _deviations(
        elastic,
        k,
        n,
        method,
        state.get("mass"),
        lambda i: robot.q_from_positions(x[i]),
        scaled_form=True,
    )
    jac = state["jac"]  # (n_e, 3, N)
    if method == "static":
        dtheta = (state["gravity"] + np.einsum("eid,i->de", jac, load)) / k.kappa
    assert dtheta is not None
    error, angle = vector.deflect(state, dtheta)
    lever = np.sqrt(np.einsum("eid,eid->de", jac, jac))  # (N, n_e): |J_e|
    contribution = lever * np.abs(dtheta)
    tool = state["tool_p"]
    return {
        "tool_x_m": tool[0].copy(),
        "tool_y_m": tool[1].copy(),
        "tool_z_m": tool[2].copy(),
        "error_x_m": error[0].copy(),
        "error_y_m": error[1].copy(),
        "error_z_m": error[2].copy(),
        "error_norm_m": np.sqrt(error[0] ** 2 + error[1] ** 2 + error[2] ** 2),
        "error_bound_m": (
            np.full(n, np.nan)
            if modal is None  # else J_pos as (N, 3, n_e), contiguous for the matmul
            else modal.tool_error(np.ascontiguousarray(np.transpose(jac, (2, 1, 0))))
        ),
        "rotation_error_rad": angle,
        "omega_min_rad_s": np.asarray(omega_min, dtype=float),
        "dominant_element": dominant_index(contribution).astype(np.int32),
    }


# -- the chunk evaluator of railflex.errormap ------------------------------------------------

_LOCAL = threading.local()


@dataclass(frozen=True)
class PhysicsEvaluator:
    """Chunk evaluator of :mod:`railflex.errormap`: :func:`evaluate_batch` on each chunk.

    Picklable: it holds the robot's source (name or URDF path, rail, travel, tool) and the
    :class:`ComplianceSpec`; each process loads the robot and builds the elastic model once,
    on first use.

    Attributes:
        robot: URDF path or catalogue name.
        spec: The compliance elements.
        method: ``paper``, ``modal`` or ``static``.
        rail: Rail axis ``x``, ``y``, ``z`` or None.
        travel_m: Rail travel (min, max) [m].
        tool: Tool frame, or None for the default.
        package_dirs: Extra folders for ``package://`` meshes.
        load_n: Tool force [N] for ``static``, world axes, or None.
        convention: crba convention (``world`` or ``local``, see :func:`evaluate_batch`).
        element_names: True to return ``dominant_element`` as the element's name (string
            column, as :data:`railflex.errormap.PHYSICS_COLUMNS`), False for its index (int32).
        kernel: ``loop`` or ``numpy`` (see :func:`evaluate_batch`).
    """

    robot: str
    spec: ComplianceSpec
    method: str = "modal"
    rail: str | None = None
    travel_m: tuple[float, float] = (0.0, 1.0)
    tool: str | None = None
    package_dirs: tuple[str, ...] = ()
    load_n: tuple[float, float, float] | None = None
    convention: str = "local"
    element_names: bool = True
    kernel: str = "numpy"
    _cache_key: tuple[Any, ...] = field(init=False, repr=False, compare=False, default=())
    #: Each thread builds its own robot and Pinocchio data, and numpy/LAPACK release the GIL:
    #: the map runner may evaluate chunks on threads (no pickling of chunks and results).
    thread_safe: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise RailflexError(
                f"unknown method {self.method!r}; choose one of {', '.join(METHODS)}"
            )
        if self.kernel not in KERNELS:
            raise RailflexError(f"unknown kernel {self.kernel!r}; choose {' or '.join(KERNELS)}")
        key = (
            self.robot,
            self.rail,
            tuple(self.travel_m),
            self.tool,
            tuple(self.package_dirs),
            self.spec,
        )
        object.__setattr__(self, "_cache_key", key)

    def __getstate__(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "_cache_key"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)
        self.__post_init__()

    def elastic_model(self) -> ElasticModel:
        """The robot and its elastic model, built once per process and thread."""
        cache: dict[Any, ElasticModel] | None = getattr(_LOCAL, "models", None)
        if cache is None:
            cache = _LOCAL.models = {}
        elastic = cache.get(self._cache_key)
        if elastic is None:
            from railflex.compliance.elastic_model import ElasticModel
            from railflex.robot import load_robot

            robot = load_robot(
                self.robot,
                rail=self.rail,
                travel_m=(float(self.travel_m[0]), float(self.travel_m[1])),
                tool=self.tool,
                package_dirs=list(self.package_dirs),
            )
            elastic = cache[self._cache_key] = ElasticModel(robot, self.spec)
        return elastic

    def columns(self) -> list[tuple[str, pa.DataType]]:
        import pyarrow as pa

        out = [(name, pa.float64()) for name in BATCH_COLUMNS[:-1]]
        out.append(("dominant_element", pa.string() if self.element_names else pa.int32()))
        return out

    def fingerprint(self) -> dict[str, Any]:
        """JSON-able identity of the settings (for resuming a map)."""
        from dataclasses import asdict

        state = self.__getstate__()
        state["spec"] = asdict(self.spec)
        return state

    def __call__(self, positions: np.ndarray) -> dict[str, np.ndarray]:
        elastic = self.elastic_model()
        out = evaluate_batch(
            elastic,
            positions,
            self.method,
            self.load_n,
            self.convention,
            self.kernel,
        )
        if self.element_names:
            names = np.array(elastic.spec.names, dtype=object)
            out["dominant_element"] = names[out["dominant_element"]]
        return out


def evaluator_from_args(args: argparse.Namespace, robot: Any = None) -> PhysicsEvaluator:
    """The :class:`PhysicsEvaluator` of parsed command-line options.

    Reads what :func:`railflex.cli.common.add_robot_arguments` and
    :func:`~railflex.cli.common.add_compliance_arguments` define (``robot``, ``rail``,
    ``travel``, ``tool``, ``compliance``, ``method``, ``inertia``, ``radius``,
    ``initial_tip``, ``initial_angle``; missing ones take their defaults), ``load``
    (``FX,FY,FZ`` [N]) and ``kernel`` (``loop`` or ``numpy``) when present. ``robot`` is the
    loaded Robot, if the caller has it.
    """
    from pathlib import Path

    from railflex.cli.common import elastic_from_args, parse_load, parse_range, robot_from_args

    defaults = {
        "robot": "rail_arm",
        "rail": None,
        "travel": "0:1",
        "tool": None,
        "compliance": None,
        "method": "modal",
        "inertia": "spec",
        "radius": None,
        "initial_tip": None,
        "initial_angle": None,
        "load": None,
        "kernel": "numpy",
    }
    full = argparse.Namespace(**{k: getattr(args, k, v) for k, v in defaults.items()})
    if robot is None:
        robot = robot_from_args(full)
    elastic = elastic_from_args(full, robot)
    source = Path(str(full.robot)).expanduser()
    name = str(source.resolve()) if source.is_file() else str(full.robot)  # workers may cd
    force = parse_load(full.load, full.method)
    load = None if force is None else (float(force[0]), float(force[1]), float(force[2]))
    return PhysicsEvaluator(
        robot=name,
        spec=elastic.spec,
        method=full.method,
        rail=full.rail,
        travel_m=parse_range(full.travel, "--travel"),
        tool=full.tool or robot.tool_frame,
        load_n=load,
        kernel=full.kernel,
    )


# -- plugs for scripts/bench_map.py (--evaluator MODULE:FACTORY, --baseline MODULE:FUNC) ----


def map_evaluator(robot_spec: Any, method: str = "modal", **options: Any) -> PhysicsEvaluator:
    """The evaluator of a :class:`railflex.errormap.RobotSpec`, with the command line's
    default compliance (the bundled arm: ``paper`` preset for ``paper``, ``physical``
    otherwise; any other robot: ``auto``)."""
    lo, hi = robot_spec.travel_m
    args = argparse.Namespace(
        robot=robot_spec.robot,
        rail=robot_spec.rail,
        travel=f"{lo}:{hi}",
        tool=robot_spec.tool,
        method=method,
    )
    evaluator = evaluator_from_args(args)
    if robot_spec.package_dirs or options:
        from dataclasses import replace

        evaluator = replace(evaluator, package_dirs=tuple(robot_spec.package_dirs), **options)
    return evaluator


def paper_evaluator(robot_spec: Any) -> PhysicsEvaluator:
    return map_evaluator(robot_spec, "paper")


def modal_evaluator(robot_spec: Any) -> PhysicsEvaluator:
    return map_evaluator(robot_spec, "modal")


def static_evaluator(robot_spec: Any) -> PhysicsEvaluator:
    return map_evaluator(robot_spec, "static")


def paper_baseline(robot_spec: Any, positions: np.ndarray) -> np.ndarray:
    return plain_loop(map_evaluator(robot_spec, "paper").elastic_model(), positions, "paper")


def modal_baseline(robot_spec: Any, positions: np.ndarray) -> np.ndarray:
    return plain_loop(map_evaluator(robot_spec, "modal").elastic_model(), positions, "modal")


def static_baseline(robot_spec: Any, positions: np.ndarray) -> np.ndarray:
    return plain_loop(map_evaluator(robot_spec, "static").elastic_model(), positions, "static")


# -- benchmark ------------------------------------------------------------------------------


def plain_loop(elastic: ElasticModel, positions: np.ndarray, method: str) -> np.ndarray:
    """The baseline: per configuration crba, ``scipy.linalg.eigh(K, M)``, FK at q and at
    q + dtheta (paper: no eigensolve; static: gravity instead of the bound). Error norms [m]."""
    import scipy.linalg

    model, data, fid = elastic.model, elastic.model.createData(), elastic.tool_frame_id
    spec = elastic.spec
    kappa = spec.torsional_stiffness
    stiffness = np.diag(kappa)
    dtheta0, rate0 = spec.initial.vectors(spec.lengths_m)
    idx = elastic.elastic_index
    given = spec.given_inertia_kg_m2
    out = np.empty(len(positions))
    for i, x in enumerate(positions):
        q = elastic.embed(elastic.robot.q_from_positions(x))
        if method == "paper" and given is not None:
            dtheta = paper_max_deviation(paper_frequencies(kappa, given), dtheta0, rate0)
        else:
            if given is not None:
                mass = np.diag(given)
            else:
                mass = pin.crba(model, data, q)[np.ix_(idx, idx)] * np.outer(
                    elastic.scale, elastic.scale
                )
            if method == "paper":
                dtheta = paper_max_deviation(
                    paper_frequencies(kappa, np.diag(mass)), dtheta0, rate0
                )
            else:
                w, phi = scipy.linalg.eigh(stiffness, mass)
                if method == "modal":
                    a = phi.T @ mass @ dtheta0
                    b = phi.T @ mass @ rate0 / np.sqrt(w)
                    dtheta = np.abs(phi) @ np.hypot(a, b)
                else:
                    g = pin.computeGeneralizedGravity(model, data, q)
                    dtheta = -g[idx] * elastic.scale / kappa
        pin.framesForwardKinematics(model, data, q)
        p0 = data.oMf[fid].translation.copy()
        q1 = q.copy()
        q1[elastic.elastic_q_index] = elastic.scale * dtheta
        pin.framesForwardKinematics(model, data, q1)
        out[i] = np.linalg.norm(data.oMf[fid].translation - p0)
    return out


def _pool_rate(evaluator: PhysicsEvaluator, chunks: list[np.ndarray], workers: int) -> float:
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(evaluator, chunks[:workers]))  # warm up: load the robot in each worker
        start = time.perf_counter()
        list(pool.map(evaluator, chunks))
        elapsed = time.perf_counter() - start
    return sum(len(c) for c in chunks) / elapsed


def benchmark(
    evaluator: PhysicsEvaluator,
    n: int = 200_000,
    n_plain: int = 5_000,
    chunk: int = 20_000,
    workers: int = 2,
    seed: int = 0,
    plain: float | None = None,
) -> dict[str, float]:
    """Configurations per second: :func:`evaluate_batch` in one process and in a pool of
    ``workers`` processes, and the plain loop (:func:`plain_loop`) in one process (or
    ``plain``, a rate measured before on the same configurations)."""
    elastic = evaluator.elastic_model()
    robot = elastic.robot
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_limits, robot.upper_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    positions = rng.uniform(lo, hi, size=(n, robot.nv))
    evaluator(positions[:100])
    start = time.perf_counter()
    evaluator(positions[: max(chunk, 1)])
    single = min(chunk, n) / (time.perf_counter() - start)
    chunks = [positions[s : s + chunk] for s in range(0, n, chunk)]
    pooled = _pool_rate(evaluator, chunks, workers) if workers > 1 else single
    if plain is None:
        plain_loop(elastic, positions[:20], evaluator.method)  # warm up (imports scipy)
        start = time.perf_counter()
        plain_loop(elastic, positions[:n_plain], evaluator.method)
        plain = n_plain / (time.perf_counter() - start)
    return {
        "batch_1_process": single,
        f"batch_{workers}_processes": pooled,
        "plain_loop_1_process": plain,
        "ratio_1_process": single / plain,
        "cpu_count": float(os.cpu_count() or 1),
    }
