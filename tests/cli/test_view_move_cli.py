"""``railflex view --move``: a rail move animated in the browser, through the real command line.

The page's animation is read back (its meshcat ``set_animation`` command) and held to what the
command line asked for: the carriage travels the distance, the playback lasts the move's time
(closed form of the trapezoid, plus the shaper's delay) times the slow-down, and the ghost's
tool is drawn at the exaggeration times the move's tool error.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from cli_cases import run_cli, run_error, run_json
from viewer_cases import RAIL_ARM_Q, zmqserver_children

from railflex.compliance import ElasticModel, preset
from railflex.error.move import rail_move
from railflex.methods.damping import Damping
from railflex.methods.profile import trapezoid
from railflex.robot import load_robot

Q = ",".join(map(str, RAIL_ARM_Q))
#: 0.5 m at 1 m/s and 5 m/s^2: 0.2 s accelerating, 0.3 s cruising, 0.2 s braking.
MOVE, MOVE_TIME_S, ACCEL_TIME_S = "0.5,1,5", 0.7, 0.2


def _clips(page: str) -> dict[str, dict[str, np.ndarray]]:
    """Per scene path the animation's tracks (F, k) in frame order, and '_fps'."""
    for blob in re.findall(r'base64,([A-Za-z0-9+/=]+)"', page):
        command = umsgpack.unpackb(base64.b64decode(blob))
        if command["type"] == "set_animation":
            clips: dict[str, dict[str, np.ndarray]] = {}
            for entry in command["animations"]:
                clips[entry["path"]] = {
                    t["name"].lstrip("."): np.array(
                        [k["value"] for k in sorted(t["keys"], key=lambda k: k["time"])]
                    )
                    for t in entry["clip"]["tracks"]
                }
                clips["_fps"] = {"fps": np.array(entry["clip"]["fps"])}
            return clips
    raise AssertionError("the page has no animation")


def _tool_track(clips: dict[str, dict[str, np.ndarray]], who: str) -> np.ndarray:
    return clips[f"/meshcat/railflex/tool_error/{who}_tool"]["position"]


def _view(capsys: pytest.CaptureFixture[str], path: Path, *extra: str) -> tuple[str, dict]:
    out = run_cli(capsys, "view", "--q", Q, "--move", MOVE, *extra, "--html", str(path))
    return out, _clips(path.read_text())


