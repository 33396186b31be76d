"""``railflex plan-experiment``: JSON keys, the poses file of the measurements contract, the
text table and bad input (exit 2)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from cli_cases import RAIL_ARM_JOINTS, run_cli, run_error, run_json


def test_json_keys_and_the_poses_file(capsys, tmp_path):
    out = tmp_path / "poses.csv"
    data = run_json(
        capsys, "plan-experiment", "--compliance", "vjm", "--params", "joints,mount",
        "--count", "10", "--load", "40,-30,-80,1,2,3", "--candidates", "256",
        "--out", str(out),
    )  # fmt: skip
    assert {"count", "condition_number", "predicted_std", "random_predicted_std"} <= set(data)
    assert data["count"] == 10
    assert len(data["predicted_std"]) == len(data["random_predicted_std"]) == 8
    assert data["parameters"][0] == "rail_drive" and data["units"][0] == "N/m"
    with out.open(newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 10
    assert list(rows[0]) == [*RAIL_ARM_JOINTS, "fx", "fy", "fz", "mx", "my", "mz"]
    assert [float(rows[3][c]) for c in ("fx", "fy", "fz", "mx", "my", "mz")] == [
        40.0, -30.0, -80.0, 1.0, 2.0, 3.0,
    ]  # fmt: skip
    # the predicted std scales with the noise
    double = run_json(
        capsys, "plan-experiment", "--compliance", "vjm", "--params", "joints,mount",
        "--count", "10", "--load", "40,-30,-80,1,2,3", "--candidates", "256", "--noise", "20e-6",
    )  # fmt: skip
    np.testing.assert_allclose(
        np.array(double["predicted_std"]), 2 * np.array(data["predicted_std"]), rtol=1e-12
    )


def test_text_output(capsys):
    text = run_cli(
        capsys, "plan-experiment", "--compliance", "vjm", "--params", "joints", "--count", "6",
        "--load", "0,0,-100", "--candidates", "128",
    )  # fmt: skip
    assert "std planned" in text and "std random" in text and "g_pitch3" in text
    assert "condition number: planned" in text and "Fedorov exchange" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--count", "1", "--load", "0,0,-100"], "--count = 1 poses give 3 equations"),
        (["--count", "8", "--load", "0,0,0"], "--load is zero"),
        (["--count", "8", "--load", "1,2"], "--load takes three numbers"),
        (["--count", "8", "--load", "0,0,-100", "--noise", "0"], "--noise = 0.0 m must be"),
        (["--count", "8", "--load", "0,0,-100", "--candidates", "4"], "--candidates = 4 must"),
        (["--count", "8", "--load", "0,0,-100", "--box", "0:1,0:1"], "must be three ranges"),
        (["--count", "8", "--load", "0,0,-100", "--box", "1:0,0:1,0:1"], "MIN < MAX"),
        (
            ["--count", "8", "--load", "0,0,-100", "--box", "5:6,5:6,5:6"],
            "candidate poses keep the tool inside --box",
        ),
        (["--count", "8", "--load", "0,0,-100", "--params", "nope"], "'nope' is neither"),
    ],
)
def test_bad_input(capsys, argv, message):
    line = run_error(capsys, "plan-experiment", "--compliance", "vjm", "--params", "joints", *argv)
    assert message in line
