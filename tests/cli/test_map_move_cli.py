"""``railflex map --method move``: its rows, plot, JSON, resume check and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from cli_cases import RAIL_ARM_JOINTS, run_cli, run_error, run_json

from railflex.cli import main
from railflex.cli import map as map_cli

GRID = ["--grid", "yaw2=-1:1:3", "pitch1=-0.5:0.5:2", "--hold", "rail=0.3", "pitch2=0.7"]


def _map(tmp_path: Path, *extra: str, out: str = "m.parquet") -> list[str]:
    return [
        "map",
        "--method",
        "move",
        *GRID,
        "--out",
        str(tmp_path / out),
        "--workers",
        "1",
        "--no-progress",
        *extra,
    ]


def test_move_map_json_columns_and_plot(tmp_path, capsys):
    png = tmp_path / "m.png"
    payload = run_json(capsys, *_map(tmp_path, "--move", "0.5,1,5", "--plot", str(png)))
    assert payload["rows"] == 6 and payload["error_column"] == "move_residual_m"
    assert payload["shaper"] == "none" and payload["damping"] == {"kind": "modal", "ratios": [0.02]}
    table = pq.read_table(tmp_path / "m.parquet")
    for name in ("move_peak_error_m", "move_residual_m", "move_settling_s", "omega_min_rad_s"):
        assert name in table.column_names
    residual = table["move_residual_m"].to_numpy()
    np.testing.assert_allclose(payload["error_norm_max_m"], residual.max(), rtol=1e-15)
    assert np.all(table["move_peak_error_m"].to_numpy() >= residual * (1 - 1e-12))
    run = json.loads(pq.read_schema(tmp_path / "m.parquet").metadata[b"railflex.run"])
    assert run["method"] == "move" and run["move"] == "0.5,1,5"
    assert png.read_bytes()[:4] == b"\x89PNG"
    text = run_cli(capsys, *_map(tmp_path, "--move", "0.5,1,5", out="t.parquet"))
    assert "map of rail_arm (move): 6 configurations" in text
    assert "residual error of the move [µm]: max" in text


def test_bounds_only_map_json_columns_and_text(tmp_path, capsys):
    argv = _map(tmp_path, "--move", "0.5,1,5", "--move-figures", "bounds")
    payload = run_json(capsys, *argv)
    assert payload["error_column"] == "move_residual_bound_m"
    table = pq.read_table(tmp_path / "m.parquet")
    assert "move_residual_m" not in table.column_names
    bound = table["move_residual_bound_m"].to_numpy()
    np.testing.assert_allclose(payload["error_norm_max_m"], bound.max(), rtol=1e-15)
    peak = table["move_peak_bound_m"].to_numpy()
    np.testing.assert_allclose(payload["move_peak_bound_max_m"], peak.max(), rtol=1e-15)
    exact = _map(tmp_path, "--move", "0.5,1,5", out="exact.parquet")
    run_json(capsys, *exact)
    full = pq.read_table(tmp_path / "exact.parquet")
    np.testing.assert_array_equal(full["move_residual_bound_m"].to_numpy(), bound)
    assert np.all(bound >= full["move_residual_m"].to_numpy() * (1 - 1e-12))
    text = run_cli(
        capsys, *_map(tmp_path, "--move", "0.5,1,5", "--move-figures", "bounds", out="t.parquet")
    )
    assert "residual error bound of the move [µm]: max" in text
    assert "peak error during the move (bound) [µm]: max" in text


def test_resume_refuses_other_move_parameters(tmp_path, capsys, monkeypatch):
    """A map killed after its first chunk refuses to resume with another --move, --damping or
    --shaper (the store's key holds the evaluator's fingerprint), and resumes with the same."""
    real = map_cli.run_map

    def killed_after_first_chunk(*args, **kwargs):
        def kill(index):
            raise KeyboardInterrupt

        return real(*args, **kwargs, on_chunk=kill)

    monkeypatch.setattr(map_cli, "run_map", killed_after_first_chunk)
    argv = _map(tmp_path, "--move", "0.5,1,5", "--chunk-size", "2")
    assert main(argv) == 130
    capsys.readouterr()
    monkeypatch.setattr(map_cli, "run_map", real)
    for other in (["--move", "0.5,1,4"], ["--damping", "0.05"], ["--shaper", "zv"]):
        line = run_error(capsys, *argv, *other)  # a repeated --move: the last one counts
        assert "unfinished map made with other arguments" in line
    text = run_cli(capsys, *argv)
    assert "6 configurations, 2 resumed" in text


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--move", "0,1,5"], "--move"),
        (["--move", "0.5,-1,5"], "--move"),
        (["--move", "0.5,1,nan"], "--move"),
        (["--move", "0.5,1,inf"], "--move"),
        (["--move", "0.5,1,5,0"], "--move"),
        (["--move", "0.5,1"], "--move"),
        (["--move", "0.5,1,5,100,3"], "--move"),
        (["--move", "a,b,c"], "--move"),
        ([], "--method move needs the move: --move DIST,VMAX,AMAX"),
        (["--move", "0.5,1,5", "--tolerance", "0"], "--tolerance"),
        (["--move", "0.5,1,5", "--after", "-1"], "--after"),
        (["--move", "0.5,1,5", "--shaper-modes", "0"], "--shaper-modes"),
        (
            ["--move", "0.5,1,5", "--shaper", "ei", "--ei-tolerance", "1.5"],
            "EI vibration tolerance",
        ),
        (["--move", "0.5,1,5", "--damping", "1.5"], "--damping"),
        (["--move", "0.5,1,5", "--damping", "0.1", "--rayleigh", "1,0"], "not both"),
        (["--move", "0.5,1,5", "--load", "0,0,-10"], "--load applies to --method static"),
    ],
)
def test_bad_move_input(tmp_path, capsys, extra, match):
    line = run_error(capsys, *_map(tmp_path, *extra))
    assert match in line
    assert not (tmp_path / "m.parquet").exists()


@pytest.mark.parametrize(
    "extra, named",
    [
        (["--move", "0.5,1,5"], "--move"),
        (["--shaper", "zv"], "--shaper"),
        (["--damping", "0.03"], "--damping"),
        (["--tolerance", "5e-6"], "--tolerance"),
        (["--after", "2"], "--after"),
        (["--ei-tolerance", "0.1"], "--ei-tolerance"),
        (["--move-figures", "bounds"], "--move-figures"),
    ],
)
def test_move_options_need_method_move(tmp_path, capsys, extra, named):
    argv = ["map", *GRID, "--out", str(tmp_path / "m.parquet"), "--workers", "1", *extra]
    line = run_error(capsys, *argv)
    assert named in line and "add --method move" in line


def test_a_robot_without_rail_is_refused(tmp_path, capsys):
    argv = ["map", "ur5", "--method", "move", "--move", "0.5,1,5", "--samples", "4"]
    line = run_error(capsys, *argv, "--out", str(tmp_path / "m.parquet"))
    assert "rail" in line


def test_joint_columns_come_first(tmp_path, capsys):
    run_json(capsys, *_map(tmp_path, "--move", "0.5,1,5,50"))
    names = pq.read_schema(tmp_path / "m.parquet").names
    assert names[: len(RAIL_ARM_JOINTS)] == RAIL_ARM_JOINTS


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["--shaper", "zvd", "--shaper-modes", "2"],
        ["--shaper", "ei", "--ei-tolerance", "0.1"],
        ["--damping", "0.03", "--tolerance", "3e-6"],
        ["--rayleigh", "20,1e-6", "--after", "0.5"],
    ],
)
def test_map_rows_equal_railflex_move_json(tmp_path, capsys, extra):
    """Each row of ``railflex map --method move`` equals ``railflex move --json`` at its
    configuration, 1e-9 relative (the map batches the modal data; railflex move solves one
    configuration with Pinocchio; both call move_figures)."""
    argv = [
        "map",
        "--method",
        "move",
        "--grid",
        "yaw2=-1:1:2",
        "pitch1=-0.5:0.5:2",
        "--hold",
        "rail=0.3",
        "pitch2=0.7",
        "--move",
        "0.5,1,5",
        *extra,
        "--out",
        str(tmp_path / "m.parquet"),
        "--workers",
        "1",
        "--no-progress",
    ]
    run_json(capsys, *argv)
    table = pq.read_table(tmp_path / "m.parquet")
    for i in range(table.num_rows):
        q = ",".join(repr(table[name][i].as_py()) for name in RAIL_ARM_JOINTS)
        ref = run_json(
            capsys, "move", "--q", q, "--distance", "0.5", "--vmax", "1", "--amax", "5", *extra
        )
        for column, key in (
            ("move_peak_error_m", "peak_error_m"),
            ("move_residual_m", "residual_error_m"),
            ("move_settling_s", "settling_time_s"),
            ("move_peak_bound_m", "peak_bound_m"),
            ("move_residual_bound_m", "residual_bound_m"),
            ("move_settling_bound_s", "settling_bound_s"),
        ):
            got, want = table[column][i].as_py(), ref[key]
            want = np.nan if want is None else want
            np.testing.assert_allclose(got, want, rtol=1e-9, equal_nan=True, err_msg=column)
        np.testing.assert_allclose(
            table["omega_min_rad_s"][i].as_py(), ref["omega_rad_s"][0], rtol=1e-12
        )
