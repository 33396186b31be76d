"""Tests of railflex.viewer (meshcat scene of a nominal robot and its ghost); those of
``railflex view`` are in tests/cli/test_cli_view.py.

Scenes are exported as static HTML and rendered in headless Chromium; the screenshots are checked
for pixels of the nominal colour and of the ghost colour where the robot should be.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import textwrap
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from headless_chromium import run_chromium
from viewer_cases import RAIL_ARM_Q, write_map, zmqserver_children

from railflex.exceptions import (
    ConfigurationError,
    FrameNotFound,
    OutputError,
    ParameterError,
)
from railflex.robot import Robot, load_robot
from railflex.viewer import (
    DEFAULT_NOMINAL_RGBA,
    ColorScale,
    DrawnRobot,
    SceneView,
    ViewerError,
    exaggerate,
)

WIDTH, HEIGHT = 1280, 800
#: UR5 on an x rail (rail, pan, lift, elbow, wrist 1, 2, 3).
UR5_Q = np.array([0.4, 0.3, -1.2, 1.4, -1.5, -1.57, 0.0])
#: The ghost's joint offset, already "exaggerated" [rad]; the rail is left alone.
GHOST_OFFSET_RAD = 0.12


@pytest.fixture(scope="module")
def rail_arm() -> Robot:
    return load_robot("rail_arm")


@pytest.fixture(scope="module")
def ur5() -> Robot:
    return load_robot("ur5", rail="x")


def _poses(
    robot: Robot,
    positions: np.ndarray,
    offset: float = GHOST_OFFSET_RAD,
) -> tuple[DrawnRobot, DrawnRobot]:
    deflection = np.r_[0.0, np.full(robot.nv - 1, offset)]
    return (
        DrawnRobot.from_robot(robot, robot.q_from_positions(positions)),
        DrawnRobot.from_robot(robot, robot.q_from_positions(positions + deflection)),
    )


def _offline_view(
    robot: Robot,
    positions: np.ndarray = RAIL_ARM_Q,
    **kwargs: object,
) -> SceneView:
    nominal, ghost = _poses(robot, positions)
    kwargs.setdefault("exaggeration", 100.0)
    return SceneView(
        nominal, ghost, robot.tool_frame, robot.tool_frame, open_server=False, **kwargs
    )  # type: ignore[arg-type]


# -- rendering ------------------------------------------------------------------------------------


def _screenshot(html_path: Path, tmp_path: Path) -> np.ndarray:
    """Render ``html_path`` in headless Chromium; RGB image (HEIGHT, WIDTH, 3) in [0, 1]."""
    from PIL import Image

    png = tmp_path / f"{html_path.stem}.png"
    profile = tmp_path / f"chromium-profile-{html_path.stem}"
    done = run_chromium(
        html_path,
        profile,
        f"--screenshot={png}",
        f"--window-size={WIDTH},{HEIGHT}",
        needed_for="render the scene",
    )
    if not png.is_file():
        pytest.fail(f"chromium wrote no screenshot (exit {done.returncode}): {done.stderr[-2000:]}")
    return np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0


def _nominal_mask(
    image: np.ndarray,
    rgba: tuple[float, ...] = DEFAULT_NOMINAL_RGBA,
) -> np.ndarray:
    """Pixels of the nominal colour under any light: same channel ratios, not dark."""
    top = image.max(axis=2)
    ratios = image / np.maximum(top, 1e-6)[..., None]
    colour = np.asarray(rgba[:3]) / max(rgba[:3])
    return (np.abs(ratios - colour).max(axis=2) < 0.06) & (top > 0.25)


def _ghost_mask(image: np.ndarray) -> np.ndarray:
    """Pixels of the orange ghost blended over the background or the robot."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    green_to_red = g / np.maximum(r, 1e-6)
    return (r - b > 0.25) & (g > b) & (green_to_red > 0.3) & (green_to_red < 0.85)


def _central(mask: np.ndarray) -> np.ndarray:
    """The mask inside the central region (leaves out the legend and meshcat's controls)."""
    out = np.zeros_like(mask)
    out[int(0.1 * HEIGHT) : int(0.95 * HEIGHT), int(0.15 * WIDTH) : int(0.85 * WIDTH)] = True
    return mask & out


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())


