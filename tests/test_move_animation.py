"""Tests of railflex.viewer.move_animation: a rail move animated in meshcat.

The frames' poses are read back from the exported page (its meshcat ``set_animation`` command)
and compared with Pinocchio's forward kinematics of the rigid robot at q(t) and of the compliance
model at q(t) with X theta(t); the page is played in headless Chromium and the carriage's pose
read through the viewer's JavaScript.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from headless_chromium import run_chromium

from railflex.compliance import ElasticModel, preset
from railflex.exceptions import ConfigurationError, ParameterError
from railflex.robot import Robot, load_robot
from railflex.viewer import DrawnRobot
from railflex.viewer.move_animation import (
    MoveFrames,
    frame_times,
    move_frames,
    move_scene,
    write_move_html,
)

#: Frames of the synthetic move, and samples of its series per frame.
FRAMES, SUB = 41, 4
DURATION_S, SLOWDOWN, FPS = 0.2, 20.0, 10.0  # 0.2 s * 20 * 10 frames/s = 40 steps
EXAGGERATION = 300.0
OMEGA_RAD_S = 2 * np.pi * 147.0


@pytest.fixture(scope="module")
def arm() -> Robot:
    return load_robot("rail_arm")


@pytest.fixture(scope="module")
def elastic(arm: Robot) -> ElasticModel:
    return ElasticModel(arm, preset("physical"))


def _q_of_t(arm: Robot, t: np.ndarray) -> np.ndarray:
    """A synthetic commanded motion (T, nq): the rail travels 0.5 m, a joint turns slowly."""
    q0 = arm.q_from_positions(np.array([0.0, 0.3, -0.2, 0.4, 0.6, 0.1, 0.5]))
    qs = np.repeat(q0[None], len(t), axis=0)
    qs[:, 0] = 0.5 * (t / DURATION_S) ** 2 * (3 - 2 * t / DURATION_S)
    qs[:, 2] += 0.3 * np.sin(2 * np.pi * t / DURATION_S)
    return qs


def _theta_of_t(elastic: ElasticModel, t: np.ndarray) -> np.ndarray:
    """A synthetic ringing deviation (T, n_e) [rad, m]: each element its own amplitude."""
    amplitude = 1e-4 * np.linspace(1.0, -0.5, elastic.n_elements)
    return np.sin(OMEGA_RAD_S * t)[:, None] * np.exp(-20 * t)[:, None] * amplitude


def _series(arm: Robot, elastic: ElasticModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (T,) with every SUB-th sample on a frame time, q(t), theta(t)."""
    t = np.linspace(0.0, DURATION_S, (FRAMES - 1) * SUB + 1)
    return t, _q_of_t(arm, t), _theta_of_t(elastic, t)


def _frames(arm: Robot, elastic: ElasticModel) -> MoveFrames:
    t, qs, theta = _series(arm, elastic)
    return move_frames(elastic, t, qs, theta, EXAGGERATION, SLOWDOWN, fps=FPS)


def _animation(page: str) -> dict[str, dict[str, np.ndarray]]:
    """The page's animation: per scene path, per track ('position', 'quaternion'), the values
    (F, k) in frame order."""
    for blob in re.findall(r'base64,([A-Za-z0-9+/=]+)"', page):
        command = umsgpack.unpackb(base64.b64decode(blob))
        if command["type"] != "set_animation":
            continue
        clips: dict[str, dict[str, np.ndarray]] = {}
        for entry in command["animations"]:
            tracks = {}
            for track in entry["clip"]["tracks"]:
                keys = sorted(track["keys"], key=lambda k: k["time"])
                np.testing.assert_array_equal([k["time"] for k in keys], np.arange(len(keys)))
                tracks[track["name"].lstrip(".")] = np.array([k["value"] for k in keys])
            clips[entry["path"]] = tracks
        clips["_options"] = {"fps": np.array([entry["clip"]["fps"]])}
        return clips
    raise AssertionError("the page has no animation")


