"""``bag import``'s times (issue 27): the start of a log that counts from its run's start --
``--start``, a header line, the file name -- ISO 8601 date-time columns in every format, and
integer nanoseconds kept exactly.

Stamps are read back with rosbags (``header.stamp`` as integers), not through the package's
float seconds, so that a nanosecond off is seen.
"""

from __future__ import annotations

import h5py
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import scipy.io
import yaml

from stewart_emulator.cli.main import main
from stewart_emulator.io.log_times import iso_text_ns

SP, IMU = "/stewart/setpoint", "/stewart/imu/data"
#: 2026-12-01T07:00:00Z, and an odd number of ns past it (no float64 holds it exactly)
T0 = 1_796_108_400_000_000_000
ODD = 123_456_789
N = 50


def stamps(bag, topic=SP) -> np.ndarray:
    """``header.stamp`` of every message on ``topic`` as integer ns (rosbags)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        conns = [c for c in r.connections if c.topic == topic]
        for conn, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, conn.msgtype)
            out.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
    return np.asarray(out, dtype=np.int64)


def _map(path, time: dict, **extra) -> str:
    doc = {"time": time, "setpoint": {"columns": {"heave": "z"}},
           "imu": {"columns": {"accel_z": "az"}}, **extra}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


def _run(tmp_path, log, time: dict, *args, name="out", **extra):
    out = tmp_path / name
    rc = main(["bag", "import", str(log), "--map", _map(tmp_path / f"{name}.yaml", time,
                                                        **extra), str(out), *args])
    return rc, out


def _imported(tmp_path, log, time, *args, name="out", **extra):
    rc, out = _run(tmp_path, log, time, *args, name=name, **extra)
    assert rc == 0
    return out


def _fails(tmp_path, capsys, log, time, *args, must=(), **extra) -> str:
    capsys.readouterr()
    before = set(tmp_path.iterdir())
    rc, _ = _run(tmp_path, log, time, *args, name="failed", **extra)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for word in must:
        assert word in err, err
    assert set(tmp_path.iterdir()) - before <= {tmp_path / "failed.yaml"}  # no bag left
    return err


def _values() -> dict:
    k = np.arange(N)
    return {"z": 0.01 * np.sin(k / 5.0), "az": 9.81 + 0.1 * np.cos(k / 5.0)}


def _relative_csv(path, header: str = "") -> None:
    """A log that counts seconds from its run's start (10 ms rows)."""
    f = pd.DataFrame({"t": [f"{0.01 * k:.2f}" for k in range(N)], **_values()})
    path.write_text(header + f.to_csv(index=False))


# --- the start ------------------------------------------------------------------------------


def test_start_from_the_option_wins_over_the_map(tmp_path, capsys):
    log = tmp_path / "run.csv"
    _relative_csv(log)
    time = {"column": "t", "unit": "s", "start": "2020-01-01T00:00:00Z"}
    out = _imported(tmp_path, log, time, "--start", "2026-12-01T08:00:00.123456789+01:00")
    assert stamps(out)[0] == T0 + ODD
    assert np.array_equal(np.diff(stamps(out)), np.full(N - 1, 10_000_000))
    assert "time 0: --start 2026-12-01T08:00:00.123456789+01:00" in capsys.readouterr().err
    # integer ns, and a naive time in the map's zone
    out = _imported(tmp_path, log, {**time, "zone": "Europe/Berlin"}, "--start",
                    "2026-12-01T08:00:00", name="naive")
    assert stamps(out)[0] == T0
    out = _imported(tmp_path, log, time, "--start", str(T0 + 7), name="ns")
    assert stamps(out)[0] == T0 + 7
    # without --start the map's start holds
    out = _imported(tmp_path, log, time, name="map")
    assert stamps(out)[0] == iso_text_ns("2020-01-01T00:00:00Z")


def test_start_from_a_header_line(tmp_path, capsys):
    log = tmp_path / "run.csv"
    _relative_csv(log, "# rig: SRS\n# started 2026-12-01 08:00:00.5 +0100 by operator\n")
    time = {"column": "t", "unit": "s", "start": {
        "header": r"started (?P<start>\S+ \S+ [+-]\d{4})", "format": "%Y-%m-%d %H:%M:%S.%f %z"}}
    out = _imported(tmp_path, log, time)
    assert stamps(out)[0] == T0 + 500_000_000
    assert "time 0: header line '# started 2026-12-01" in capsys.readouterr().err
    # ISO 8601 by default; the pattern's first group
    _relative_csv(log, "start_time,2026-12-01T07:00:00.000000123Z\n")
    time = {"column": "t", "unit": "s", "start": {"header": r"^start_time,(\S+)"}}
    out = _imported(tmp_path, log, time, name="iso", csv={"skiprows": 1})
    assert stamps(out)[0] == T0 + 123
    # a header the pattern does not match: one line, nothing written
    _relative_csv(log, "# nothing here\n")
    _fails(tmp_path, capsys, log, time, must=("no header line matches", "start_time"))