def _assert_robot_and_ghost(image: np.ndarray, min_nominal: int, min_ghost: int) -> None:
    nominal, ghost = _nominal_mask(image), _ghost_mask(image)
    n_nominal, n_ghost = int(_central(nominal).sum()), int(_central(ghost).sum())
    assert n_nominal > min_nominal, f"only {n_nominal} pixels of the nominal colour"
    assert n_ghost > min_ghost, f"only {n_ghost} pixels of the ghost colour"
    # Nearly all of each robot lies in the central region: the camera frames them.
    assert n_nominal > 0.97 * nominal.sum() - 400, (n_nominal, int(nominal.sum()))
    assert n_ghost > 0.97 * ghost.sum() - 400, (n_ghost, int(ghost.sum()))
    # The robots fill a good part of the frame.
    x0, x1, y0, y1 = _bbox(_central(nominal))
    assert x1 - x0 > 0.2 * WIDTH and y1 - y0 > 0.3 * HEIGHT, (x0, x1, y0, y1)
    # The ghost is next to the nominal robot: its pixels lie in the nominal box, widened a bit.
    gy, gx = np.nonzero(_central(ghost))
    margin = 0.08 * WIDTH
    inside = (gx > x0 - margin) & (gx < x1 + margin) & (gy > y0 - margin) & (gy < y1 + margin)
    assert inside.mean() > 0.95, f"{inside.mean():.1%} of the ghost is near the nominal robot"


def test_rail_arm_scene_renders_robot_and_ghost(rail_arm: Robot, tmp_path: Path) -> None:
    view = _offline_view(rail_arm)
    page = view.write_html(tmp_path / "rail_arm.html")
    assert page.stat().st_size > 100_000
    image = _screenshot(page, tmp_path)
    _assert_robot_and_ghost(image, min_nominal=15_000, min_ghost=2_000)


@pytest.mark.slow
def test_ur5_on_rail_scene_renders_robot_and_ghost(ur5: Robot, tmp_path: Path) -> None:
    view = _offline_view(ur5, UR5_Q)
    page = view.write_html(tmp_path / "ur5.html")
    image = _screenshot(page, tmp_path)
    # meshcat ignores colours of DAE meshes; our meshes must carry the nominal and ghost colours.
    _assert_robot_and_ghost(image, min_nominal=15_000, min_ghost=5_000)


def test_ghost_at_nominal_pose_is_hidden_by_the_solid_robot(
    rail_arm: Robot, tmp_path: Path
) -> None:
    nominal, _ = _poses(rail_arm, RAIL_ARM_Q)
    view = SceneView(nominal, nominal, "tool", "tool", exaggeration=1.0, open_server=False)
    image = _screenshot(view.write_html(tmp_path / "same.html"), tmp_path)
    assert _central(_nominal_mask(image)).sum() > 15_000
    assert _central(_ghost_mask(image)).sum() < 600  # the x axis of meshcat's axes only


def test_point_cloud_renders_with_colour_scale(rail_arm: Robot, tmp_path: Path) -> None:
    view = _offline_view(rail_arm)
    rng = np.random.default_rng(3)
    points = rng.uniform([0.0, -0.6, 0.0], [1.0, 0.6, 1.0], size=(800, 3))
    values = 1e-6 * (5.0 + 40.0 * points[:, 0])  # 5 to 45 um, growing along x
    scale = view.show_point_cloud(points, values)
    assert scale.count == 800
    np.testing.assert_allclose(
        [scale.min_um, scale.max_um], [1e6 * values.min(), 1e6 * values.max()], rtol=1e-12
    )
    assert f"{scale.min_um:.4g} µm" in scale.text and f"{scale.max_um:.4g} µm" in scale.text
    page = view.static_html()
    assert "railflex-legend" in page and "error map (800 points, viridis)" in page
    path = tmp_path / "cloud.html"
    path.write_text(page)
    image = _screenshot(path, tmp_path)
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    yellow = (r > 0.75) & (g > 0.75) & (b < 0.35)  # viridis' high end
    purple = (r > 0.2) & (r < 0.45) & (g < 0.2) & (b > 0.3) & (b < 0.55)  # its low end
    assert _central(yellow).sum() > 100 and _central(purple).sum() > 100


