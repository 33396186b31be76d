"""Where railflex finds its bundled files and example-robot-data's robots."""

from __future__ import annotations

import sysconfig
from functools import cache
from pathlib import Path

from railflex.exceptions import RobotLoadError


@cache
def bundled_dir() -> Path:
    """Folder of the bundled URDFs and compliance presets.

    In a wheel they are installed as ``railflex/urdf``; in the source tree (editable install)
    they are the repository's top-level ``urdf/``.
    """
    here = Path(__file__).resolve().parent
    for candidate in (here / "urdf", here.parent.parent / "urdf"):
        if (candidate / "rail_arm.urdf").is_file():
            return candidate
    raise RobotLoadError(
        f"railflex's bundled URDFs are missing (looked in {here / 'urdf'} and "
        f"{here.parent.parent / 'urdf'}); reinstall railflex"
    )


def bundled_file(name: str) -> Path:
    """Path of one bundled file, e.g. ``rail_arm.urdf`` or ``rail_arm.paper.toml``."""
    return bundled_dir() / name


@cache
def robot_data_share_dir() -> Path | None:
    """The ``share`` folder that holds ``example-robot-data`` (for ``package://`` meshes).

    Found through ``sysconfig`` (purelib and platlib), never by splitting a module's path.
    Returns None when example-robot-data is not installed.
    """
    paths = sysconfig.get_paths()
    for key in ("purelib", "platlib"):
        share = Path(paths[key]) / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    return None
