"""Reading a lab's log for ``bag import``: one reader per format, each with the format's own
library, each handing out the same :class:`Table` -- the columns, the file's header lines (for
a start time read by a pattern), and what it found at the file's end.

* CSV: ``pandas.read_csv``, time columns as text (parsed exactly by :mod:`.log_times`);
  header lines: those before the first data row; a last line cut short: the whole rows are
  read and one line says so.
* Parquet: pyarrow; header lines: the file's key-value metadata as ``key: value``; no footer
  at its end: refused in one line.
* HDF5 and MATLAB v7.3: h5py; header lines: the attributes of the root and of the table as
  ``name: value`` (MATLAB: its text header and top-level char variables too); shorter than
  its superblock says: refused in one line.
* MATLAB v5/v7: :func:`scipy.io.loadmat`; header lines: its 116-byte text header and
  top-level text variables; a variable cut short: refused in one line naming it.

Rows count from 1, the first data row.  Errors are
:class:`~stewart_emulator.errors.LogFormatError`, one line naming the file.
"""

from __future__ import annotations

import csv
import io
import re
import struct
import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from stewart_emulator.errors import LogFormatError

#: File formats by extension (``format:`` in the map overrides).
FORMATS = {".csv": "csv", ".txt": "csv", ".tsv": "csv", ".parquet": "parquet",
           ".pq": "parquet", ".h5": "hdf5", ".hdf5": "hdf5", ".hdf": "hdf5", ".mat": "mat"}
#: How many leading lines of a CSV may be header lines (comments, skipped rows, the names).
MAX_HEADER_LINES = 1000
_CUT = "cut off while being written?"


@dataclass(frozen=True)
class Table:
    """Columns of a log: name -> 1-D array (all of one length ``n_rows``).

    Attributes
    ----------
    header : the file's header lines (see the module docstring, per format).
    notes : warnings about the file, one line each (a last line without its line end, ...).
    ends_early : '' for a whole file; else one line: where it ends (the rows before it are
        the table).
    decimal : the decimal mark of text columns (a CSV's ``decimal:``).
    """

    path: Path
    columns: dict
    n_rows: int
    header: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    ends_early: str = ""
    decimal: str = "."

    def get(self, name: str, what: str) -> np.ndarray:
        if name not in self.columns:
            have = ", ".join(list(self.columns)[:20]) or "none"
            raise LogFormatError(f"{self.path}: no column {name!r} ({what}; columns: {have})")
        return self.columns[name]


@dataclass(frozen=True)
class _Read:
    columns: dict
    header: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    ends_early: str = ""


def file_format(path: Path, cmap) -> str:
    fmt = cmap.format or FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise LogFormatError(f"{path}: cannot tell the format from the extension "
                             f"{path.suffix!r}; set 'format:' in the map (csv, parquet, "
                             "hdf5, mat)")
    return fmt


def read_table(path: str | Path, cmap) -> Table:
    """The log's columns, read by the format's own library (``cmap``: a
    :class:`~stewart_emulator.io.importer.ColumnMap`).

    Raises
    ------
    LogFormatError
        The file is missing, ends early in a way that loses columns (binary formats), is
        unreadable as its format, or its columns differ in length.
    """
    p = Path(path)
    if not p.is_file():
        raise LogFormatError(f"{p}: no such file")
    fmt = file_format(p, cmap)
    reader = {"csv": _read_csv, "parquet": _read_parquet, "hdf5": _read_hdf5,
              "mat": _read_mat}[fmt]
    got = reader(p, cmap)
    lengths = {k: len(v) for k, v in got.columns.items()}
    if not lengths:
        raise LogFormatError(f"{p}: holds no column")
    n = max(lengths.values())
    wanted = set(cmap.columns)
    short = [k for k in wanted if k in lengths and lengths[k] != n]
    if short:
        raise LogFormatError(f"{p}: column {short[0]!r} has {lengths[short[0]]} rows, "
                             f"others {n}")
    decimal = dict(cmap.csv).get("decimal", ".") if fmt == "csv" else "."
    return Table(p, got.columns, n, got.header, got.notes, got.ends_early, decimal)


def _one_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return (text[0] if text else type(err).__name__)[:200]


def _text(v: Any) -> str:
    if isinstance(v, bytes):
        return v.decode("utf-8", "replace")
    if isinstance(v, np.ndarray) and v.dtype.kind in "SU" and v.size == 1:
        return _text(v.ravel()[0])
    return str(v)


# --- CSV --------------------------------------------------------------------------------------