# -- scene content without a browser --------------------------------------------------------------


def test_tool_error_is_drawn_displacement_over_scale(rail_arm: Robot) -> None:
    view = _offline_view(rail_arm, exaggeration=250.0)
    p_nominal, p_ghost = view.tool_points_m()
    np.testing.assert_allclose(view.tool_displacement_m, p_ghost - p_nominal, atol=1e-15)
    np.testing.assert_allclose(view.tool_error_m, (p_ghost - p_nominal) / 250.0, atol=1e-15)
    assert np.linalg.norm(view.tool_displacement_m) > 0.01
    np.testing.assert_allclose(view.show_error_arrow(), p_ghost - p_nominal, atol=1e-15)


def test_set_ghost_q_moves_ghost_and_arrow(rail_arm: Robot) -> None:
    view = _offline_view(rail_arm)
    nominal_q = rail_arm.q_from_positions(RAIL_ARM_Q)
    view.set_ghost_q(nominal_q)
    np.testing.assert_allclose(view.tool_displacement_m, np.zeros(3), atol=1e-12)
    with pytest.raises(ConfigurationError, match=r"shape \(7,\)"):
        view.set_ghost_q(np.zeros(3))


def test_animation_is_part_of_static_html(rail_arm: Robot) -> None:
    view = _offline_view(rail_arm)
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    qs = np.linspace(nominal.q, ghost.q, 12)
    before = len(view.static_html(legend=False))
    view.animate(qs, dt_s=0.05, nominal_qs=np.repeat(nominal.q[None], 12, axis=0))
    assert len(view.static_html(legend=False)) > before + 1000
    with pytest.raises(ParameterError, match="dt_s"):
        view.animate(qs, dt_s=0.0)
    with pytest.raises(ConfigurationError, match="ghost_qs"):
        view.animate(qs[:, :3], dt_s=0.1)
    with pytest.raises(ConfigurationError, match="nominal_qs has 2"):
        view.animate(qs, dt_s=0.1, nominal_qs=qs[:2])


def test_ghost_of_another_model_with_its_own_tool_frame(rail_arm: Robot, ur5: Robot) -> None:
    """The ghost may be a different model (the compliance layer's augmented model)."""
    view = SceneView(
        DrawnRobot.from_robot(rail_arm),
        DrawnRobot.from_robot(ur5),
        "tool",
        "tool0",
        exaggeration=10.0,
        open_server=False,
    )
    _, p_ghost = view.tool_points_m()
    from railflex.kinematics import tool_pose

    np.testing.assert_allclose(
        p_ghost, tool_pose(ur5, DrawnRobot.from_robot(ur5).q).translation, atol=1e-12
    )


def test_exaggerate_scales_the_deflection(rail_arm: Robot) -> None:
    rng = np.random.default_rng(7)
    q_rest = rail_arm.q_from_positions(RAIL_ARM_Q)
    q_deflected = q_rest + 1e-4 * rng.standard_normal(rail_arm.nq)
    np.testing.assert_allclose(
        exaggerate(rail_arm.model, q_rest, q_deflected, 1.0), q_deflected, atol=1e-15
    )
    np.testing.assert_allclose(
        exaggerate(rail_arm.model, q_rest, q_deflected, 300.0),
        q_rest + 300.0 * (q_deflected - q_rest),
        rtol=0,
        atol=1e-12,
    )
    with pytest.raises(ParameterError, match="exaggeration"):
        exaggerate(rail_arm.model, q_rest, q_deflected, -1.0)


def test_color_scale_text_and_gradient() -> None:
    scale = ColorScale("viridis", 2e-6, 3.5e-5, 10)
    assert scale.text.endswith("2 µm (#440154) to 35 µm (#fde725)")
    assert scale.css_gradient().startswith("linear-gradient(to right, #440154")


# -- bad inputs -----------------------------------------------------------------------------------


@pytest.mark.parametrize("exaggeration", [0.0, -2.0, float("nan"), float("inf"), "big"])
def test_non_positive_exaggeration_is_an_error(rail_arm: Robot, exaggeration: object) -> None:
    with pytest.raises(ParameterError, match="exaggeration must be"):
        _offline_view(rail_arm, exaggeration=exaggeration)