def test_view_move_page_plays_the_move(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """The carriage travels the 0.5 m, the move plays in (0.7 s + 0.2 s after) x slow-down, the
    ghost's tool is drawn at X times the tool error of ``rail_move``, lagging while the rail
    accelerates; the legend gives both factors."""
    path = tmp_path / "move.html"
    out, clips = _view(capsys, path, "--slowdown", "10", "--scale", "1000")
    assert "rail move trapezoid: 500 mm, vmax 1 m/s, amax 5 m/s^2; move time 700 ms" in out
    assert "deflection drawn x 1000, slowed down 10 times" in out
    carriage = clips["/meshcat/railflex/nominal/visuals/carriage_0"]["position"][:, 0]
    np.testing.assert_allclose(carriage[-1] - carriage[0], 0.5, atol=1e-12)
    count = len(carriage)
    playback_s = (count - 1) / float(clips["_fps"]["fps"])
    np.testing.assert_allclose(playback_s, (MOVE_TIME_S + 0.2) * 10, rtol=1e-9)
    assert count <= 1000
    frame_t = np.linspace(0.0, MOVE_TIME_S + 0.2, count)

    robot = load_robot("rail_arm")
    move = rail_move(
        ElasticModel(robot, preset("physical")),
        RAIL_ARM_Q,
        trapezoid(0.5, 1.0, 5.0),
        Damping.modal(0.02),
        after_s=0.2,
    )
    expected = np.column_stack([np.interp(frame_t, move.times_s, e) for e in move.error_m.T])
    drawn = (_tool_track(clips, "ghost") - _tool_track(clips, "nominal")) / 1000.0
    peak = float(np.linalg.norm(expected, axis=1).max())
    # First order in X theta: within a few per cent of the peak.
    np.testing.assert_allclose(drawn, expected, atol=0.03 * peak)
    assert f"peak tool error {move.peak_error_m * 1e6:.4g} µm" in out
    assert peak == pytest.approx(move.peak_error_m, rel=0.05)
    # The tool lags behind the carriage while it accelerates along +x.
    accelerating = (frame_t > 0) & (frame_t < ACCEL_TIME_S)
    assert drawn[accelerating, 0].mean() < -0.2 * peak
    page = path.read_text()
    legend = page[page.index("railflex-legend") :]
    assert "deflection &times; 1000" in legend and "time slowed down &times; 10 (" in legend
    assert f"peak tool error {move.peak_error_m * 1e6:.4g} µm" in legend


def test_view_move_defaults_and_alias(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """Default: slowed down 50 times, frames capped at 1000, exaggeration auto (a round number
    drawing the peak error at 8 % of the reach); ``--exaggerate`` is ``--scale``."""
    out, clips = _view(capsys, tmp_path / "auto.html")
    assert "slowed down 50 times" in out and "1000 frames over 0.9 s" in out
    factor = float(re.search(r"deflection drawn x (\S+),", out).group(1))  # type: ignore[union-attr]
    mantissa = factor / 10 ** np.floor(np.log10(factor))
    assert mantissa in (1.0, 2.0, 5.0)
    count = len(_tool_track(clips, "ghost"))
    np.testing.assert_allclose((count - 1) / float(clips["_fps"]["fps"]), 0.9 * 50, rtol=1e-9)
    drawn = {}
    for option, value in (("--scale", "100"), ("--exaggerate", "400")):
        out, clips = _view(capsys, tmp_path / "x.html", "--slowdown", "3", option, value)
        assert f"deflection drawn x {value}," in out
        drawn[option] = (_tool_track(clips, "ghost") - _tool_track(clips, "nominal")) / float(value)
    np.testing.assert_allclose(
        drawn["--exaggerate"], drawn["--scale"], atol=0.03 * np.abs(drawn["--scale"]).max()
    )


def test_view_move_with_shaper(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """A ZV shaper on the lowest mode adds half its damped period to the move (and to the
    playback) and leaves a smaller residual."""
    plain, _ = _view(capsys, tmp_path / "plain.html", "--slowdown", "5")
    out, clips = _view(capsys, tmp_path / "zv.html", "--slowdown", "5", "--shaper", "zv")
    f1_hz = float(re.search(r"the (\S+) Hz mode", out).group(1))  # type: ignore[union-attr]
    half_period_s = 0.5 / (f1_hz * np.sqrt(1 - 0.02**2))
    assert f"shaped by zv (+{half_period_s * 1e3:.3g} ms)" in out
    count = len(_tool_track(clips, "ghost"))
    playback_s = (count - 1) / float(clips["_fps"]["fps"])
    np.testing.assert_allclose(playback_s, (MOVE_TIME_S + half_period_s + 0.2) * 5, rtol=1e-3)

    def residual(text: str) -> float:
        return float(re.search(r"residual (\S+) µm", text).group(1))  # type: ignore[union-attr]

    assert residual(out) < 0.5 * residual(plain)


def test_view_move_shaper_on_two_modes(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """ZV on the two lowest modes (``railflex analyze``'s frequencies at --q): the two shapers
    convolved, so their delays, half of each damped period, add."""
    omega = run_json(capsys, "analyze", "--q", Q)["omega_rad_s"]
    out, _ = _view(
        capsys, tmp_path / "zv2.html", "--slowdown", "2", "--shaper", "zv", "--shaper-modes", "2"
    )
    delay_s = sum(np.pi / (w * np.sqrt(1 - 0.02**2)) for w in omega[:2])
    assert f"shaped by zv (+{delay_s * 1e3:.3g} ms)" in out


def test_view_move_is_railflex_move(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """The view plays the move ``railflex move`` reports: same peak and residual, here with
    Rayleigh damping and an S-curve."""
    figures = run_json(
        capsys,
        "move",
        "--q",
        Q,
        "--distance",
        "0.3",
        "--vmax",
        "0.8",
        "--amax",
        "4",
        "--jerk",
        "200",
        "--rayleigh",
        "20,1e-5",
    )
    out = run_cli(
        capsys,
        "view",
        "--q",
        Q,
        "--move",
        "0.3,0.8,4,200",
        "--rayleigh",
        "20,1e-5",
        "--slowdown",
        "2",
        "--html",
        str(tmp_path / "s.html"),
    )
    assert f"peak tool error {figures['peak_error_m'] * 1e6:.4g} µm" in out
    assert f"residual {figures['residual_error_m'] * 1e6:.4g} µm" in out


def test_view_move_serves_the_scene(capsys: pytest.CaptureFixture[str]) -> None:
    before = set(zmqserver_children())
    out = run_cli(
        capsys, "view", "--move", MOVE, "--slowdown", "2", "--no-browser", "--duration", "0.3"
    )
    assert "playing the move on the ghost" in out and "view at http://127.0.0.1:" in out
    assert set(zmqserver_children()) <= before


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--move", "0.5,1"], "is not DIST,VMAX,AMAX[,JERK]"),
        (["--move", "0.5,fast,5"], "vmax 'fast' is not a number"),
        (["--move", "0,1,5"], "distance"),
        (["--move", "0.5,-1,5"], "vmax"),
        (["--move", "0.5,1,5,nan"], "jerk"),
        (["--move", MOVE, "--slowdown", "0"], "--slowdown must be a finite number > 0, got 0"),
        (["--move", MOVE, "--slowdown", "-2"], "--slowdown must be a finite number > 0"),
        (["--move", MOVE, "--slowdown", "slow"], "--slowdown 'slow' is not a number"),
        (["--move", MOVE, "--after", "0"], "--after must be a finite number > 0"),
        (["--move", MOVE, "--damping", "1.5"], "--damping 1.5"),
        (["--slowdown", "10"], "--slowdown go with --move"),
        (["--shaper", "zv", "--damping", "0.05"], "--damping, --shaper go with --move"),
        (["--move", MOVE, "--load", "0,0,-10"], "--load and --move do not go together"),
        (["--move", MOVE, "--shaper-modes", "2"], "--shaper-modes goes with --shaper"),
        (
            ["--move", MOVE, "--shaper", "zvd", "--shaper-modes", "0"],
            "--shaper-modes 0 is not within 1..7",
        ),
        (
            ["--move", MOVE, "--shaper", "zvd", "--shaper-modes", "8"],
            "--shaper-modes 8 is not within 1..7",
        ),
        (["--move", MOVE, "--damping", "0.02", "--rayleigh", "0,1e-6"], "not both"),
        (["--move", MOVE, "--rayleigh", "1"], "--rayleigh takes two numbers"),
        (["--move", MOVE, "--method", "paper"], "--method paper does not apply to --move"),
        (["--rayleigh", "0,1e-6"], "--rayleigh go with --move"),
    ],
)
def test_view_move_bad_input_exits_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, extra: list[str], message: str
) -> None:
    line = run_error(capsys, "view", *extra, "--html", str(tmp_path / "x.html"))
    assert message in line
    assert not (tmp_path / "x.html").exists()


def test_view_move_needs_a_rail(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = run_error(capsys, "view", "ur5", "--move", MOVE, "--html", str(tmp_path / "x.html"))
    assert "no prismatic rail" in line and "--rail" in line
    with pytest.raises(SystemExit) as exc:  # argparse: one motion at a time
        run_cli(capsys, "view", "--move", MOVE, "--animate")
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