def _read_csv(path: Path, cmap) -> _Read:
    import pandas as pd

    opts = dict(cmap.csv)
    if "delimiter" in opts:
        opts["sep"] = opts.pop("delimiter")
    # time columns as text: parsed to the ns by log_times, never through a float
    dtype = {c: str for c in cmap.time_columns}
    try:
        frame = pd.read_csv(path, dtype=dtype, **opts)
    except pd.errors.ParserError as err:
        m = re.search(r"EOF inside string starting (?:at|on) (?:row|line) (\d+)", str(err))
        if m:
            raise LogFormatError(f"{path} ends early: inside a quoted field that starts on "
                                 f"line {int(m.group(1)) + 1} ({_CUT})") from err
        raise LogFormatError(f"{path}: not a readable CSV table ({_one_line(err)})") from err
    except (pd.errors.EmptyDataError, UnicodeDecodeError, ValueError) as err:
        raise LogFormatError(f"{path}: not a readable CSV table ({_one_line(err)})") from err
    notes: list[str] = []
    ends = ""
    last = _unterminated_last_line(path)
    if last is not None and len(frame) and not _is_comment(last, opts):
        n_fields = _count_fields(last, opts.get("sep", ","))
        n_cols = len(frame.columns)
        n = len(frame)
        if n_fields < n_cols:
            ends = (f"{path} ends early: its last line (row {n}) stops after {n_fields} of "
                    f"{n_cols} fields with no line end ({_CUT})")
            frame = frame.iloc[:-1]
        else:
            notes.append(f"{path}: its last line (row {n}) has no line end: it may be cut "
                         "off (read as it is)")
    return _Read(_frame_columns(frame), tuple(_csv_header(path, opts)), tuple(notes), ends)


def _unterminated_last_line(path: Path) -> str | None:
    """The file's last line when the file does not end with a line end; else None."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        fh.seek(max(0, size - (1 << 16)))
        tail = fh.read()
    if not tail or tail.endswith((b"\n", b"\r")):
        return None
    last = tail.rsplit(b"\n", 1)[-1].decode("utf-8", "replace").rstrip("\r")
    return last if last.strip() else None


def _is_comment(line: str, opts: dict) -> bool:
    c = opts.get("comment")
    return bool(c) and line.lstrip().startswith(c)


def _count_fields(line: str, sep: str | None) -> int:
    if sep is None or len(sep) != 1:  # a regular expression (pandas' python engine)
        return len(re.split(sep or r"[,;\t]", line.strip()))
    return len(next(csv.reader([line], delimiter=sep)))


def _csv_header(path: Path, opts: dict) -> list[str]:
    """The lines before the first data row: leading comment and blank lines, the rows
    ``skiprows`` skips, then the column names."""
    skip = opts.get("skiprows") or 0
    skip = skip if isinstance(skip, int) else 0
    out: list[str] = []
    with open(path, "r", encoding="utf-8", errors="replace", newline="") as fh:
        for k, line in enumerate(fh):
            line = line.rstrip("\r\n")
            out.append(line)
            if k >= MAX_HEADER_LINES:
                break
            if k < skip or not line.strip() or _is_comment(line, opts):
                continue
            break  # the column names: the data follow
    return out


def _frame_columns(frame) -> dict:
    """A pandas frame's columns as arrays (zone-aware times as UTC datetime64)."""
    import pandas as pd

    out = {}
    for k in frame.columns:
        col = frame[k]
        if isinstance(col.dtype, pd.DatetimeTZDtype):
            col = col.dt.tz_convert("UTC").dt.tz_localize(None)
        out[str(k).strip()] = col.to_numpy()
    return out


# --- Parquet ----------------------------------------------------------------------------------


def _read_parquet(path: Path, cmap) -> _Read:
    import pyarrow
    import pyarrow.parquet as pq

    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(4)
        fh.seek(max(0, size - 4))
        tail = fh.read(4)
    if head == b"PAR1" and (tail != b"PAR1" or size < 12):
        raise LogFormatError(f"{path} ends early: no Parquet footer at its end ({size} bytes; "
                             f"a whole file ends with its footer and 'PAR1'; {_CUT})")
    try:
        table = pq.read_table(path)
        frame = table.to_pandas()
    except (pyarrow.ArrowException, OSError, ValueError) as err:
        raise LogFormatError(f"{path}: not a readable Parquet file ({_one_line(err)})") \
            from err
    cols = _frame_columns(frame)
    for name, col in zip(table.column_names, table.columns):
        # an integer column with empty cells: pandas would make it float (256 ns at an epoch
        # in ns); kept as integers with a mask
        if pyarrow.types.is_integer(col.type) and col.null_count:
            data = col.fill_null(0).to_numpy().astype(np.int64)
            cols[str(name).strip()] = np.ma.MaskedArray(data, mask=col.is_null().to_numpy())
    meta = table.schema.metadata or {}
    header = [f"{_text(k)}: {_text(v)}" for k, v in meta.items()
              if k not in (b"pandas", b"ARROW:schema")]
    return _Read(cols, tuple(header))