@pytest.mark.parametrize("rgba", [(1.0, 0.0, 0.0), (1.0, 0.0, 0.0, 1.5), "red"])
def test_bad_colour_is_an_error(rail_arm: Robot, rgba: object) -> None:
    with pytest.raises(ParameterError, match="ghost_rgba"):
        _offline_view(rail_arm, ghost_rgba=rgba)


def test_bad_configuration_and_frame_are_errors(rail_arm: Robot) -> None:
    with pytest.raises(ConfigurationError, match=r"DrawnRobot.q must have shape \(7,\)"):
        DrawnRobot(rail_arm.model, rail_arm.visual_model, np.zeros(6))
    with pytest.raises(ConfigurationError, match="finite"):
        DrawnRobot(rail_arm.model, rail_arm.visual_model, np.full(7, np.nan))
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    with pytest.raises(FrameNotFound, match=r"'flange'.*tool"):
        SceneView(nominal, ghost, "tool", "flange", exaggeration=1.0, open_server=False)


def test_bad_point_clouds_are_errors(rail_arm: Robot) -> None:
    view = _offline_view(rail_arm)
    points = np.zeros((5, 3))
    with pytest.raises(ParameterError, match=r"shape \(N, 3\)"):
        view.show_point_cloud(np.zeros((5, 2)), np.zeros(5))
    with pytest.raises(ParameterError, match=r"values must have shape \(5,\)"):
        view.show_point_cloud(points, np.zeros(4))
    with pytest.raises(ParameterError, match="not finite"):
        view.show_point_cloud(points, np.array([0, 1, np.nan, 2, 3.0]))
    with pytest.raises(ParameterError, match="unknown colormap 'rainbowish'"):
        view.show_point_cloud(points, np.zeros(5), colormap="rainbowish")


def test_unwritable_html_path_is_an_error_naming_it(rail_arm: Robot, tmp_path: Path) -> None:
    view = _offline_view(rail_arm)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for path in (tmp_path / "missing" / "view.html", tmp_path, a_file / "view.html"):
        with pytest.raises(OutputError, match=f"cannot write the HTML view to {path}"):
            view.write_html(path)


def test_offline_view_has_no_url(rail_arm: Robot) -> None:
    view = _offline_view(rail_arm)
    assert view.server_pid is None
    with pytest.raises(ViewerError, match="no server"):
        _ = view.url
    view.close()
    with pytest.raises(ViewerError, match="closed"):
        view.static_html()


# -- server life cycle ----------------------------------------------------------------------------


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its parent counts as ended)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_server_life_cycle(rail_arm: Robot) -> None:
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    before = set(zmqserver_children())
    view = SceneView(nominal, ghost, "tool", "tool", exaggeration=100.0)
    try:
        pid = view.server_pid
        assert pid in zmqserver_children()
        assert view.url.startswith("http://127.0.0.1:") and view.url.endswith("/static/")
        with urllib.request.urlopen(view.url, timeout=10) as page:
            assert page.status == 200 and b"meshcat" in page.read().lower()
        html = view.static_html()  # from the server's scene tree
        assert "railflex-legend" in html and len(html) > 100_000
        view.set_ghost_q(nominal.q)
        view.show_point_cloud(np.array([[0.0, 0.0, 0.5], [0.5, 0.0, 0.5]]), np.array([1e-6, 2e-6]))
    finally:
        view.close()
    assert not _alive(pid)
    assert set(zmqserver_children()) <= before
    view.close()  # idempotent
    with pytest.raises(ViewerError, match="closed"):
        view.set_ghost_q(nominal.q)


def test_port_in_use_takes_the_next_and_says_so(rail_arm: Robot) -> None:
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    with (
        SceneView(nominal, ghost, "tool", "tool", exaggeration=1.0) as first,
        SceneView(nominal, ghost, "tool", "tool", exaggeration=1.0) as second,
    ):
        assert first.url != second.url
        assert second.port_note is not None and "in use" in second.port_note
        taken = int(second.url.rsplit(":", 1)[1].split("/")[0])
        assert str(taken) in second.port_note
    assert first.server_pid is None or not _alive(first.server_pid)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_zmq_url_in_use_is_an_error(rail_arm: Robot) -> None:
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        url = f"tcp://127.0.0.1:{busy.getsockname()[1]}"
        before = set(zmqserver_children())
        with pytest.raises(ViewerError, match=f"cannot start the meshcat server on {url}.*in use"):
            SceneView(nominal, ghost, "tool", "tool", exaggeration=1.0, zmq_url=url)
    assert set(zmqserver_children()) <= before


