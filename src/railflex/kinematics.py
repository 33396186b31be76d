"""Forward kinematics and frame Jacobians (Pinocchio), for one configuration or a batch.

Jacobians are 6 x nv in ``LOCAL_WORLD_ALIGNED``: rows 0..2 the linear velocity of the frame
origin in world axes [m/s per unit joint rate], rows 3..5 the angular velocity [rad/s per unit].
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from railflex.exceptions import ConfigurationError, FrameNotFound

if TYPE_CHECKING:
    from railflex.robot import Robot


def _frame_id(model: pin.Model, frame: str | int) -> int:
    if isinstance(frame, (int, np.integer)):
        if not 0 <= frame < model.nframes:
            raise FrameNotFound(str(frame), [f.name for f in model.frames])
        return int(frame)
    if not model.existFrame(frame):
        raise FrameNotFound(frame, [f.name for f in model.frames])
    return int(model.getFrameId(frame))


def _check_q(model: pin.Model, q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape != (model.nq,):
        raise ConfigurationError(f"configuration must have shape ({model.nq},), got {q.shape}")
    return q


def frame_pose(model: pin.Model, data: pin.Data, q: np.ndarray, frame: str | int) -> pin.SE3:
    """Pose of ``frame`` in the world at configuration ``q`` (nq,), a copy [m]."""
    q = _check_q(model, q)
    fid = _frame_id(model, frame)
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[fid].copy()


def frame_jacobian(model: pin.Model, data: pin.Data, q: np.ndarray, frame: str | int) -> np.ndarray:
    """Frame Jacobian in LOCAL_WORLD_ALIGNED at ``q``, shape (6, nv)."""
    q = _check_q(model, q)
    fid = _frame_id(model, frame)
    return pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED).copy()


def frame_poses(
    model: pin.Model, data: pin.Data, qs: np.ndarray, frame: str | int
) -> tuple[np.ndarray, np.ndarray]:
    """Poses of ``frame`` for a batch of configurations ``qs`` (N, nq).

    Returns:
        positions (N, 3) [m] and rotation matrices (N, 3, 3).
    """
    qs = np.asarray(qs, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != model.nq:
        raise ConfigurationError(f"configurations must have shape (N, {model.nq}), got {qs.shape}")
    fid = _frame_id(model, frame)
    positions = np.empty((len(qs), 3))
    rotations = np.empty((len(qs), 3, 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[fid]
        positions[i] = placement.translation
        rotations[i] = placement.rotation
    return positions, rotations


def frame_jacobians(
    model: pin.Model, data: pin.Data, qs: np.ndarray, frame: str | int
) -> np.ndarray:
    """Frame Jacobians in LOCAL_WORLD_ALIGNED for a batch ``qs`` (N, nq), shape (N, 6, nv)."""
    qs = np.asarray(qs, dtype=float)
    if qs.ndim != 2 or qs.shape[1] != model.nq:
        raise ConfigurationError(f"configurations must have shape (N, {model.nq}), got {qs.shape}")
    fid = _frame_id(model, frame)
    out = np.empty((len(qs), 6, model.nv))
    for i, q in enumerate(qs):
        out[i] = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return out


def tool_pose(robot: Robot, q: np.ndarray) -> pin.SE3:
    """Pose of the robot's tool frame in the world at ``q`` (nq,)."""
    return frame_pose(robot.model, robot.data, q, robot.tool_frame)


def tool_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Tool-frame Jacobian (6, nv) in LOCAL_WORLD_ALIGNED at ``q``."""
    return frame_jacobian(robot.model, robot.data, q, robot.tool_frame)


def tool_poses(robot: Robot, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool positions (N, 3) [m] and rotations (N, 3, 3) for configurations (N, nq)."""
    return frame_poses(robot.model, robot.data, qs, robot.tool_frame)


def tool_jacobians(robot: Robot, qs: np.ndarray) -> np.ndarray:
    """Tool-frame Jacobians (N, 6, nv) for configurations (N, nq)."""
    return frame_jacobians(robot.model, robot.data, qs, robot.tool_frame)