# --- HDF5 and MATLAB v7.3 ---------------------------------------------------------------------


def _matlab_class(obj) -> str:
    return _text(obj.attrs.get("MATLAB_class", b""))


def _char_rows(a: np.ndarray) -> np.ndarray:
    """A MATLAB v7.3 char matrix (uint16, stored transposed) as one string per row."""
    a = np.atleast_2d(np.asarray(a))
    return np.array(["".join(map(chr, row)).rstrip("\0 ") for row in a.T], dtype=object)


def _h5_column(f, child) -> np.ndarray | None:
    """A dataset as one column: 1-D (or n x 1) data, text decoded; MATLAB v7.3 char matrices
    and cell arrays of char; None when it is no column."""
    import h5py

    cls = _matlab_class(child)
    if cls == "char" and child.ndim == 2:
        return _char_rows(child[()])
    if cls == "cell" and child.dtype == h5py.ref_dtype:
        refs = np.asarray(child[()]).ravel()
        return np.array([_char_rows(f[r][()])[0] if _matlab_class(f[r]) == "char" and
                         f[r].size else "" for r in refs], dtype=object)
    if child.dtype.names is not None or not (
            child.ndim == 1 or (child.ndim == 2 and min(child.shape) == 1)):
        return None
    if h5py.check_string_dtype(child.dtype) is not None:
        return np.asarray(child.asstr()[()], dtype=object).ravel()
    return np.asarray(child[()]).ravel()


def _decode_texts(a: np.ndarray) -> np.ndarray:
    if a.dtype.kind == "S" or (a.dtype == object and a.size and isinstance(a[0], bytes)):
        return np.array([_text(x) for x in a], dtype=object)
    return a


def _hdf5_columns(path: Path, f, obj, where: str) -> dict:
    import h5py

    if isinstance(obj, h5py.Dataset):
        if obj.dtype.names is None:
            raise LogFormatError(f"{path}: dataset {where} has no named columns (a compound "
                                 "dataset, or a group of 1-D datasets, is a table)")
        data = obj[()]
        return {n: _decode_texts(np.asarray(data[n]).ravel()) for n in obj.dtype.names}
    out = {}
    for name, child in obj.items():
        if isinstance(child, h5py.Dataset):
            col = _h5_column(f, child)
            if col is not None:
                out[name] = col
    return out


def _h5_header(f, obj, matlab_text: str) -> list[str]:
    """Header lines: MATLAB's text header (v7.3), the attributes of the root and of the
    table (``name: value``), and for MATLAB top-level char variables (``name: text``)."""
    import h5py

    out = [matlab_text] if matlab_text else []
    for o in dict.fromkeys([f, obj if not isinstance(obj, h5py.Dataset) else obj.parent, obj]):
        for k, v in o.attrs.items():
            if k.startswith("MATLAB_"):
                continue
            v = np.asarray(v)
            out.append(f"{k}: {_text(v.ravel()[0]) if v.size == 1 else _text(v.tolist())}")
    if matlab_text:
        for k, v in f.items():
            if isinstance(v, h5py.Dataset) and _matlab_class(v) == "char":
                out.append(f"{k}: {' '.join(_char_rows(v[()]))}")
    return out


def _read_hdf5(path: Path, cmap, what: str = "HDF5") -> _Read:
    import h5py

    matlab_text = ""
    if what.startswith("MATLAB"):
        with open(path, "rb") as fh:
            matlab_text = fh.read(116).decode("latin-1").rstrip("\0 ")
    try:
        with h5py.File(path, "r") as f:
            where = cmap.table or "/"
            if where not in f:
                raise LogFormatError(f"{path}: no group or dataset {where!r} (table in the "
                                     f"map; top level: {', '.join(f.keys()) or 'empty'})")
            obj = f[where]
            return _Read(_hdf5_columns(path, f, obj, where),
                         tuple(_h5_header(f, obj, matlab_text)))
    except OSError as err:
        m = re.search(r"truncated file: eof = (\d+).*stored_eof = (\d+)", str(err))
        if m:
            raise LogFormatError(f"{path} ends early: {int(m.group(1))} of "
                                 f"{int(m.group(2))} bytes (the end of file its {what} "
                                 f"superblock records; {_CUT})") from err
        raise LogFormatError(f"{path}: not a readable {what} file ({_one_line(err)})") from err


