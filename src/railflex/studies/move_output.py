"""A rail move written out: the time series as CSV and the profile with |e(t)| as a PNG.

The physics is :func:`railflex.error.move.rail_move`; this module only writes what it returns.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from railflex.error.move import MoveResult
from railflex.exceptions import OutputError
from railflex.studies.tables import write_columns

#: CSV columns, SI units in the names.
CSV_COLUMNS = (
    "t_s",
    "rail_m",
    "rail_velocity_m_s",
    "rail_acceleration_m_s2",
    "error_x_m",
    "error_y_m",
    "error_z_m",
    "error_norm_m",
    "rotation_error_rad",
)


def write_csv(result: MoveResult, path: str | Path) -> Path:
    """One row per sample (:data:`CSV_COLUMNS`): time from the move's start [s], the rail's
    position [m], velocity [m/s] and acceleration [m/s^2], the first-order tool error e_x, e_y,
    e_z and |e| [m] and the norm of the first-order rotation error [rad]."""
    values = (
        result.times_s,
        result.rail_m,
        result.rail_velocity_m_s,
        result.rail_acceleration_m_s2,
        result.error_m[:, 0],
        result.error_m[:, 1],
        result.error_m[:, 2],
        result.error_norm_m,
        np.linalg.norm(result.rotation_error_rad, axis=1),
    )
    return write_columns(path, dict(zip(CSV_COLUMNS, values, strict=True)))


def plot(result: MoveResult, path: str | Path, title: str = "") -> Path:
    """PNG: the rail's velocity [m/s] and acceleration [m/s^2] (top), |e(t)| [um] with the
    tolerance band, the move's end and the settling instant marked (bottom)."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise OutputError(f"cannot write {path}: the move plot is a PNG; name it FILE.png")
    from railflex.studies.plots import _figure, _save

    t_ms = result.times_s * 1e3
    end_ms = result.move_time_s * 1e3
    fig = _figure(10, 7)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t_ms, result.rail_velocity_m_s, color="C0", lw=1.2, label="velocity [m/s]")
    top.set_ylabel("velocity [m/s]", color="C0")
    twin = top.twinx()
    twin.plot(t_ms, result.rail_acceleration_m_s2, color="C1", lw=1.0, label="acceleration")
    twin.set_ylabel("acceleration [m/s²]", color="C1")
    top.grid(alpha=0.3)
    top.set_title(result.profile.describe(), fontsize=9)
    tolerance_um = result.tolerance_m * 1e6
    bottom.plot(t_ms, result.error_norm_m * 1e6, color="C3", lw=0.8, label="|e(t)| (first order)")
    bottom.axhspan(
        0.0, tolerance_um, color="C2", alpha=0.15, label=f"tolerance {tolerance_um:g} µm"
    )
    bottom.axvline(end_ms, color="k", ls=":", lw=1, label="end of the move")
    settling = result.settling_time_s
    if np.isfinite(settling):
        bottom.axvline(
            end_ms + settling * 1e3,
            color="C2",
            ls="--",
            lw=1.2,
            label=f"settled after {settling * 1e3:.4g} ms",
        )
    else:
        bottom.text(
            0.99,
            0.95,
            "does not settle within the window",
            ha="right",
            va="top",
            transform=bottom.transAxes,
            fontsize=9,
        )
    bottom.set_ylabel("tool error [µm]")
    bottom.set_xlabel("time from the start of the move [ms]")
    bottom.legend(loc="upper right", fontsize=8)
    bottom.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return _save(fig, path)
