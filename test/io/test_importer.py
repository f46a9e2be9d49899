"""``bag import``: a log exported from a bag and imported again gives the same describing
function (to 1e-6), whatever the units, signs, axes and file format the map declares; bad
maps and bad logs exit 2 with one line and leave nothing behind.

The round trip of the acceptance uses a real pipeline bag (rclpy nodes on DDS, recorded, at
100 Hz with the MPI IMU's noise; about 15 s, ``STEWART_PIPELINE_TESTS=0`` skips it); the
unit, sign and format cases use a simulated bag (test/analysis/simdata.py) so that they run
in a second.
"""

from __future__ import annotations

import math
import os

import h5py
import numpy as np
import pandas as pd
import pytest
import scipy.io
import yaml

from stewart_emulator.cli.analyse import load_signals
from stewart_emulator.cli.main import main
from stewart_emulator.analysis.describing import estimate_describing_function
from stewart_emulator.core.frames import GRAVITY_M_S2, STANDARD_GRAVITY_M_S2
from stewart_emulator.core.model import Model
from stewart_emulator.io.bag import list_topics, read_topic
from test.analysis.simdata import imu_values, simulate, write_bag

SP, IMU = "/stewart/setpoint", "/stewart/imu/data"
POSE_COLS = ("surge", "sway", "heave", "roll", "pitch", "yaw")
IMU_COLS = ("accel_x", "accel_y", "accel_z", "rate_x", "rate_y", "rate_z",
            "qx", "qy", "qz", "qw")
#: The round trip changes nothing but float rounding (Euler angles through quaternions):
#: the describing function must agree far inside the acceptance's 1e-6.
TOL = 1e-6


def export_frame(bag) -> pd.DataFrame:
    """The bag's setpoint and IMU as one outer-joined table on the integer-ns stamp (the
    shape of a merged lab log: a row has the setpoint, the IMU, or both)."""
    sp, imu = read_topic(bag, SP), read_topic(bag, IMU)
    a = pd.DataFrame(sp.values, columns=[f"sp_{c}" for c in POSE_COLS])
    a["t_ns"] = np.round(sp.t_s * 1e9).astype(np.int64)
    b = pd.DataFrame(imu.values, columns=[f"imu_{c}" for c in IMU_COLS])
    b["t_ns"] = np.round(imu.t_s * 1e9).astype(np.int64)
    return a.merge(b, on="t_ns", how="outer").sort_values("t_ns").reset_index(drop=True)


def si_map(time_unit: str = "ns") -> dict:
    return {"time": {"column": "t_ns", "unit": time_unit},
            "setpoint": {"columns": {c: f"sp_{c}" for c in POSE_COLS}},
            "imu": {"frame_id": "imu_link", "columns": {c: f"imu_{c}" for c in IMU_COLS}}}


def describing(bag, dof, period_s=None):
    inp, out, dof, d_in, d_out, _ = load_signals(str(bag), None, None, dof)
    return estimate_describing_function(inp, out, dof, d_in, d_out, period_s=period_s)


def assert_same_df(a, b, tol=TOL):
    assert np.array_equal(a.freq_hz, b.freq_hz)
    assert np.max(np.abs(a.gain / b.gain - 1.0)) < tol
    assert np.max(np.abs(a.phase_deg - b.phase_deg)) < tol * 57.3
    # interval ends near 1 (gain): relative; a lower end clipped at 0 stays 0
    ca, cb = np.asarray(a.gain_ci95), np.asarray(b.gain_ci95)
    assert np.all(np.abs(ca - cb) <= tol * np.maximum(np.abs(cb), 1.0))


def _write_map(path, doc) -> str:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def _import(tmp_path, log, cmap, name="imported"):
    out = tmp_path / name
    rc = main(["bag", "import", str(log), "--map", _write_map(tmp_path / f"{name}.yaml",
                                                               cmap), str(out)])
    assert rc == 0
    return out


# --- the round trip on a real pipeline bag ---------------------------------------------------


@pytest.fixture(scope="module")
def pipeline_bag(tmp_path_factory):
    from stewart_emulator.core.scenario import scenario_from_dict
    from stewart_emulator.resources import config_path
    from stewart_emulator.ros.runner import run_scenario

    sc = scenario_from_dict({
        "name": "import-roundtrip", "model": str(config_path("models", "mpi_reduced_fb5.yaml")),
        "rate_hz": 100, "command_rate_hz": 100, "host": "none",
        "imu": {"profile": "mpi_imu", "rate_hz": 100, "seed": 3}, "lead_s": 0.5,
        "tail_s": 0.3, "signals": [{"type": "multisine", "dof": "heave", "period_s": 4.0,
                                    "n_periods": 3, "fade_s": 0.5, "lines": [1, 2, 3, 5, 8]}]})
    bag = tmp_path_factory.mktemp("pipeline") / "bag"
    run_scenario(sc, bag)
    return bag