# --- MATLAB v5/v7 -----------------------------------------------------------------------------


def _read_mat(path: Path, cmap) -> _Read:
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    try:
        doc = loadmat(path, simplify_cells=True)
    except NotImplementedError:  # MATLAB v7.3 files are HDF5
        return _read_hdf5(path, replace(cmap, table=(cmap.table or "/").replace(".", "/")),
                          "MATLAB v7.3")
    except (MatReadError, ValueError, OSError, zlib.error) as err:
        cut = mat5_cut(path)
        if cut:
            raise LogFormatError(f"{path} ends early: {cut} ({_CUT})") from err
        raise LogFormatError(f"{path}: not a readable MATLAB file ({_one_line(err)})") from err
    top: Any = {k: v for k, v in doc.items() if not k.startswith("__")}
    header = [_text(doc.get("__header__", b""))]
    header += [f"{k}: {v}" for k, v in top.items() if isinstance(v, str)]
    node = top
    for part in (cmap.table.split(".") if cmap.table else []):
        if not isinstance(node, dict) or part not in node:
            raise LogFormatError(f"{path}: no variable or field {cmap.table!r} (table in "
                                 "the map)")
        node = node[part]
    if not isinstance(node, dict):
        raise LogFormatError(f"{path}: {cmap.table!r} is not a struct of columns")
    cols = {k: np.asarray(v).ravel() for k, v in node.items()
            if isinstance(v, np.ndarray) and (v.ndim == 1 or (v.ndim == 2 and min(v.shape)
                                                              == 1))}
    return _Read(cols, tuple(header))


def mat5_cut(path: Path) -> str:
    """Where a MATLAB v5/v7 file ends early, in words ('' when its data elements are whole):
    the top-level elements are walked by their tags (type, byte count), the first that runs
    past the file's end named."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(128)
        if len(head) < 128 or not head[:10].startswith(b"MATLAB 5.0"):
            return "" if len(head) >= 128 or not head.startswith(b"MATLAB") else \
                f"{size} bytes, inside the 128-byte header"
        order = {b"IM": "<", b"MI": ">"}.get(head[126:128])
        if order is None:
            return ""
        pos, k = 128, 0
        while pos < size:
            fh.seek(pos)
            tag = fh.read(8)
            k += 1
            if len(tag) < 8:
                return f"its variable {k} has {len(tag)} of the 8 bytes of its tag"
            mdtype, nbytes = struct.unpack(order + "II", tag)
            if mdtype >> 16:  # a small data element: 8 bytes in all
                pos += 8
                continue
            end = pos + 8 + nbytes + (0 if mdtype == 15 else -nbytes % 8)
            if pos + 8 + nbytes > size:
                name = _mat5_name(fh.read(min(nbytes, 4096)), mdtype, order)
                what = f"variable {name!r}" if name else f"variable {k}"
                return (f"its {what} needs bytes {pos}-{pos + 8 + nbytes}, the file has "
                        f"{size}; {k - 1} variable(s) before it are whole")
            pos = end
    return ""


def _mat5_name(data: bytes, mdtype: int, order: str) -> str:
    """The array name of a (possibly cut) miMATRIX or miCOMPRESSED element's data."""
    try:
        if mdtype == 15:
            data = zlib.decompressobj().decompress(data)
            if len(data) < 8:
                return ""
            mdtype, _ = struct.unpack(order + "II", data[:8])
            data = data[8:]
        if mdtype != 14:
            return ""
        buf = io.BytesIO(data)
        payload = b""
        for _ in range(3):  # array flags, dimensions, name
            tag = buf.read(8)
            t, n = struct.unpack(order + "II", tag)
            if t >> 16:  # a small element: its bytes sit in the tag
                payload = tag[4:4 + (t >> 16)]
            else:
                payload = buf.read(n)
                buf.read(-n % 8)
        return payload.decode("latin-1")
    except (struct.error, zlib.error, UnicodeDecodeError):
        return ""


__all__ = ["Table", "FORMATS", "file_format", "read_table", "mat5_cut"]