def test_no_server_at_zmq_url_is_an_error(rail_arm: Robot) -> None:
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    url = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(ViewerError, match=f"no meshcat server answers at {url}"):
        SceneView(nominal, ghost, "tool", "tool", exaggeration=1.0, open_server=False, zmq_url=url)


def test_drawing_into_a_running_server(rail_arm: Robot) -> None:
    nominal, ghost = _poses(rail_arm, RAIL_ARM_Q)
    with SceneView(nominal, ghost, "tool", "tool", exaggeration=1.0) as owner:
        zmq_url = owner._window.zmq_url  # type: ignore[union-attr]
        guest = SceneView(
            nominal, ghost, "tool", "tool", exaggeration=1.0, open_server=False, zmq_url=zmq_url
        )
        assert guest.url == owner.url and guest.server_pid is None
        guest.close()  # leaves the owner's server running
        assert owner.server_pid is not None and _alive(owner.server_pid)


_SIGTERM_SCRIPT = """
import time
import numpy as np
from railflex.robot import load_robot
from railflex.viewer import DrawnRobot, SceneView
robot = load_robot("rail_arm")
drawn = DrawnRobot.from_robot(robot)
view = SceneView(drawn, drawn, "tool", "tool", exaggeration=1.0)
print(view.server_pid, flush=True)
time.sleep(120)
"""


def test_sigterm_stops_the_server(tmp_path: Path) -> None:
    script = tmp_path / "serve.py"
    script.write_text(textwrap.dedent(_SIGTERM_SCRIPT))
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.strip().isdigit(), f"no server pid from the script: {line!r}"
        server = int(line)
        assert _alive(server)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 128 + signal.SIGTERM  # a normal exit through SystemExit
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    deadline = time.monotonic() + 10
    while _alive(server) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(server), "the meshcat server outlived the process that started it"


# -- the map reader of --map (railflex.errormap.summary.read_tool_errors) ------------------------


def test_map_reader_returns_the_finite_rows_in_order(tmp_path: Path) -> None:
    from railflex.errormap.summary import TOOL_ERROR_COLUMNS, read_tool_errors

    assert TOOL_ERROR_COLUMNS == ("tool_x_m", "tool_y_m", "tool_z_m", "error_norm_m")
    xyz = np.arange(15.0).reshape(5, 3) / 10
    error = np.array([1e-6, np.nan, 3e-6, 4e-6, 5e-6])
    xyz[3, 1] = np.inf
    source = write_map(
        tmp_path / "map.parquet",
        {"q1": np.zeros(5), **dict(zip(TOOL_ERROR_COLUMNS, [*xyz.T, error], strict=True))},
    )
    found = read_tool_errors(source)
    keep = [0, 2, 4]
    np.testing.assert_array_equal(found.positions_m, xyz[keep])
    np.testing.assert_array_equal(found.error_norm_m, error[keep])
    assert found.rows_left_out == 2


def test_map_reader_errors_name_the_file_and_the_columns(tmp_path: Path) -> None:
    from railflex.errormap.summary import read_tool_errors

    missing = tmp_path / "none.parquet"
    with pytest.raises(OutputError, match=f"error map {missing} does not exist"):
        read_tool_errors(missing)
    with pytest.raises(OutputError, match=f"error map {tmp_path} does not exist"):
        read_tool_errors(tmp_path)
    text = tmp_path / "text.parquet"
    text.write_text("hello")
    with pytest.raises(OutputError, match=f"cannot read the error map {text} as parquet"):
        read_tool_errors(text)
    bad = write_map(tmp_path / "bad.parquet", {"x": [0.0], "tool_y_m": [0.0]})
    with pytest.raises(
        OutputError,
        match=r"lacks the column\(s\) tool_x_m, tool_z_m, error_norm_m; expected columns "
        r"tool_x_m, tool_y_m, tool_z_m, error_norm_m \[m\]; it has: x, tool_y_m",
    ):
        read_tool_errors(bad)
    names = ("tool_x_m", "tool_y_m", "tool_z_m", "error_norm_m")
    words = write_map(tmp_path / "words.parquet", {n: ["a"] for n in names})
    with pytest.raises(OutputError, match=f"cannot read the columns .* of {words} as numbers"):
        read_tool_errors(words)
    empty = write_map(tmp_path / "nan.parquet", {n: [np.nan] for n in names})
    with pytest.raises(OutputError, match=f"error map {empty} has no row with finite tool_x_m"):
        read_tool_errors(empty)