def _rotation_xyzw(quaternion: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def _placements(model: pin.Model, visual: pin.GeometryModel, q: np.ndarray) -> dict[str, pin.SE3]:
    data, geom_data = model.createData(), visual.createData()
    pin.updateGeometryPlacements(model, data, visual, geom_data, q)
    return {obj.name: geom_data.oMg[i] for i, obj in enumerate(visual.geometryObjects)}


def _tool(model: pin.Model, q: np.ndarray, frame: str) -> np.ndarray:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return np.array(data.oMf[model.getFrameId(frame)].translation)


# -- frames ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("duration_s", "slowdown", "fps", "max_frames"),
    [(0.2, 20.0, 10.0, 1000), (0.8, 50.0, 30.0, 1000), (30.0, 50.0, 30.0, 600), (1e-4, 1.0, 30, 9)],
)
def test_frame_times_are_even_bounded_and_at_most_fps(
    duration_s: float, slowdown: float, fps: float, max_frames: int
) -> None:
    times, dt_s = frame_times(duration_s, slowdown, fps, max_frames)
    assert 2 <= len(times) <= max_frames
    np.testing.assert_allclose(np.diff(times), times[1], rtol=1e-9)
    assert times[0] == 0.0 and times[-1] == pytest.approx(duration_s, rel=1e-12)
    # Playback: each frame step of the move's time lasts slowdown times longer on screen ...
    np.testing.assert_allclose(dt_s, slowdown * times[1], rtol=1e-12)
    # ... at no more than fps frames per second (a series shorter than one frame at fps gets
    # its two ends), and at fps unless the frame cap binds.
    if len(times) > 2:
        assert 1 / dt_s <= fps * (1 + 1e-12)
    if 2 < len(times) < max_frames:
        assert 1 / dt_s > fps * (1 - 1 / (len(times) - 1)) - 1e-9


def test_frames_are_the_series_at_the_frame_times(arm: Robot, elastic: ElasticModel) -> None:
    """Every frame is q(t) and q(t) with X theta(t) of the analytic series at the frame's time,
    the ghost embedded as the static view embeds it (here exact: SUB-th samples are frames)."""
    frames = _frames(arm, elastic)
    assert frames.count == FRAMES
    np.testing.assert_allclose(frames.times_s, np.linspace(0, DURATION_S, FRAMES), atol=1e-15)
    np.testing.assert_allclose(frames.frame_dt_s, 1 / FPS, rtol=1e-12)
    assert frames.playback_s == pytest.approx(DURATION_S * SLOWDOWN)
    np.testing.assert_allclose(frames.nominal_qs, _q_of_t(arm, frames.times_s), atol=1e-14)
    theta = _theta_of_t(elastic, frames.times_s)
    expected = np.array(
        [elastic.embed(q, EXAGGERATION * d) for q, d in zip(frames.nominal_qs, theta, strict=True)]
    )
    np.testing.assert_allclose(frames.ghost_qs, expected, atol=1e-13)
    # Between the series' samples, linear interpolation: a linear motion is reproduced exactly.
    t = np.array([0.0, 0.07, 0.2])
    linear = np.outer(t, np.ones(arm.model.nq))
    off_grid = move_frames(
        elastic, t, linear, np.zeros((3, elastic.n_elements)), 1.0, 1.0, fps=30.0
    )
    np.testing.assert_allclose(off_grid.nominal_qs, np.outer(off_grid.times_s, np.ones(7)))


def test_animation_poses_are_the_kinematics_at_q_and_at_q_plus_x_theta(
    arm: Robot, elastic: ElasticModel, tmp_path: Path
) -> None:
    """The exported page's animation at chosen frames: every nominal geometry at the FK of the
    rigid robot at q(t), every ghost geometry at the FK of the compliance model at q(t) with
    X theta(t), the tool points at both tool frames."""
    frames = _frames(arm, elastic)
    view = move_scene(DrawnRobot.from_robot(arm), elastic, arm.tool_frame, frames)
    page = write_move_html(view, tmp_path / "move.html", frames, 147.0).read_text()
    clips = _animation(page)
    np.testing.assert_allclose(clips["_options"]["fps"], 1 / frames.frame_dt_s, rtol=1e-12)
    theta = _theta_of_t(elastic, frames.times_s)
    checked = 0
    for k in (0, 7, 20, 33, FRAMES - 1):
        q = _q_of_t(arm, frames.times_s[k : k + 1])[0]
        q_ghost = elastic.embed(q, EXAGGERATION * theta[k])
        for who, model, visual, qk in (
            ("nominal", arm.model, arm.visual_model, q),
            ("ghost", elastic.model, elastic.visual_model, q_ghost),
        ):
            for name, placement in _placements(model, visual, qk).items():
                track = clips[f"/meshcat/railflex/{who}/visuals/{name}"]
                np.testing.assert_allclose(track["position"][k], placement.translation, atol=1e-12)
                np.testing.assert_allclose(
                    _rotation_xyzw(track["quaternion"][k]), placement.rotation, atol=1e-9
                )
                checked += 1
        tool_points = (
            ("nominal_tool", _tool(arm.model, q, arm.tool_frame)),
            ("ghost_tool", _tool(elastic.model, q_ghost, arm.tool_frame)),
        )
        for name, point in tool_points:
            track = clips[f"/meshcat/railflex/tool_error/{name}"]
            np.testing.assert_allclose(track["position"][k], point, atol=1e-12)
    assert checked == 5 * (len(arm.visual_model.geometryObjects) * 2)
    # The ghost is drawn away from the nominal robot when theta rings, by X times the first-order
    # tool error J theta (to second order in X theta).
    k = int(np.argmax(np.abs(theta[:, 0])))
    q = _q_of_t(arm, frames.times_s[k : k + 1])[0]
    drawn = clips["/meshcat/railflex/tool_error/ghost_tool"]["position"][k] - _tool(
        arm.model, q, arm.tool_frame
    )
    first_order = elastic.elastic_jacobian(q)[:3] @ (EXAGGERATION * theta[k])
    np.testing.assert_allclose(drawn, first_order, rtol=0.05, atol=1e-4 * np.abs(drawn).max())
    assert np.linalg.norm(drawn) > 1e-3  # millimetres on screen


