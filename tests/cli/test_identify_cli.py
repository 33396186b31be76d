"""``railflex identify``: JSON keys, the text table, the calibrated TOML that ``analyze`` reads
back, and every bad input as one line naming the row or column (exit 2)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from cli_cases import run_cli, run_error, run_json

SAMPLE = Path(__file__).resolve().parents[1] / "data" / "measurements_sample.csv"
#: The factors the sample file was simulated with (truth = vjm x factor, noise 2 um).
SAMPLE_TRUTH = {
    "g_yaw1": 18000 * 0.8,
    "g_yaw2": 11000 * 1.25,
    "g_pitch1": 34000 * 0.7,
    "g_pitch2": 11000 * 1.4,
    "g_roll": 3400 * 0.9,
    "g_pitch3": 3400 * 1.6,
    "rail_drive": 23e6 * 0.6,
    "carriage": 1.3,  # its compliance x 1.3
}
KEYS = {
    "parameters",
    "rms_before_m",
    "rms_after_m",
    "cv_rms_m",
    "explained_fraction",
    "condition_number",
    "unidentifiable",
    "rows",
}
PARAMETER_KEYS = {"name", "element", "nominal", "value", "std_error", "ci95", "unit"}


def sample(params: str, *extra: str) -> list[str]:
    """``identify`` on the sample file with the vjm nominal model and ``--params params``."""
    return ["identify", str(SAMPLE), "--compliance", "vjm", "--params", params, *extra]


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as stream:
        return list(csv.DictReader(stream))


def write_rows(path: Path, rows: list[dict[str, str]]) -> Path:
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_json_on_the_sample_recovers_the_truth_within_its_intervals(capsys):
    data = run_json(capsys, *sample("joints,mount", "--refine"))
    assert KEYS <= set(data)
    assert data["rows"] == 16 and data["unidentifiable"] == []
    assert data["interval"] == "normal" and data["sigma_m"] is None  # the sample gives sigma_m
    assert data["explained_fraction"] > 0.999
    assert data["rms_after_m"] < 0.05 * data["rms_before_m"]
    inside = 0
    for p in data["parameters"]:
        assert PARAMETER_KEYS <= set(p)
        low, high = p["ci95"]
        assert low < p["value"] < high
        inside += low <= SAMPLE_TRUTH[p["name"]] <= high
        assert p["unit"] == {"carriage": "1", "rail_drive": "N/m"}.get(p["name"], "N m/rad")
    assert inside >= 7  # 95 % intervals: 8 parameters, at most one miss expected


def test_text_table_and_round_trip_through_analyze(capsys, tmp_path):
    out = tmp_path / "calibrated.toml"
    text = run_cli(capsys, *sample("joints", "--out", str(out)))
    assert "parameter" in text and "95 % interval (normal)" in text
    assert "g_pitch3" in text and "N m/rad" in text and f"wrote {out}" in text
    identified = run_json(capsys, *sample("joints"))
    header = out.read_text().splitlines()[:6]
    assert header[1] == f"# measurements: {SAMPLE}"
    assert any("condition number" in line for line in header)
    assert not any("20" + "26" in line for line in header)  # no date: reproducible
    analysis = run_json(capsys, "analyze", "--compliance", str(out), "--method", "static")
    kappa = {e["name"]: e for e in analysis["elements"]}
    for p in identified["parameters"]:
        e = kappa[p["name"]]
        got = e["stiffness_n_per_m"] if p["unit"] == "N/m" else e["torsional_stiffness_nm_per_rad"]
        np.testing.assert_allclose(got, p["value"], rtol=1e-12)


def test_parquet_reads_the_same(capsys, tmp_path):
    rows = rows_of(SAMPLE)
    table = pa.table({k: [float(r[k]) for r in rows] for k in rows[0]})
    path = tmp_path / "m.parquet"
    pq.write_table(table, path)
    a = run_json(capsys, *sample("joints"))
    b = run_json(capsys, "identify", str(path), "--compliance", "vjm", "--params", "joints")
    assert [p["value"] for p in a["parameters"]] == [p["value"] for p in b["parameters"]]


def _broken(tmp_path: Path, change) -> str:
    rows = rows_of(SAMPLE)
    rows = change(rows) or rows
    return str(write_rows(tmp_path / "bad.csv", rows))


def _set(row: int, column: str, value: str):
    def change(rows):
        rows[row][column] = value

    return change


def _drop(column: str):
    def change(rows):
        for r in rows:
            del r[column]

    return change


def _rename(old: str, new: str):
    def change(rows):
        return [{(new if k == old else k): v for k, v in r.items()} for r in rows]

    return change


def _zero_load(row: int):
    def change(rows):
        for c in ("fx", "fy", "fz"):
            rows[row][c] = "0"

    return change


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (_drop("dz"), "missing column(s) dz"),
        (_drop("yaw2"), "missing column(s) yaw2"),
        (_rename("yaw2", "elbow"), "column 'elbow' is neither a joint of rail_arm"),
        (_set(3, "dy", "nan"), "row 4, column 'dy' is not a finite number"),
        (_set(5, "fx", "abc"), "column 'fx' must hold numbers"),
        (_zero_load(6), "row 7 has a zero load"),
        (_set(2, "sigma_m", "-1e-6"), "row 3, column 'sigma_m' = -1e-06 m must be > 0"),
        (_set(1, "pitch1", "2.0"), "row 2: joint 'pitch1' = 2 is outside its limits"),
        (lambda rows: rows[:2], "2 rows give 6 equations, fewer than the 8 needed"),
    ],
)
def test_bad_measurements_name_the_row_or_column(capsys, tmp_path, change, message):
    path = _broken(tmp_path, change)
    line = run_error(capsys, "identify", path, "--compliance", "vjm", "--params", "joints,mount")
    assert message in line


def test_a_wrench_with_no_effect_names_the_row(capsys, tmp_path):
    """A force along the roll joint's axis torques no roll gearbox."""
    import pinocchio as pin

    from railflex.robot import load_robot

    robot = load_robot("rail_arm")
    rows = rows_of(SAMPLE)
    pos = np.array([float(rows[4][j]) for j in robot.joint_names])
    pin.forwardKinematics(robot.model, robot.data, robot.q_from_positions(pos))
    jid = robot.joint_id("roll")
    axis = robot.data.oMi[jid].rotation @ robot.joint_axis(jid)
    for c, v in zip(("fx", "fy", "fz"), 60 * axis, strict=True):
        rows[4][c] = repr(float(v))
    path = write_rows(tmp_path / "m.csv", rows)
    line = run_error(capsys, "identify", str(path), "--compliance", "vjm", "--params", "g_roll")
    assert "row 5: its wrench has no effect on any chosen parameter (g_roll)" in line


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--params", "l0.rx"], "one direction of 'l0'"),
        (["--params", "gearbox"], "'gearbox' is neither all, joints, links, mount nor"),
        (["--folds", "1"], "--folds = 1 must be at least 2"),
    ],
)
def test_bad_options(capsys, argv, message):
    line = run_error(capsys, "identify", str(SAMPLE), "--compliance", "vjm", *argv)
    assert message in line