# -- the round exaggeration -----------------------------------------------------------------------


def _reach_m(robot: Robot) -> float:
    """Largest distance of a frame from the world origin at home, by Pinocchio directly."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_from_positions(robot.home_positions()))
    return max(float(np.linalg.norm(f.translation)) for f in data.oMf)


@pytest.mark.parametrize(
    ("raw", "expected"),
    [(37.0, 20.0), (740.0, 500.0), (1.3, 1.0), (0.3, 0.2), (9.9, 5.0), (0.011, 0.01)],
)
def test_auto_exaggeration_rounds_down_to_1_2_or_5(
    rail_arm: Robot, raw: float, expected: float
) -> None:
    from railflex.viewer import AUTO_EXAGGERATION_FRACTION, auto_exaggeration

    error_m = AUTO_EXAGGERATION_FRACTION * _reach_m(rail_arm) / raw
    assert auto_exaggeration(rail_arm, error_m) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("error_m", [0.0, -1e-6, float("nan"), float("inf")])
def test_auto_exaggeration_of_no_error_is_1(rail_arm: Robot, error_m: float) -> None:
    from railflex.viewer import auto_exaggeration

    assert auto_exaggeration(rail_arm, error_m) == 1.0


# -- the package's layout -------------------------------------------------------------------------

SRC = Path(__file__).resolve().parent.parent / "src" / "railflex"


def _imported_modules(path: Path) -> set[str]:
    import ast

    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
    return found


@pytest.mark.parametrize(
    ("files", "forbidden"),
    [
        (
            "viewer/*.py",
            (
                "railflex.compliance",
                "railflex.methods",
                "railflex.error",
                "railflex.studies",
                "railflex.errormap",
                "railflex.cli",
            ),
        ),
        (
            "error/free_vibration.py",
            ("railflex.studies", "railflex.errormap", "railflex.viewer", "railflex.cli"),
        ),
        ("studies/vibration_output.py", ("railflex.cli", "railflex.viewer")),
    ],
)
def test_lower_layers_import_no_higher_one(files: str, forbidden: tuple[str, ...]) -> None:
    """The viewer draws what it is given; the physics writes no files."""
    paths = sorted(SRC.glob(files))
    assert paths
    for path in paths:
        bad = {m for m in _imported_modules(path) if m.startswith(forbidden)}
        assert not bad, f"{path.relative_to(SRC)} imports {sorted(bad)}"


def test_free_vibration_writes_nothing() -> None:
    from railflex.error import free_vibration

    assert not hasattr(free_vibration, "write_csv") and not hasattr(free_vibration, "plot")


def test_viewer_exports_resolve_and_meshcat_waits_for_them() -> None:
    """``railflex.viewer`` re-exports its entry points; the command line's parser (which reads
    AUTO_EXAGGERATION_FRACTION) does not import meshcat."""
    script = (
        "import sys, railflex.cli, railflex.viewer as v\n"
        "railflex.cli.build_parser()\n"
        "assert 'meshcat' not in sys.modules, 'meshcat imported by the parser'\n"
        "for name in v.__all__: getattr(v, name)\n"
        "assert 'meshcat' in sys.modules and set(v.__all__) <= set(dir(v))\n"
        "print(sorted(v.__all__))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "DrawnRobot" in done.stdout and "SceneView" in done.stdout and "Pose" not in done.stdout
    import railflex.viewer

    with pytest.raises(AttributeError, match="no attribute 'Pose'"):
        _ = railflex.viewer.Pose  # type: ignore[attr-defined]