@pytest.mark.slow
@pytest.mark.pipeline
@pytest.mark.skipif(os.environ.get("STEWART_PIPELINE_TESTS") == "0",
                    reason="STEWART_PIPELINE_TESTS=0 skips the real-pipeline tests")
def test_csv_export_of_a_pipeline_bag_imports_to_the_same_describing_function(
        pipeline_bag, tmp_path):
    log = tmp_path / "log.csv"
    export_frame(pipeline_bag).to_csv(log, index=False)
    out = _import(tmp_path, log, si_map())
    assert set(list_topics(out)) == {SP, IMU}
    for topic in (SP, IMU):  # the stamps themselves come back exactly
        assert np.array_equal(read_topic(out, topic).t_s, read_topic(pipeline_bag, topic).t_s)
    # the period is given: the period search does not find 4 s on this short record by
    # itself (it finds 3.98 s and one period), and the round trip is about the data anyway
    assert_same_df(describing(out, "heave", 4.0), describing(pipeline_bag, "heave", 4.0))


# --- units, signs, axes ----------------------------------------------------------------------


@pytest.fixture(scope="module", params=["heave", "pitch"])
def sim_bag(request, tmp_path_factory):
    """A simulated bag (setpoint + IMU, noise, fixed seed) driving ``heave`` or ``pitch``."""
    run = simulate(Model.reduced(5.0, 0.035), request.param, rate_hz=100.0, n_periods=3,
                   period_s=4.0, lines=[1, 2, 3, 5, 8])
    bag = tmp_path_factory.mktemp(f"sim_{request.param}") / "bag"
    write_bag(bag, run, imu_values(run, accel_noise=0.02, gyro_noise=0.002, seed=5),
              pose=False)
    return request.param, bag


def lab_frame(bag) -> pd.DataFrame:
    """The bag as an aerospace lab logs it: z down, time in ms from the first row, mm, deg,
    g (standard gravity, 9.80665 m/s^2; an accelerometer at rest reads -1 g on its z), deg/s,
    attitude as Euler angles."""
    from stewart_emulator.core.frames import quat_to_euler

    f = export_frame(bag)
    t0 = int(f["t_ns"].iloc[0])
    flip = {"x": 1.0, "y": -1.0, "z": -1.0}
    out = pd.DataFrame({"time_ms": (f["t_ns"] - t0) / 1e6})
    for c, ax in zip(("surge", "sway", "heave"), "xyz"):
        out[f"{c}_mm"] = 1e3 * flip[ax] * f[f"sp_{c}"]
    for c, ax in zip(("roll", "pitch", "yaw"), "xyz"):
        out[f"{c}_deg"] = np.degrees(flip[ax] * f[f"sp_{c}"])
    for ax in "xyz":
        out[f"a{ax}_g"] = flip[ax] * f[f"imu_accel_{ax}"] / STANDARD_GRAVITY_M_S2
        out[f"w{ax}_dps"] = np.degrees(flip[ax] * f[f"imu_rate_{ax}"])
    q = f[[f"imu_{c}" for c in ("qx", "qy", "qz", "qw")]].to_numpy()
    rpy = np.full((len(f), 3), np.nan)
    ok = ~np.isnan(q[:, 3])
    rpy[ok] = quat_to_euler(q[ok])
    for j, (c, ax) in enumerate(zip(("roll", "pitch", "yaw"), "xyz")):
        out[f"att_{c}_deg"] = np.degrees(flip[ax] * rpy[:, j])
    return out, t0


def lab_map(t0_ns: int) -> dict:
    return {
        "time": {"column": "time_ms", "unit": "ms", "start": int(t0_ns)},
        "setpoint": {"axes": "aerospace", "columns": {
            **{c: {"column": f"{c}_mm", "unit": "mm"} for c in ("surge", "sway", "heave")},
            **{c: {"column": f"{c}_deg", "unit": "deg"} for c in ("roll", "pitch", "yaw")}}},
        "imu": {"axes": "aerospace", "columns": {
            **{f"accel_{ax}": {"column": f"a{ax}_g", "unit": "g"} for ax in "xyz"},
            **{f"rate_{ax}": {"column": f"w{ax}_dps", "unit": "deg/s"} for ax in "xyz"},
            **{c: {"column": f"att_{c}_deg", "unit": "deg"} for c in ("roll", "pitch", "yaw")}}},
    }


