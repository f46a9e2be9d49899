"""``bag import`` of a log that ends early (a logger killed mid-write), in every format: one
line says that the file ends early and where (issue 27).

A CSV cut in its last row is read to its last whole row (a warning line; in the JSON and the
bag's metadata; ``--strict`` refuses it); a Parquet, HDF5 or MATLAB file cut short is refused
with one line: its columns cannot be read whole.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pandas as pd
import pytest
import scipy.io
import yaml

from stewart_emulator.cli.main import main
from stewart_emulator.io.bag import read_topic
from stewart_emulator.io.provenance import read_provenance

N = 400
MAP = {"time": {"column": "t", "unit": "s"}, "setpoint": {"columns": {"heave": "z"}},
       "imu": {"columns": {"accel_z": "az", "rate_y": "q"}}}


def _frame() -> pd.DataFrame:
    t = np.arange(N) * 0.01
    return pd.DataFrame({"t": t, "z": 0.01 * np.sin(t), "az": 9.81 + 0.1 * np.cos(t),
                         "q": 0.01 * np.cos(3 * t)})


def _import(tmp_path, log, *args, table=None):
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump({**MAP, **({"table": table} if table else {})}))
    out = tmp_path / "out"
    return main(["bag", "import", str(log), "--map", str(m), str(out), *args]), out


def _refused(tmp_path, capsys, log, *must, table=None, args=()) -> str:
    capsys.readouterr()
    before = set(tmp_path.iterdir())
    rc, out = _import(tmp_path, log, *args, table=table)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert f"{log} ends early" in err, err
    for word in must:
        assert word in err, err
    assert not out.exists()
    assert set(tmp_path.iterdir()) - before <= {tmp_path / "m.yaml"}
    return err


def _cut(path, fraction: float = 0.6) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * fraction)])


# --- CSV: the whole rows, and one line -------------------------------------------------------


def test_a_csv_cut_in_its_last_row_is_read_to_its_last_whole_row(tmp_path, capsys):
    log = tmp_path / "log.csv"
    text = _frame().to_csv(index=False)
    lines = text.splitlines()
    cut = "\n".join(lines[:301]) + "\n" + lines[301][:lines[301].index(",") + 3]  # row 301
    log.write_text(cut)
    rc, out = _import(tmp_path, log, "--json", str(tmp_path / "r.json"))
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 0
    warn = [e for e in err if e.startswith("warning:")]
    assert len(warn) == 1, err
    assert f"{log} ends early: its last line (row 301) stops after 2 of 4 fields" in warn[0]
    assert "rows 1-300 imported" in warn[0]
    assert len(read_topic(out, "/stewart/setpoint").t_s) == 300
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["ends_early"] == warn[0][len("warning: "):]
    assert read_provenance(out)["ends_early"] == doc["ends_early"]
    # --strict: refused, nothing written
    import shutil
    shutil.rmtree(out)
    (tmp_path / "r.json").unlink()
    _refused(tmp_path, capsys, log, "row 301", "nothing imported (--strict)",
             args=("--strict",))


def test_a_csv_cut_inside_a_quoted_field(tmp_path, capsys):
    log = tmp_path / "log.csv"
    f = _frame()
    f["note"] = "ok"
    text = f.to_csv(index=False, quoting=1)  # every field quoted
    log.write_text(text[:text.rindex('"ok"') + 2])
    _refused(tmp_path, capsys, log, "inside a quoted field", f"line {N + 1}")


def test_a_whole_csv_without_its_last_line_end_is_read_with_a_note(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text(_frame().to_csv(index=False).rstrip("\n"))
    rc, out = _import(tmp_path, log)
    err = capsys.readouterr().err
    assert rc == 0
    assert len(read_topic(out, "/stewart/setpoint").t_s) == N
    assert f"warning: {log}: its last line (row {N}) has no line end" in err
    assert "ends early" not in err and "ends_early" not in read_provenance(out)


# --- binary formats: refused, one line --------------------------------------------------------


def test_a_parquet_file_cut_short(tmp_path, capsys):
    log = tmp_path / "log.parquet"
    _frame().to_parquet(log)
    _cut(log)
    _refused(tmp_path, capsys, log, "no Parquet footer", f"{log.stat().st_size} bytes")


def test_an_hdf5_file_cut_short(tmp_path, capsys):
    log = tmp_path / "log.h5"
    with h5py.File(log, "w") as f:
        for c, v in _frame().items():
            f.create_dataset(c, data=v.to_numpy())
    whole = log.stat().st_size
    _cut(log)
    _refused(tmp_path, capsys, log, f"{log.stat().st_size} of {whole} bytes", "superblock")


@pytest.mark.parametrize("compressed", [False, True])
def test_a_matlab_v5_file_cut_short_names_the_variable(tmp_path, capsys, compressed):
    log = tmp_path / "log.mat"
    scipy.io.savemat(log, {c: v.to_numpy()[:, None] for c, v in _frame().items()},
                     do_compression=compressed)
    _cut(log, 0.7)
    err = _refused(tmp_path, capsys, log, "variable", "the file has")
    if not compressed:  # four variables of one size: the cut at 70 % falls in the third
        assert "'az'" in err and "2 variable(s) before it are whole" in err, err
    else:
        assert any(f"variable '{c}'" in err for c in _frame().columns), err


def test_a_matlab_v73_file_cut_short(tmp_path, capsys):
    log = tmp_path / "log.mat"
    with h5py.File(log, "w", userblock_size=512) as f:
        for c, v in _frame().items():
            f.create_dataset(c, data=v.to_numpy()[None, :])
    with open(log, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file".ljust(116) + b"\0" * 8 + b"\x00\x02IM")
    _cut(log)
    _refused(tmp_path, capsys, log, "MATLAB v7.3 superblock")


def test_whole_files_of_every_format_say_nothing(tmp_path, capsys):
    """The same logs uncut import with no warning (the checks do not cry wolf)."""
    f = _frame()
    f.to_csv(tmp_path / "a.csv", index=False)
    f.to_parquet(tmp_path / "a.parquet")
    with h5py.File(tmp_path / "a.h5", "w") as h:
        for c, v in f.items():
            h.create_dataset(c, data=v.to_numpy())
    for comp, name in ((False, "a.mat"), (True, "c.mat")):
        scipy.io.savemat(tmp_path / name, {c: v.to_numpy()[:, None] for c, v in f.items()},
                         do_compression=comp)
    for name in ("a.csv", "a.parquet", "a.h5", "a.mat", "c.mat"):
        capsys.readouterr()
        rc, out = _import(tmp_path, tmp_path / name)
        err = capsys.readouterr().err
        assert rc == 0 and "warning" not in err, (name, err)
        import shutil
        shutil.rmtree(out)