def test_legend_shows_both_factors_and_page_is_bounded(
    arm: Robot, elastic: ElasticModel, tmp_path: Path
) -> None:
    """A long series is cut to max_frames frames; the legend states the exaggeration, the
    slow-down and how fast a 147 Hz mode plays."""
    t = np.linspace(0.0, 5.0, 2001)
    qs = _q_of_t(arm, np.clip(t, 0, DURATION_S))
    theta = _theta_of_t(elastic, t)
    frames = move_frames(elastic, t, qs, theta, 500.0, 50.0, max_frames=120)
    assert frames.count == 120
    view = move_scene(DrawnRobot.from_robot(arm), elastic, arm.tool_frame, frames)
    page = write_move_html(view, tmp_path / "long.html", frames, 147.0, notes=["a <note>"])
    text = page.read_text()
    legend = text[text.index("railflex-legend") :]
    assert "deflection &times; 500" in legend
    assert "time slowed down &times; 50 (147 Hz plays at 2.94 Hz" in legend
    assert "a &lt;note&gt;" in legend
    assert legend.index("railflex-move") < legend.index("</body>")
    empty = move_scene(
        DrawnRobot.from_robot(arm),
        elastic,
        arm.tool_frame,
        move_frames(elastic, t[:2], qs[:2], theta[:2] * 0, 500.0, 50.0, max_frames=2),
    )
    per_frame = (len(text) - len(empty.static_html())) / (frames.count - 2)
    assert per_frame < 5000, f"{per_frame:.0f} bytes per frame"


def test_still_frame_is_the_largest_tool_error(arm: Robot, elastic: ElasticModel) -> None:
    t, qs, theta = _series(arm, elastic)
    error = np.zeros((len(t), 3))
    error[:, 1] = np.sin(2 * np.pi * t / DURATION_S)  # largest at t = DURATION_S / 4
    frames = move_frames(elastic, t, qs, theta, EXAGGERATION, SLOWDOWN, tool_error_m=error, fps=FPS)
    view = move_scene(DrawnRobot.from_robot(arm), elastic, arm.tool_frame, frames)
    k = (FRAMES - 1) // 4
    np.testing.assert_allclose(view.tool_error_m, error[k * SUB])
    np.testing.assert_allclose(
        view.tool_points_m()[0], _tool(arm.model, frames.nominal_qs[k], arm.tool_frame)
    )


def test_bad_series_are_errors(arm: Robot, elastic: ElasticModel) -> None:
    t, qs, theta = _series(arm, elastic)
    with pytest.raises(ParameterError, match="times_s must increase strictly from 0"):
        move_frames(elastic, t[::-1], qs, theta, 1.0)
    with pytest.raises(ParameterError, match="times_s must increase strictly from 0"):
        move_frames(elastic, t + 1.0, qs, theta, 1.0)
    with pytest.raises(ConfigurationError, match="theta must be finite"):
        move_frames(elastic, t, qs, theta[:, :2] * np.nan, 1.0)
    with pytest.raises(ConfigurationError, match="qs must be finite"):
        move_frames(elastic, t, qs[1:], theta, 1.0)
    with pytest.raises(ConfigurationError, match=r"qs must be finite with shape \(161, 7\)"):
        move_frames(elastic, t, qs[:, :3], theta, 1.0)
    for name, kwargs in (
        ("exaggeration", {"exaggeration": 0.0}),
        ("slowdown", {"exaggeration": 1.0, "slowdown": -1.0}),
        ("max_frames", {"exaggeration": 1.0, "max_frames": 1}),
    ):
        with pytest.raises(ParameterError, match=name):
            move_frames(elastic, t, qs, theta, **kwargs)  # type: ignore[arg-type]


