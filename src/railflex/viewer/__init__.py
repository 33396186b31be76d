"""Browser 3D view (meshcat): the nominal robot, its deflected ghost, the tool error, error maps.

The viewer draws what it is given (it imports nothing from :mod:`railflex.compliance`):

- :class:`DrawnRobot`: a robot (model and visual geometry) drawn at a configuration;
- :func:`exaggerate`, :func:`auto_exaggeration`: the deflection multiplied by a factor to be seen;
- :class:`SceneView`: the scene, served live by a meshcat server or written as a standalone page;
- :func:`move_frames`, :func:`move_scene`, :func:`write_move_html`: a rail move's time series
  played on the robot and its ghost.

The modules, one concept each: ``scene`` (SceneView), ``drawn_robot``, ``exaggeration``,
``geometry`` (robot geometry as meshcat meshes and materials), ``annotations`` (tool error arrow,
floor grid), ``camera``, ``colors``, ``html_export`` (offline recording, the page, its legend),
``server`` (the meshcat server process and its signals), ``move_animation`` (a move's frames),
``checks``.

Importing this package is cheap: meshcat is imported when an entry point that needs it is first
used (``from railflex.viewer import SceneView``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from railflex.exceptions import ViewerError
    from railflex.viewer.colors import (
        ARROW_RGBA,
        DEFAULT_GHOST_RGBA,
        DEFAULT_NOMINAL_RGBA,
        ColorScale,
    )
    from railflex.viewer.drawn_robot import DrawnRobot
    from railflex.viewer.exaggeration import (
        AUTO_EXAGGERATION_FRACTION,
        auto_exaggeration,
        exaggerate,
    )
    from railflex.viewer.html_export import check_writable
    from railflex.viewer.move_animation import MoveFrames, move_frames, move_scene, write_move_html
    from railflex.viewer.scene import SceneView

#: Where each entry point lives; imported on first use.
_HOMES = {
    "ARROW_RGBA": "railflex.viewer.colors",
    "AUTO_EXAGGERATION_FRACTION": "railflex.viewer.exaggeration",
    "DEFAULT_GHOST_RGBA": "railflex.viewer.colors",
    "DEFAULT_NOMINAL_RGBA": "railflex.viewer.colors",
    "ColorScale": "railflex.viewer.colors",
    "DrawnRobot": "railflex.viewer.drawn_robot",
    "MoveFrames": "railflex.viewer.move_animation",
    "SceneView": "railflex.viewer.scene",
    "ViewerError": "railflex.exceptions",
    "auto_exaggeration": "railflex.viewer.exaggeration",
    "check_writable": "railflex.viewer.html_export",
    "exaggerate": "railflex.viewer.exaggeration",
    "move_frames": "railflex.viewer.move_animation",
    "move_scene": "railflex.viewer.move_animation",
    "write_move_html": "railflex.viewer.move_animation",
}

__all__ = [
    "ARROW_RGBA",
    "AUTO_EXAGGERATION_FRACTION",
    "DEFAULT_GHOST_RGBA",
    "DEFAULT_NOMINAL_RGBA",
    "ColorScale",
    "DrawnRobot",
    "MoveFrames",
    "SceneView",
    "ViewerError",
    "auto_exaggeration",
    "check_writable",
    "exaggerate",
    "move_frames",
    "move_scene",
    "write_move_html",
]


if not TYPE_CHECKING:  # mypy sees the imports above, and no catch-all attribute

    def __getattr__(name: str) -> Any:
        home = _HOMES.get(name)
        if home is None:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home), name)
        globals()[name] = value
        return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