def test_start_from_the_file_name_in_a_zone(tmp_path, capsys):
    """One map for every day: the date is in each file's name (local time, Berlin)."""
    time = {"column": "t", "unit": "s", "zone": "Europe/Berlin",
            "start": {"file_name": r"check_(\d{8}_\d{6})", "format": "%Y%m%d_%H%M%S"}}
    starts = []
    for day, name in ((1, "check_20261201_080000.csv"), (2, "check_20260702_090000.csv")):
        log = tmp_path / name
        _relative_csv(log)
        starts.append(stamps(_imported(tmp_path, log, time, name=f"day{day}"))[0])
    assert starts == [T0, iso_text_ns("2026-07-02T07:00:00Z")]  # CET, then CEST
    assert "file name 'check_20260702_090000.csv'" in capsys.readouterr().err
    _relative_csv(tmp_path / "unnamed.csv")
    _fails(tmp_path, capsys, tmp_path / "unnamed.csv", time,
           must=("the file name matches", "unnamed.csv"))
    # a path pattern: the date in the directory's name
    d = tmp_path / "2026-12-01T07-00-00Z"
    d.mkdir()
    _relative_csv(d / "log.csv")
    time = {"column": "t", "unit": "s", "start": {
        "path": r"/(\d{4}-\d\d-\d\dT\d\d-\d\d-\d\dZ)/", "format": "%Y-%m-%dT%H-%M-%SZ"}}
    assert stamps(_imported(tmp_path, d / "log.csv", time, name="bypath"))[0] == T0


def test_start_from_header_lines_of_binary_formats(tmp_path):
    """Parquet key-value metadata, HDF5 attributes, a MATLAB text variable: each a header
    line ``name: value`` the same pattern reads."""
    v = _values()
    t = np.arange(N) * 0.01
    time = {"column": "t", "unit": "s", "start": {"header": r"^start: (.+)$"}}
    when = "2026-12-01T08:00:00+01:00"
    table = pa.table({"t": t, **v}).replace_schema_metadata({"start": when})
    pq.write_table(table, tmp_path / "log.parquet")
    with h5py.File(tmp_path / "log.h5", "w") as f:
        f.attrs["start"] = when
        for k, x in {"t": t, **v}.items():
            f.create_dataset(k, data=x)
    scipy.io.savemat(tmp_path / "log.mat", {"start": when, "t": t[:, None],
                                            **{k: x[:, None] for k, x in v.items()}})
    for name in ("log.parquet", "log.h5", "log.mat"):
        out = _imported(tmp_path, tmp_path / name, time, name=name.replace(".", "_"))
        assert stamps(out)[0] == T0, name


def test_start_refused_for_a_date_column_and_bad_values(tmp_path, capsys):
    log = tmp_path / "dated.csv"
    f = pd.DataFrame({"t": [f"2026-12-01T07:00:{k / 100:05.2f}Z" for k in range(N)],
                      **_values()})
    f.to_csv(log, index=False)
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "datetime"}, "--start",
           "2026-12-01T00:00:00Z", must=("--start", "holds dates"))
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "s"}, "--start", "yesterday",
           must=("--start", "'yesterday'"))
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "s", "zone": "Mars/Olympus"},
           must=("time.zone", "Mars/Olympus"))
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "datetime",
                                   "start": {"header": "x"}}, must=("time.start", "dates"))
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "s", "start": {"header": "("}},
           must=("time.start.header", "regular expression"))


# --- ISO 8601 date-time columns -------------------------------------------------------------


def _iso_texts(zone: str) -> tuple[list[str], np.ndarray]:
    """Date-time texts 10 ms apart with nanosecond fractions, and their true ns (UTC)."""
    ns = T0 + ODD + np.arange(N, dtype=np.int64) * 10_000_001
    out = []
    for x in ns:
        sec, frac = divmod(int(x), 1_000_000_000)
        if zone == "Z":
            base = pd.Timestamp(sec, unit="s", tz="UTC").strftime("%Y-%m-%dT%H:%M:%S")
            out.append(f"{base}.{frac:09d}Z")
        elif zone == "+02:00":
            base = pd.Timestamp(sec, unit="s", tz="UTC").tz_convert("+02:00").strftime(
                "%Y-%m-%dT%H:%M:%S")
            out.append(f"{base}.{frac:09d}+02:00")
        else:  # naive: a wall time in Europe/Berlin (CET, +01:00 in December)
            base = pd.Timestamp(sec, unit="s", tz="UTC").tz_convert("Europe/Berlin").strftime(
                "%Y-%m-%d %H:%M:%S")
            out.append(f"{base}.{frac:09d}")
    return out, ns


