"""``scripts/simulate_measurements.py``: the truth it writes is the nominal spec scaled by the
factors, and the measurements it writes, read back, are the truth's exact deflection difference
(reference FK of test_compensation), its first-order C W to the noise level, with the noise's
statistics and seed."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
import simulate_measurements as sim
from test_compensation import reference_pose

from railflex.calibration import read_measurements
from railflex.compliance import ElasticModel, resolve_spec
from railflex.robot import load_robot

RAIL_ARM_JOINTS = ["rail", "yaw1", "yaw2", "pitch1", "pitch2", "roll", "pitch3"]
FACTORS = {"g_pitch1": 1.3, "l2": 0.7, "carriage": 0.5, "rail_drive": 2.0}


@cache
def rail_arm():
    return load_robot("rail_arm")


def write_poses(
    path: Path, n: int, seed: int = 0, moments: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    robot = rail_arm()
    rng = np.random.default_rng(seed)
    lo, hi = robot.lower_limits, robot.upper_limits
    q = lo + (0.1 + 0.8 * rng.random((n, robot.nv))) * (hi - lo)
    loads = rng.normal(0.0, 60.0, (n, 6 if moments else 3))
    names = list(sim.FORCE_COLUMNS) + (list(sim.MOMENT_COLUMNS) if moments else [])
    columns = {name: q[:, i] for i, name in enumerate(RAIL_ARM_JOINTS)}
    columns.update({name: loads[:, i] for i, name in enumerate(names)})
    table = pa.table(columns)
    if path.suffix == ".parquet":
        pq.write_table(table, path)
    else:
        pacsv.write_csv(table, path)
    return q, loads


@pytest.fixture(scope="module")
def truth_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("truth") / "truth.toml"
    scale = ",".join(f"{k}={v}" for k, v in FACTORS.items())
    assert sim.main(["--compliance", "vjm", "--scale", scale, "--write-truth", str(path)]) == 0
    return path


@cache
def truth_model(path: str) -> ElasticModel:
    return ElasticModel(rail_arm(), resolve_spec(rail_arm(), path, "static"))


def test_the_truth_is_the_nominal_with_the_factors_on_the_stiffnesses(truth_file):
    nominal = ElasticModel(rail_arm(), resolve_spec(rail_arm(), "vjm", "static")).spec
    truth = truth_model(str(truth_file)).spec
    assert truth.names == nominal.names
    expected = np.ones(len(nominal.names))
    for i, element in enumerate(nominal.elements):
        row = element.beam.name if element.beam is not None else element.name.split(".")[0]
        expected[i] = FACTORS.get(element.name, FACTORS.get(row, 1.0))
    assert (expected != 1).sum() == 2 + 2 + 6  # two 1-DOF elements, carriage.rx/ry, beam l2
    np.testing.assert_allclose(
        truth.torsional_stiffness / nominal.torsional_stiffness, expected, rtol=1e-12
    )


def read_table(path: Path) -> pa.Table:
    return pq.read_table(path) if path.suffix == ".parquet" else pacsv.read_csv(path)


def test_noise_free_measurements_are_the_exact_deflection_difference(tmp_path, truth_file):
    poses = tmp_path / "poses.csv"
    q, loads = write_poses(poses, 6, moments=True)
    out = tmp_path / "m.parquet"
    assert sim.main([str(poses), "--truth", str(truth_file), "--out", str(out)]) == 0
    table = read_table(out)
    assert table.column_names == [
        *RAIL_ARM_JOINTS,
        *sim.FORCE_COLUMNS,
        *sim.MOMENT_COLUMNS,
        *sim.DISPLACEMENT_COLUMNS,
    ]  # no sigma_m without noise
    d = np.column_stack([table.column(c).to_numpy() for c in sim.DISPLACEMENT_COLUMNS])
    truth = truth_model(str(truth_file))
    for i in range(len(q)):
        loaded = reference_pose(truth, q[i], loads[i])
        unloaded = reference_pose(truth, q[i], np.zeros(6))
        np.testing.assert_allclose(
            d[i], loaded.translation - unloaded.translation, rtol=0, atol=1e-15
        )
    np.testing.assert_array_equal(table.column("mx").to_numpy(), loads[:, 3])
    read = read_measurements(out, rail_arm())  # the identification's reader takes it as it is
    np.testing.assert_array_equal(read.displacement_m, d)
    np.testing.assert_array_equal(read.wrench, loads)
    np.testing.assert_array_equal(read.positions, q)


def test_noisy_measurements_match_the_first_order_deflection_to_the_noise(tmp_path, truth_file):
    """d - C(q) W over 120 poses (360 values): C = J_e K^-1 J_e^T of the truth at q (its
    second-order remainder here is below 1e-7 m, the noise 2e-6 m); the normalised residual
    has mean 0 and standard deviation 1 within the sampling error of 360 draws."""
    noise = 2e-6
    poses = tmp_path / "poses.csv"
    q, loads = write_poses(poses, 120, seed=2)
    out = tmp_path / "m.csv"
    argv = [str(poses), "--truth", str(truth_file), "--noise", str(noise), "--seed", "5"]
    assert sim.main([*argv, "--out", str(out)]) == 0
    table = read_table(out)
    np.testing.assert_array_equal(table.column("sigma_m").to_numpy(), noise)
    d = np.column_stack([table.column(c).to_numpy() for c in sim.DISPLACEMENT_COLUMNS])
    truth = truth_model(str(truth_file))
    kappa = truth.spec.torsional_stiffness
    first = np.empty_like(d)
    for i in range(len(q)):
        jac = truth.elastic_jacobian(truth.robot.q_from_positions(q[i]))[:3]
        first[i] = (jac / kappa) @ jac.T @ loads[i]
    z = ((d - first) / noise).ravel()
    assert abs(z.mean()) < 4 / np.sqrt(z.size)
    assert abs(z.std() - 1) < 0.15
    assert np.abs(first).max() > 50 * noise  # the deflection is far above the noise
    again = tmp_path / "again.csv"
    assert sim.main([*argv, "--out", str(again)]) == 0
    assert read_table(again).equals(table)  # the seed fixes the noise
    other = tmp_path / "other.csv"
    assert sim.main([*argv[:-1], "6", "--out", str(other)]) == 0
    assert not read_table(other).equals(table)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--compliance", "vjm", "--scale", "nope=2"], "not an element or row of 'vjm'"),
        (["--compliance", "vjm", "--scale", "l2.rx=2"], "choose from rail_drive, carriage,"),
        (["--compliance", "vjm", "--scale", "l2=-1"], "must be one number > 0"),
        (["--compliance", "vjm", "--scale", "l2"], "is not NAME=FACTOR"),
        (["--scale", "e3=2"], "go together"),
        (["POSES"], "needs --truth SPEC and --out FILE"),
        (["POSES", "--truth", "vjm", "--out", "OUT", "--noise", "-1"], "must be a finite"),
        (["NOFORCE", "--truth", "vjm", "--out", "OUT"], "lacks the load columns fx, fy, fz"),
        (["--truth", "vjm", "--out", "OUT"], "give POSES"),
    ],
)
def test_bad_input_is_one_line(tmp_path, capsys, argv, words):
    poses = tmp_path / "poses.csv"
    write_poses(poses, 2)
    bare = tmp_path / "bare.csv"
    pacsv.write_csv(pa.table({n: [0.5] for n in RAIL_ARM_JOINTS}), bare)
    replace = {"POSES": str(poses), "NOFORCE": str(bare), "OUT": str(tmp_path / "m.csv")}
    if "--scale" in argv and "--write-truth" not in argv and argv != ["--scale", "e3=2"]:
        argv = [*argv, "--write-truth", str(tmp_path / "t.toml")]
    assert sim.main([replace.get(a, a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("simulate_measurements.py: error: ")
    assert words in err, err