# -- in the browser -------------------------------------------------------------------------------

#: After the page has loaded, read the animation's clock twice, then its state and the
#: carriage's and ghost tool's poses at two playback times, and write them into the page as JSON.
_PROBE = """
<script>
var railflexTimes = [];
setTimeout(function () { railflexTimes.push(viewer.animator.time); }, %d);
setTimeout(function () {
  var a = viewer.animator;
  railflexTimes.push(a.time);
  var out = {playing: a.playing, times: railflexTimes, duration: a.duration, carriage: [],
             tool: []};
  var carriage = viewer.scene_tree.find(["meshcat", "railflex", "nominal", "visuals", "%s"]);
  var tool = viewer.scene_tree.find(["meshcat", "railflex", "tool_error", "ghost_tool"]);
  %s.forEach(function (tau) {
    a.pause();
    a.seek(tau);
    var p = carriage.object.position, g = tool.object.position;
    out.carriage.push([p.x, p.y, p.z]);
    out.tool.push([g.x, g.y, g.z]);
  });
  var pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
}, %d);
</script>
"""


def _play(html_path: Path, tmp_path: Path, wait_ms: int) -> dict[str, Any]:
    """Load the page in headless Chromium for ``wait_ms`` of (virtual) time; the probe's JSON."""
    done = run_chromium(
        html_path,
        tmp_path / "chromium-profile",
        f"--virtual-time-budget={wait_ms + 2000}",
        "--dump-dom",
        needed_for="play the page",
    )
    found = re.search(r'<pre id="probe">(.*?)</pre>', done.stdout)
    if found is None:
        pytest.fail(f"the page wrote no probe (exit {done.returncode}): {done.stderr[-2000:]}")
    return dict(json.loads(found.group(1).replace("&quot;", '"')))


def test_page_plays_the_move_in_chromium(arm: Robot, elastic: ElasticModel, tmp_path: Path) -> None:
    """The browser plays the animation (it started and its clock advanced) and, at two playback
    times on frames, draws the carriage at the rail position q(t) and the ghost's tool at the
    compliance model's FK at q(t) with X theta(t) (float32 in the browser)."""
    frames = _frames(arm, elastic)
    view = move_scene(DrawnRobot.from_robot(arm), elastic, arm.tool_frame, frames)
    carriage = arm.visual_model.geometryObjects[0].name
    picks = [5, 30]
    taus = [k * frames.frame_dt_s for k in picks]
    path = write_move_html(view, tmp_path / "play.html", frames)
    wait_ms = 3000
    text = path.read_text().replace(
        "</body>", _PROBE % (wait_ms // 2, carriage, json.dumps(taus), wait_ms) + "</body>", 1
    )
    path.write_text(text)
    probe = _play(path, tmp_path, wait_ms)
    assert probe["playing"] is True
    assert probe["duration"] == pytest.approx(frames.playback_s, rel=1e-6)
    # Its clock has advanced from 0 (how far depends on how fast the page loaded).
    assert 0 <= probe["times"][0] <= probe["times"][1] <= probe["duration"]
    assert probe["times"][1] > 0
    theta = _theta_of_t(elastic, frames.times_s)
    for i, k in enumerate(picks):
        q = _q_of_t(arm, frames.times_s[k : k + 1])[0]
        placement = _placements(arm.model, arm.visual_model, q)[carriage]
        np.testing.assert_allclose(probe["carriage"][i], placement.translation, atol=1e-6)
        ghost_tool = _tool(elastic.model, elastic.embed(q, EXAGGERATION * theta[k]), arm.tool_frame)
        np.testing.assert_allclose(probe["tool"][i], ghost_tool, atol=1e-6)
    # The carriage travelled between the two times.
    assert probe["carriage"][1][0] - probe["carriage"][0][0] > 0.1