@pytest.mark.parametrize("zone", ["Z", "+02:00", "naive"])
def test_iso_strings_in_csv_parquet_hdf5_and_mat(tmp_path, zone):
    texts, ns = _iso_texts(zone)
    v = _values()
    time = {"column": "t", "unit": "datetime"}
    if zone == "naive":
        time["zone"] = "Europe/Berlin"
    logs = {}
    logs["csv"] = tmp_path / "log.csv"
    pd.DataFrame({"t": texts, **v}).to_csv(logs["csv"], index=False)
    logs["parquet"] = tmp_path / "log.parquet"
    pd.DataFrame({"t": texts, **v}).to_parquet(logs["parquet"])
    logs["h5 (text)"] = tmp_path / "log_vlen.h5"
    with h5py.File(logs["h5 (text)"], "w") as f:
        f.create_dataset("t", data=texts, dtype=h5py.string_dtype())
        for k, x in v.items():
            f.create_dataset(k, data=x)
    logs["h5 (bytes)"] = tmp_path / "log_fixed.h5"
    with h5py.File(logs["h5 (bytes)"], "w") as f:
        f.create_dataset("t", data=np.array([s.encode() for s in texts]))
        for k, x in v.items():
            f.create_dataset(k, data=x)
    logs["mat (char matrix)"] = tmp_path / "log_char.mat"
    scipy.io.savemat(logs["mat (char matrix)"], {"t": np.array(texts), **{
        k: x[:, None] for k, x in v.items()}})
    logs["mat (cellstr)"] = tmp_path / "log_cell.mat"
    scipy.io.savemat(logs["mat (cellstr)"], {"t": np.array(texts, dtype=object)[:, None], **{
        k: x[:, None] for k, x in v.items()}})
    logs["mat v7.3 (char matrix)"] = tmp_path / "log73.mat"
    with h5py.File(logs["mat v7.3 (char matrix)"], "w", userblock_size=512) as f:
        width = max(len(s) for s in texts)
        chars = np.array([[ord(c) for c in s.ljust(width)] for s in texts], dtype=np.uint16)
        d = f.create_dataset("t", data=chars.T)  # MATLAB stores column-major
        d.attrs["MATLAB_class"] = np.bytes_("char")
        for k, x in v.items():
            f.create_dataset(k, data=x[None, :]).attrs["MATLAB_class"] = np.bytes_("double")
    with open(logs["mat v7.3 (char matrix)"], "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 8 + b"\x00\x02IM")
    for what, log in logs.items():
        out = _imported(tmp_path, log, time, name=f"out_{log.stem}_{log.suffix[1:]}")
        assert np.array_equal(stamps(out), ns), what
        assert np.array_equal(stamps(out, IMU), ns), what


def test_a_bad_date_names_its_row(tmp_path, capsys):
    texts, _ = _iso_texts("Z")
    texts[17] = "2026-12-01T25:00:00Z"
    log = tmp_path / "log.csv"
    pd.DataFrame({"t": texts, **_values()}).to_csv(log, index=False)
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "datetime"},
           must=("row 18", "'t'", "25:00:00", "not an ISO 8601 date-time"))
    # numbers in a column said to hold dates
    pd.DataFrame({"t": np.arange(N) * 0.01, **_values()}).to_csv(log, index=False)
    _fails(tmp_path, capsys, log, {"column": "t", "unit": "datetime"},
           must=("row 1", "not an ISO 8601 date-time", "give the column's unit"))
    with h5py.File(tmp_path / "log.h5", "w") as f:  # a numeric column of a binary format
        for k, x in {"t": np.arange(N) * 0.01, **_values()}.items():
            f.create_dataset(k, data=x)
    _fails(tmp_path, capsys, tmp_path / "log.h5", {"column": "t", "unit": "datetime"},
           must=("holds numbers, not dates",))


def test_a_wall_time_in_a_daylight_saving_gap_is_refused(tmp_path, capsys):
    log = tmp_path / "log.csv"
    texts = [f"2026-03-29 01:59:{59 + k / 100:05.2f}" for k in range(N)]
    texts[7:] = [f"2026-03-29 02:30:{k / 100:05.2f}" for k in range(N - 7)]  # not in Berlin
    pd.DataFrame({"t": texts, **_values()}).to_csv(log, index=False)
    zone = {"column": "t", "unit": "datetime", "zone": "Europe/Berlin"}
    _fails(tmp_path, capsys, log, zone, must=("row 8", "2026-03-29T02:30:00 does not exist",
                                              "daylight-saving gap"))
    texts = [f"2026-10-25 02:30:{k / 100:05.2f}" for k in range(N)]  # twice in Berlin
    pd.DataFrame({"t": texts, **_values()}).to_csv(log, index=False)
    _fails(tmp_path, capsys, log, zone, must=("row 1", "ambiguous", "with its offset"))
    # the same wall times with their offsets are read
    texts = [f"2026-10-25 02:30:{k / 100:05.2f}+01:00" for k in range(N)]
    pd.DataFrame({"t": texts, **_values()}).to_csv(log, index=False)
    out = _imported(tmp_path, log, zone)
    assert stamps(out)[0] == iso_text_ns("2026-10-25T01:30:00Z")