def test_map_in_lab_units_signs_and_aerospace_axes(sim_bag, tmp_path):
    """mm, deg, g, deg/s, z down, time in ms from a given start: the same describing
    function; a sign left out of the map turns the phase by 180 deg."""
    dof, bag = sim_bag
    frame, t0 = lab_frame(bag)
    log = tmp_path / "lab.csv"
    frame.to_csv(log, index=False)
    out = _import(tmp_path, log, lab_map(t0))
    imu = read_topic(out, IMU)
    assert abs(np.median(imu.column("accel_z_m_s2")) - GRAVITY_M_S2) < 0.1  # +g up at rest
    assert_same_df(describing(out, dof), describing(bag, dof), tol=1e-6)
    wrong = lab_map(t0)
    wrong["setpoint"]["axes"] = "rep103"  # the setpoint left in z-down: a sign error
    bad = _import(tmp_path, log, wrong, "wrong")
    phase = describing(bad, dof).phase_deg - describing(bag, dof).phase_deg
    assert np.allclose(np.abs((phase + 180.0) % 360.0 - 180.0), 180.0, atol=1e-6)


# --- formats ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def heave_bag(tmp_path_factory):
    run = simulate(Model.reduced(5.0, 0.035), "heave", rate_hz=100.0, n_periods=3,
                   period_s=4.0, lines=[1, 2, 3, 5, 8])
    bag = tmp_path_factory.mktemp("heave") / "bag"
    write_bag(bag, run, imu_values(run, accel_noise=0.02, seed=2), pose=False)
    return bag


def _same_bag(a, b) -> None:
    for topic in (SP, IMU):
        x, y = read_topic(a, topic), read_topic(b, topic)
        assert np.array_equal(x.t_s, y.t_s)
        assert np.allclose(x.values, y.values, rtol=0, atol=1e-12)


def test_parquet_hdf5_and_mat_read_as_the_csv(heave_bag, tmp_path):
    frame = export_frame(heave_bag)
    csv = tmp_path / "log.csv"
    frame.to_csv(csv, index=False)
    ref = _import(tmp_path, csv, si_map(), "from_csv")
    _same_bag(ref, heave_bag)
    # Parquet (pyarrow), time as a zone-aware datetime column
    pq = tmp_path / "log.parquet"
    dated = frame.drop(columns="t_ns")
    dated.insert(0, "t_ns", pd.to_datetime(frame["t_ns"], unit="ns", utc=True))
    dated.to_parquet(pq)
    _same_bag(_import(tmp_path, pq, si_map("datetime"), "from_parquet"), ref)
    # HDF5: a group of 1-D datasets, and a compound dataset
    h5 = tmp_path / "log.h5"
    with h5py.File(h5, "w") as f:
        g = f.create_group("run/log")
        for c in frame.columns:
            g.create_dataset(c, data=frame[c].to_numpy())
        f.create_dataset("table", data=frame.to_records(index=False))
    for table, name in (("run/log", "from_h5_group"), ("table", "from_h5_compound")):
        _same_bag(_import(tmp_path, h5, {**si_map(), "table": table}, name), ref)
    # MATLAB v5 (scipy.io.savemat): a struct of column vectors; time in s (floats round to
    # the ns, the stamps of the bag)
    mat = tmp_path / "log.mat"
    cols = {c: frame[c].to_numpy(dtype=float)[:, None] for c in frame.columns if c != "t_ns"}
    cols["t_s"] = (frame["t_ns"].to_numpy() - 1_000_000_000_000)[:, None] / 1e9
    scipy.io.savemat(mat, {"check": cols})
    m = {**si_map("s"), "table": "check"}
    m["time"] = {"column": "t_s", "unit": "s", "start": 1_000_000_000_000}
    _same_bag(_import(tmp_path, mat, m, "from_mat"), ref)
    # MATLAB v7.3: HDF5 behind MATLAB's 512-byte header, columns stored as 1 x n
    mat73 = tmp_path / "log73.mat"
    with h5py.File(mat73, "w", userblock_size=512) as f:
        g = f.create_group("check")
        for c, v in cols.items():
            g.create_dataset(c, data=v.T)
    with open(mat73, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 8 + b"\x00\x02IM")
    _same_bag(_import(tmp_path, mat73, m, "from_mat73"), ref)


# --- bad maps and bad logs: exit 2, one line, nothing left ----------------------------------


