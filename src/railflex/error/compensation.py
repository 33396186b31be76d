"""Deflection compensation: the joint command whose deflected tool pose is the planned one.

For a target q_t (joint positions) the planned tool pose is the nominal one, T* = p(q_t, 0).
Under gravity, the spec's payload and a tool load W the arm deflects by the static
dtheta(q) = K^-1 (g_e(q) + J_e(q)^T W) (:func:`railflex.error.analysis.static_force`), so a
command q lands the tool at p(q, dtheta(q)) (exact forward kinematics of the augmented
model). :func:`compensate` solves p(q_cmd, dtheta(q_cmd)) = T* by Gauss-Newton:

- the task is the position and, when the robot has at least 6 joints, the orientation
  (6 rows; else the 3 position rows): r = (p - p*, log3(R R*^T)), world axes [m, rad];
- the Jacobian is that of the deflected pose with dtheta frozen at its current value,
  J = d p(q, dtheta) / dq (Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobian of the augmented
  model at (q, dtheta), the actuated columns); it leaves out J_e d(dtheta)/dq, a term of the
  order of the compliance, so the iteration converges linearly with a rate of that order;
- the step is the least-norm one, dq = -pinv(J) r, or with per-joint weights w the weighted
  least-norm one, dq = -W^-1/2 pinv(J W^-1/2) r (minimises sum w_i dq_i^2 among the exact
  steps: a heavier joint moves less), which resolves a rail's redundancy;
- it stops when |p - p*| <= ``tol_m`` and |log3| <= ``tol_rad`` (default 1e-12 m and
  1e-12 rad), or after ``max_iterations`` steps (the row is then reported not converged).

A command outside a joint limit is kept as computed and named (:attr:`Compensation.outside`),
never clipped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from railflex.compliance.elastic_model import ElasticModel
from railflex.error.analysis import static_force
from railflex.error.load import check_load
from railflex.exceptions import ConfigurationError, ParameterError

#: Default convergence tolerances: position [m] and orientation [rad].
TOL_M = 1e-12
TOL_RAD = 1e-12
#: Default largest number of Gauss-Newton steps per target.
MAX_ITERATIONS = 30


def pose_residual(pose: pin.SE3, target: pin.SE3) -> np.ndarray:
    """(p - p*, log3(R R*^T)), shape (6,) [m, rad], world axes."""
    return np.concatenate(
        [pose.translation - target.translation, pin.log3(pose.rotation @ target.rotation.T)]
    )


def check_weights(weights: Any, names: Sequence[str]) -> np.ndarray:
    """``weights`` as one finite number > 0 per joint of ``names`` [-].

    Raises:
        ParameterError: The wrong count, or a weight not finite and > 0.
    """
    w = np.asarray(weights, dtype=float)
    if w.shape != (len(names),):
        raise ParameterError(
            f"the weights must be one per joint ({', '.join(names)}): {len(names)} numbers, "
            f"got {w.size}"
        )
    bad = [n for n, v in zip(names, w, strict=True) if not (np.isfinite(v) and v > 0)]
    if bad:
        raise ParameterError(
            f"the weight of joint {bad[0]!r} must be a finite number > 0, got "
            f"{float(w[list(names).index(bad[0])])!r}"
        )
    return w


@dataclass(frozen=True)
class Compensation:
    """Corrected commands for N targets (SI units).

    Attributes:
        joint_names: The actuated joints, model order (nv,).
        targets: The planned joint positions q_t, shape (N, nv) [rad or m].
        commands: The corrected commands q_cmd, shape (N, nv) [rad or m].
        error_before_m: |p(q_t, dtheta(q_t)) - p(q_t, 0)| per target, shape (N,) [m].
        error_after_m: |p(q_cmd, dtheta(q_cmd)) - p(q_t, 0)|, shape (N,) [m].
        rotation_before_rad: |log3| of the same before, shape (N,) [rad].
        rotation_after_rad: ... after, shape (N,) [rad].
        iterations: Gauss-Newton steps taken per target, shape (N,).
        converged: Whether the tolerances were met, shape (N,).
        outside: Per target, the first joint whose command leaves its limits, or "" (N,).
        orientation: Whether the task held the orientation (6 rows) or the position only.
        load: The tool load W, (3,) [N] or (6,) [N, N m], world axes at the tool origin.
    """

    joint_names: tuple[str, ...]
    targets: np.ndarray
    commands: np.ndarray
    error_before_m: np.ndarray
    error_after_m: np.ndarray
    rotation_before_rad: np.ndarray
    rotation_after_rad: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    outside: tuple[str, ...]
    orientation: bool
    load: np.ndarray

    def __len__(self) -> int:
        return len(self.targets)

    def failures(self) -> list[dict[str, Any]]:
        """The targets that did not converge or whose command leaves a joint limit: one dict
        per target, ``row`` (0-based), ``reason`` (``not_converged``, ``outside_limits`` or
        both, comma-separated), ``joint`` (the joint outside its limits, or None) and
        ``error_after_m`` [m]."""
        out = []
        for i in range(len(self)):
            reasons = []
            if not self.converged[i]:
                reasons.append("not_converged")
            if self.outside[i]:
                reasons.append("outside_limits")
            if reasons:
                out.append(
                    {
                        "row": i,
                        "reason": ",".join(reasons),
                        "joint": self.outside[i] or None,
                        "error_after_m": float(self.error_after_m[i]),
                    }
                )
        return out

    def summary(self) -> dict[str, Any]:
        """``rows``, the max and RMS of the position error before and after [m], and
        ``not_converged`` (:meth:`failures`)."""

        def rms(x: np.ndarray) -> float:
            return float(np.sqrt(np.mean(x**2)))

        return {
            "rows": len(self),
            "error_before_max_m": float(self.error_before_m.max()),
            "error_after_max_m": float(self.error_after_m.max()),
            "error_before_rms_m": rms(self.error_before_m),
            "error_after_rms_m": rms(self.error_after_m),
            "not_converged": self.failures(),
        }


def compensate(
    elastic: ElasticModel,
    q_targets: np.ndarray,
    load: Sequence[float] | np.ndarray | None = None,
    weights: Sequence[float] | np.ndarray | None = None,
    tol_m: float = TOL_M,
    tol_rad: float = TOL_RAD,
    max_iterations: int = MAX_ITERATIONS,
) -> Compensation:
    """The commands whose deflected tool pose is each target's nominal pose.

    Args:
        elastic: The robot and the compliance model the commands are computed with.
        q_targets: Planned joint positions, shape (N, nv) (or (nv,)) [rad or m], finite and
            within the joint limits.
        load: The tool load at the tool origin, world axes: a force (3,) [N] or a wrench (6,)
            [N, N m]; None for gravity (and the spec's payload) alone.
        weights: Per-joint weights (nv,) > 0 of the weighted least-norm step (default all 1:
            least norm; joints mix [rad] and [m], so a rail's weight sets its share).
        tol_m: Position tolerance [m].
        tol_rad: Orientation tolerance [rad] (used when the task holds the orientation).
        max_iterations: Largest number of steps per target.

    Raises:
        ConfigurationError: A target of the wrong size, not finite or outside the limits.
        ParameterError: A bad load or weights.
    """
    robot = elastic.robot
    names = robot.joint_names
    targets = np.atleast_2d(np.asarray(q_targets, dtype=float))
    if targets.ndim != 2 or targets.shape[1] != robot.nv:
        raise ConfigurationError(
            f"the targets must have one column per joint ({', '.join(names)}), got shape "
            f"{np.shape(q_targets)}"
        )
    for i, row in enumerate(targets):
        try:
            robot.q_from_positions(row)
            robot.check_within_limits(row)
        except ConfigurationError as exc:
            raise ConfigurationError(f"target row {i}: {exc}") from None
    wrench = np.zeros(3) if load is None else check_load(load)
    w = np.ones(robot.nv) if weights is None else check_weights(weights, names)
    scale = 1.0 / np.sqrt(w)
    orientation = robot.nv >= 6
    rows = 6 if orientation else 3
    lo, hi = robot.lower_limits, robot.upper_limits
    n = len(targets)
    kappa = elastic.spec.torsional_stiffness
    model, data, tool = elastic.model, elastic.data, elastic.tool_frame_id
    planned = [elastic.tool_pose(robot.q_from_positions(t)) for t in targets]
    commands = targets.copy()
    before = np.zeros((n, 2))
    after = np.zeros((n, 2))
    iterations = np.zeros(n, dtype=int)
    converged = np.zeros(n, dtype=bool)
    active = np.ones(n, dtype=bool)
    for k in range(max_iterations + 1):  # all targets in step: one batched pinv per step
        index = np.flatnonzero(active)
        jac = np.empty((index.size, rows, robot.nv))
        residual = np.empty((index.size, rows))
        stepping = np.zeros(index.size, dtype=bool)
        for m, i in enumerate(index.tolist()):
            q = robot.q_from_positions(commands[i])
            q_aug = elastic.embed(q, static_force(elastic, q, wrench) / kappa)
            pin.framesForwardKinematics(model, data, q_aug)
            r = pose_residual(data.oMf[tool], planned[i])
            after[i] = np.linalg.norm(r[:3]), np.linalg.norm(r[3:])
            if k == 0:
                before[i] = after[i]
            if after[i, 0] <= tol_m and (not orientation or after[i, 1] <= tol_rad):
                converged[i] = True
            elif k < max_iterations:
                full = pin.computeFrameJacobian(model, data, q_aug, tool, pin.LOCAL_WORLD_ALIGNED)
                jac[m] = full[:rows, elastic.v_index]
                residual[m] = r[:rows]
                stepping[m] = True
        active[index[~stepping]] = False
        if not stepping.any():
            break
        pinv = np.linalg.pinv(jac[stepping] * scale)
        commands[index[stepping]] -= scale * np.einsum("nij,nj->ni", pinv, residual[stepping])
        iterations[index[stepping]] = k + 1
    outside = []
    for x in commands:
        bad = np.flatnonzero((x < lo) | (x > hi))
        outside.append(names[int(bad[0])] if bad.size else "")
    return Compensation(
        joint_names=tuple(names),
        targets=targets,
        commands=commands,
        error_before_m=before[:, 0],
        error_after_m=after[:, 0],
        rotation_before_rad=before[:, 1],
        rotation_after_rad=after[:, 1],
        iterations=iterations,
        converged=converged,
        outside=tuple(outside),
        orientation=orientation,
        load=wrench,
    )


def static_error(
    elastic: ElasticModel,
    commands: np.ndarray,
    targets: np.ndarray,
    load: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The tool's error on ``elastic`` (e.g. the truth) when it is sent ``commands``:
    (|p(q_cmd, dtheta(q_cmd)) - p(q_t, 0)| (N,) [m], the rotation's |log3| (N,) [rad]),
    for commands and targets of shape (N, nv) [rad or m]; ``commands = targets`` gives the
    uncompensated static error."""
    robot = elastic.robot
    wrench = np.zeros(3) if load is None else check_load(load)
    commands = np.atleast_2d(np.asarray(commands, dtype=float))
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    kappa = elastic.spec.torsional_stiffness
    out = np.empty((len(commands), 2))
    for i, (command, target) in enumerate(zip(commands, targets, strict=True)):
        nominal = elastic.tool_pose(robot.q_from_positions(target))
        q = robot.q_from_positions(command)
        deflected = elastic.tool_pose(q, static_force(elastic, q, wrench) / kappa)
        r = pose_residual(deflected, nominal)
        out[i] = np.linalg.norm(r[:3]), np.linalg.norm(r[3:])
    return out[:, 0], out[:, 1]