# --- integers exactly -----------------------------------------------------------------------


def _merged_epoch_frame() -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """An outer-joined log with one epoch-ns time column per stream: the setpoint's rows leave
    the IMU's time empty and the other way round (what made a column float before)."""
    sp_ns = T0 + ODD + np.arange(N, dtype=np.int64) * 10_000_001
    imu_ns = sp_ns + 3
    v = _values()
    empty = pd.array([None] * N, dtype="Int64")
    a = pd.DataFrame({"t_sp": pd.array(sp_ns, dtype="Int64"), "z": v["z"], "t_imu": empty,
                      "az": np.nan})
    b = pd.DataFrame({"t_sp": empty, "z": np.nan, "t_imu": pd.array(imu_ns, dtype="Int64"),
                      "az": v["az"]})
    f = pd.concat([a, b], ignore_index=True)  # rows alternate: setpoint, IMU, setpoint ...
    f = f.iloc[np.argsort(np.r_[np.arange(N) * 2, np.arange(N) * 2 + 1], kind="stable")]
    f = f.reset_index(drop=True)
    assert f["t_sp"].dtype == "Int64" and int(f["t_sp"].iloc[0]) == sp_ns[0]
    return f, sp_ns, imu_ns


def _merged_map_time():
    return {"column": "t_sp", "unit": "ns"}, {"time": {"column": "t_imu", "unit": "ns"},
                                              "columns": {"accel_z": "az"}}


def test_integer_epoch_ns_round_trip_exactly_in_every_format(tmp_path, capsys):
    f, sp_ns, imu_ns = _merged_epoch_frame()
    time, imu = _merged_map_time()
    assert int(float(sp_ns[0])) != int(sp_ns[0])  # a float64 loses it (256 ns spacing)
    f.to_csv(tmp_path / "log.csv", index=False)
    f.to_parquet(tmp_path / "log.parquet")  # nullable int64 columns
    for name in ("log.csv", "log.parquet"):
        out = _imported(tmp_path, tmp_path / name, time, name=name.replace(".", "_"), imu=imu)
        assert np.array_equal(stamps(out, SP), sp_ns), name
        assert np.array_equal(stamps(out, IMU), imu_ns), name
    with h5py.File(tmp_path / "log.h5", "w") as h:  # HDF5 and MATLAB: no empty cells
        for k, x in {"t": sp_ns, **_values()}.items():
            h.create_dataset(f"log/{k}", data=x)
    scipy.io.savemat(tmp_path / "log.mat", {"t": sp_ns[:, None], **{
        k: x[:, None] for k, x in _values().items()}})
    for name, table in (("log.h5", {"table": "log"}), ("log.mat", {})):
        out = _imported(tmp_path, tmp_path / name, {"column": "t", "unit": "ns"},
                        name=name.replace(".", "_"), **table)
        assert np.array_equal(stamps(out, SP), sp_ns), name
    assert "warning" not in capsys.readouterr().err
    # seconds as decimal text with nine decimals: exact too
    g = pd.DataFrame({"t": [f"{x // 10**9}.{x % 10**9:09d}" for x in sp_ns], **_values()})
    g.to_csv(tmp_path / "secs.csv", index=False)
    out = _imported(tmp_path, tmp_path / "secs.csv", {"column": "t", "unit": "s"}, name="secs")
    assert np.array_equal(stamps(out, SP), sp_ns)


def test_a_float_epoch_column_says_what_it_resolves(tmp_path, capsys):
    """A float64 epoch in s cannot hold every ns: each stamp is the float's own value to the
    ns (no second rounding of the product), and one warning line says so."""
    f, sp_ns, _ = _merged_epoch_frame()
    secs = sp_ns / 1e9
    with h5py.File(tmp_path / "log.h5", "w") as h:
        h.create_dataset("t", data=secs)
        for k, x in _values().items():
            h.create_dataset(k, data=x)
    out = _imported(tmp_path, tmp_path / "log.h5", {"column": "t", "unit": "s"})
    from decimal import Decimal
    exact = np.array([int((Decimal(float(x)) * 10**9).to_integral_value()) for x in secs])
    assert np.array_equal(stamps(out), exact)
    err = capsys.readouterr().err
    assert "warning:" in err and "floating point" in err and "238 ns" in err