def test_missing_file(capsys, tmp_path):
    line = run_error(capsys, "identify", str(tmp_path / "none.csv"))
    assert "does not exist" in line


def test_a_misfit_model_says_its_intervals_are_too_narrow(capsys):
    """The sample's gearboxes are off, the links are not: fitting the links alone leaves
    residuals far above sigma_m, and a beam the data pushes to zero compliance is at the bound."""
    text = run_cli(capsys, *sample("links"))
    assert "times the given sigma_m" in text and "the intervals are too narrow" in text
    data = run_json(capsys, *sample("links"))
    assert data["chi2_per_dof"] > 100
    assert any(p["at_bound"] for p in data["parameters"])
    assert "at the bound 0 (rigid)" in text
    good = run_json(capsys, *sample("joints,mount", "--refine"))
    assert 0.5 < good["chi2_per_dof"] < 2  # the sample's noise is its sigma_m
    assert not any(p["at_bound"] for p in good["parameters"])
    removed = 1 - good["rms_after_m"] ** 2 / good["rms_before_m"] ** 2
    assert good["removed_fraction"] == pytest.approx(removed, rel=1e-12)


def test_a_parameter_at_the_bound_is_not_written(capsys, tmp_path):
    out = tmp_path / "c.toml"
    line = run_error(capsys, *sample("links", "--out", str(out)))
    assert "parameter 'l3' was identified at the bound 0" in line
    assert not out.exists()