def _fails(tmp_path, capsys, log, cmap, *must) -> str:
    out = tmp_path / "out"
    mp = tmp_path / "m.yaml"
    if isinstance(cmap, str):
        mp.write_text(cmap)
    else:
        _write_map(mp, cmap)
    before = set(tmp_path.iterdir())
    rc = main(["bag", "import", str(log), "--map", str(mp), str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for word in must:
        assert word in err, err
    assert set(tmp_path.iterdir()) == before  # no bag, no temporary directory
    return err


@pytest.fixture()
def small_log(tmp_path):
    t = np.arange(200) * 10_000_000
    f = pd.DataFrame({"t_ns": t, **{f"sp_{c}": 0.0 for c in POSE_COLS},
                      **{f"imu_{c}": 0.0 for c in IMU_COLS}})
    f["sp_heave"] = 0.01 * np.sin(t / 1e9)
    f["imu_accel_z"] = GRAVITY_M_S2
    f["imu_qw"] = 1.0
    return f


def test_bad_maps_exit_2_naming_the_key(small_log, tmp_path, capsys):
    log = tmp_path / "log.csv"
    small_log.to_csv(log, index=False)
    m = si_map()
    m["setpoint"]["columns"]["heave"] = {"column": "sp_heave", "unit": "deg"}
    _fails(tmp_path, capsys, log, m, "setpoint.columns.heave.unit", "'deg'")
    m = si_map()
    m["imu"]["columns"]["accel_q"] = "x"
    _fails(tmp_path, capsys, log, m, "imu.columns", "'accel_q'")
    m = si_map()
    del m["time"]
    _fails(tmp_path, capsys, log, m, "time")
    m = si_map()
    m["imu"]["axes"] = "ned"
    _fails(tmp_path, capsys, log, m, "imu.axes")
    m = si_map()
    m["setpoint"]["columns"]["heave"] = {"column": "sp_heave", "sign": 2}
    _fails(tmp_path, capsys, log, m, "sign")
    _fails(tmp_path, capsys, log, "time: [unclosed", "not valid YAML")


def test_bad_logs_exit_2_naming_the_column_or_row(small_log, tmp_path, capsys):
    log = tmp_path / "log.csv"
    small_log.drop(columns="imu_accel_y").to_csv(log, index=False)
    _fails(tmp_path, capsys, log, si_map(), "'imu_accel_y'")
    f = small_log.astype({"imu_accel_z": object})
    f.loc[57, "imu_accel_z"] = "9.8l"
    f.to_csv(log, index=False)
    _fails(tmp_path, capsys, log, si_map(), "row 58", "'imu_accel_z'", "9.8l")
    f = small_log.copy()
    f.loc[120, "t_ns"] = f.loc[119, "t_ns"]
    f.to_csv(log, index=False)
    _fails(tmp_path, capsys, log, si_map(), "row 121", "does not increase")
    f = small_log.copy()
    f.loc[30, "imu_rate_x"] = math.nan
    f.to_csv(log, index=False)
    _fails(tmp_path, capsys, log, si_map(), "row 31", "'imu_rate_x'", "empty")
    log.write_bytes(b"\x89HDF\r\n\x1a\n garbage")
    _fails(tmp_path, capsys, log, {**si_map(), "format": "hdf5"}, "not a readable HDF5")
    _fails(tmp_path, capsys, tmp_path / "missing.csv", si_map(), "no such file")


def test_existing_output_is_never_overwritten(small_log, tmp_path, capsys):
    log = tmp_path / "log.csv"
    small_log.to_csv(log, index=False)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "keep").write_text("x")
    _fails(tmp_path, capsys, log, si_map(), "already exists")
    assert (tmp_path / "out" / "keep").read_text() == "x"


def test_unknown_attitude_is_marked_and_analysed_as_level(small_log, tmp_path):
    """No attitude columns: identity quaternion with orientation_covariance[0] = -1
    (REP-145, as the IMU node marks it)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    log = tmp_path / "log.csv"
    small_log.to_csv(log, index=False)
    m = si_map()
    for c in ("qx", "qy", "qz", "qw"):
        del m["imu"]["columns"][c]
    out = _import(tmp_path, log, m)
    with AnyReader([out], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conn = next(c for c in r.connections if c.topic == IMU)
        _, _, raw = next(r.messages(connections=[conn]))
        msg = r.deserialize(raw, conn.msgtype)
    assert msg.orientation_covariance[0] == -1.0 and msg.orientation.w == 1.0
    assert msg.linear_acceleration.z == pytest.approx(GRAVITY_M_S2)
