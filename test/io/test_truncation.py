"""A bag whose file ends mid-record is read to its last whole message and says so (issue 27, 1).

Real bags, cut as a killed writer or a stopped copy leaves them: an MCAP file of this
package's BagWriter cut at a third, inside a message record, inside a zstd chunk, and left
without its footer by a writer that never closed it; a sqlite3 file (rosbags' writer) cut at a
third (inside a page), at a page boundary, and copied with its journal while its writer was
still inside its transaction; split bags (MCAP and sqlite3) whose last file is cut.  Each one:
the series read are the whole recording's first messages, every command that reads bags
prints one warning line naming the file, what was read and what is missing, puts the same in
its JSON under ``truncated``, and with ``--strict`` exits 2 with one line.
"""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_typestore

from stewart_emulator.cli.main import main
from stewart_emulator.core.model import Model
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.io import cdr
from stewart_emulator.io.bag import BagWriter, read_series, read_topics
from stewart_emulator.io.recover import recover_bag
from test.io import recordings as R

POSE, IMU = "geometry_msgs/msg/PoseStamped", "sensor_msgs/msg/Imu"
SP, PP, IM = "/stewart/setpoint", "/stewart/platform/pose", "/stewart/imu/data"
RATE_HZ = 100.0


@pytest.fixture(scope="module")
def recording() -> R.Recording:
    """80 s of a heave multisine (4 s period, 19 periods) and the reduced model's pose."""
    sig = default_multisine("heave", lines=[1, 2, 3, 5, 8], period_s=4.0, n_periods=19,
                            fade_s=2.0)
    t = np.arange(0.0, sig.duration_s, 1.0 / RATE_HZ)
    u = sig.sample(t)
    model = Model.from_dict({"name": "r", "blocks": [
        {"effect": "platform_filter", "fb_hz": 5.0}, {"effect": "delay", "tau_s": 0.035}]})
    pos, _, acc = model.simulate(t, u)
    imu = np.zeros((t.size, 10))
    imu[:, 2] = acc[:, 2] + 9.81
    imu[:, 9] = 1.0
    stamps = R.T0_NS + np.round(t * 1e9).astype(np.int64)
    return R.Recording(stamps, {SP: u, PP: pos, IM: imu})


def _write_bagwriter(path: Path, rec: R.Recording, compression: str, close: bool = True,
                     copy_to: Path | None = None) -> Path:
    """Three topics interleaved in time, small chunks closed by size; ``close=False``: the
    directory is copied to ``copy_to`` after a flush, before the writer closes (what a
    SIGKILL leaves), and that copy is returned."""
    types = {SP: POSE, PP: POSE, IM: IMU}
    msgs = {t: cdr.encode_fixed(types[t], rec.stamp_ns, rows,
                                "imu_link" if t == IM else "platform_neutral")
            for t, rows in rec.rows.items()}
    w = BagWriter(path, flush_interval_s=None, chunk_size=32 * 1024, compression=compression)
    for t in msgs:
        w.add_topic(t, types[t])
    for k, ns in enumerate(rec.stamp_ns):
        for t in msgs:
            w.write(t, int(ns), msgs[t][k])
    if close:
        w.close()
        return path
    w.flush()
    shutil.copytree(path, copy_to)
    w.close()
    return copy_to


def _cut_copy(whole: Path, out: Path, file_index: int, at: int | float) -> Path:
    """A copy of the bag ``whole`` whose storage file ``file_index`` (in name order) ends at
    byte ``at`` (a fraction of its size when a float)."""
    shutil.copytree(whole, out)
    f = sorted(p for p in out.iterdir() if p.suffix in (".mcap", ".db3"))[file_index]
    blob = f.read_bytes()
    n = int(len(blob) * at) if isinstance(at, float) else int(at)
    f.write_bytes(blob[:n])
    return out


def _message_records(blob: bytes) -> list[tuple[int, int]]:
    """``(start, end)`` byte offsets of every message record of an MCAP file whose chunks
    are uncompressed, in file order (a walker of the format, independent of the reader)."""
    out, pos = [], 8
    while pos + 9 <= len(blob):
        op, length = struct.unpack_from("<BQ", blob, pos)
        body = pos + 9
        if op == 0x06:  # chunk: times, size, crc, compression string, records
            (clen,) = struct.unpack_from("<I", blob, body + 28)
            p = body + 32 + clen
            (rlen,) = struct.unpack_from("<Q", blob, p)
            q, end = p + 8, p + 8 + rlen
            while q + 9 <= end:
                op2, l2 = struct.unpack_from("<BQ", blob, q)
                if op2 == 0x05:
                    out.append((q, q + 9 + l2))
                q += 9 + l2
        elif op == 0x05:
            out.append((pos, body + length))
        pos = body + length
    return out


def _sqlite_killed(path: Path, copy_to: Path, rec: R.Recording) -> Path:
    """rosbags' sqlite3 writer, copied (database and journal, no metadata.yaml yet) while
    its one transaction is still open: what a killed writer leaves."""
    store = get_typestore(Stores.ROS2_JAZZY)
    w = Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3)
    w.open()
    conns = {t: w.add_connection(t, POSE, typestore=store) for t in (SP, PP)}
    data = {t: R._cdr(R.Recording(rec.stamp_ns, rec.rows), store, t) for t in (SP, PP)}
    for k, ns in enumerate(rec.stamp_ns):
        for t in (SP, PP):
            w.write(conns[t], int(ns), data[t][k])
    copy_to.mkdir()
    for f in path.iterdir():
        shutil.copy(f, copy_to / f.name)
    w.close()
    return copy_to


@pytest.fixture(scope="module")
def bags(tmp_path_factory, recording):
    d = tmp_path_factory.mktemp("trunc")
    two = R.Recording(recording.stamp_ns, {SP: recording.rows[SP], PP: recording.rows[PP]})
    whole = {"zstd": _write_bagwriter(d / "w_zstd", recording, "zstd"),
             "none": _write_bagwriter(d / "w_none", recording, "none"),
             "sqlite3": R.write_rosbags(d / "w_sqlite", two, "sqlite3"),
             "split mcap": R.write_split(d / "w_split_mcap", two, "mcap"),
             "split sqlite3": R.write_split(d / "w_split_sqlite", two, "sqlite3")}
    none_blob = next(whole["none"].glob("*.mcap")).read_bytes()
    rec_k = _message_records(none_blob)[len(_message_records(none_blob)) // 3]
    zstd_blob = next(whole["zstd"].glob("*.mcap")).read_bytes()
    db = next(whole["sqlite3"].glob("*.db3"))
    page = struct.unpack_from(">H", db.read_bytes(), 16)[0]
    cases = {
        "mcap at a third": (_cut_copy(whole["zstd"], d / "c1", 0, 1 / 3), "zstd"),
        "mcap inside a message record": (
            _cut_copy(whole["none"], d / "c2", 0, (rec_k[0] + rec_k[1]) // 2), "none"),
        "mcap inside a zstd chunk": (
            _cut_copy(whole["zstd"], d / "c3", 0, _inside_a_chunk(zstd_blob)), "zstd"),
        "mcap never closed": (_write_bagwriter(d / "live", recording, "zstd", close=False,
                                               copy_to=d / "c4"), "zstd"),
        "sqlite3 at a third": (_cut_copy(whole["sqlite3"], d / "c5", 0, 1 / 3), "sqlite3"),
        "sqlite3 at a page boundary": (
            _cut_copy(whole["sqlite3"], d / "c6", 0, (db.stat().st_size // page // 2) * page),
            "sqlite3"),
        "sqlite3 killed in its transaction": (
            _sqlite_killed(d / "live_db", d / "c7", two), "sqlite3"),
        "split mcap, last file cut": (_cut_copy(whole["split mcap"], d / "c8", 1, 0.5),
                                      "split mcap"),
        "split sqlite3, last file cut": (_cut_copy(whole["split sqlite3"], d / "c9", 1, 0.5),
                                         "split sqlite3"),
    }
    live = cases["mcap never closed"][0]  # its metadata.yaml still counts zero messages
    cases["mcap never closed, cut inside a chunk"] = (_cut_copy(
        live, d / "c10", 0, _inside_a_chunk(next(live.glob("*.mcap")).read_bytes())), "zstd")
    return whole, cases, rec_k


def _chunk_end_ns(blob: bytes) -> list[int]:
    """The last log time (ns) each chunk's header records."""
    pos, out = 8, []
    while pos + 9 <= len(blob):
        op, length = struct.unpack_from("<BQ", blob, pos)
        if op == 0x06:
            out.append(struct.unpack_from("<Q", blob, pos + 9 + 8)[0])
        pos += 9 + length
    return out


def _inside_a_chunk(blob: bytes) -> int:
    """A byte in the middle of the compressed data of a chunk in the file's second half."""
    pos, chunks = 8, []
    while pos + 9 <= len(blob):
        op, length = struct.unpack_from("<BQ", blob, pos)
        if op == 0x06:
            chunks.append((pos, pos + 9 + length))
        pos += 9 + length
    a, b = chunks[len(chunks) * 2 // 3]
    return (a + b) // 2


CASES = ["mcap at a third", "mcap inside a message record", "mcap inside a zstd chunk",
         "mcap never closed", "sqlite3 at a third", "sqlite3 at a page boundary",
         "sqlite3 killed in its transaction", "split mcap, last file cut",
         "split sqlite3, last file cut", "mcap never closed, cut inside a chunk"]


@pytest.mark.parametrize("case", CASES)
def test_a_cut_bag_reads_the_recordings_first_messages_and_says_so(bags, case):
    whole, cases, rec_k = bags
    bag, kind = cases[case]
    topics = [SP, PP]
    ref = read_topics(whole[kind] if kind in whole else bag, topics)
    got = read_series(bag, topics)
    tr = got.truncation
    assert tr is not None, case
    n_read = 0
    for t in topics:
        s, r = got.series[t], ref[t]
        n = s.t_s.size
        assert 0 < n <= r.t_s.size
        np.testing.assert_array_equal(s.t_s, r.t_s[:n])  # the first messages, in order
        np.testing.assert_array_equal(s.values, r.values[:n])
        n_read += n
    if case == "mcap inside a message record":  # exactly the records before the cut one
        blob = next(whole["none"].glob("*.mcap")).read_bytes()
        before = sum(1 for a, b in _message_records(blob) if b <= rec_k[0])
        assert tr.messages == before
    assert tr.messages >= n_read and tr.read_s > 0
    cut = tr.cuts[-1]
    assert len(tr.cuts) == 1 and cut.file.name == _last_file(bag).name
    assert "bag recover" in tr.text() and cut.file.name in tr.text()
    if case in ("mcap never closed", "sqlite3 killed in its transaction"):
        assert cut.missing_messages is None  # a killed writer's metadata counts nothing
        assert "cannot be known" in tr.text()
    elif case == "mcap never closed, cut inside a chunk":  # the cut chunk's own header
        assert cut.missing_messages is None and cut.known_from == "chunk header"
        ends = _chunk_end_ns(next(cases["mcap never closed"][0].glob("*.mcap")).read_bytes())
        assert cut.missing_s_at_least and 0 < cut.missing_s < 2.0
        assert min(abs(e - cut.last_ns - cut.missing_s * 1e9) for e in ends) < 1e3
        assert "at least" in tr.text()
    else:  # metadata.yaml counts the whole recording: what is missing is exact
        total = sum(v.t_s.size for v in read_topics(whole[kind], topics).values())
        if kind == "zstd" or kind == "none":
            total += read_topics(whole[kind], [IM])[IM].t_s.size
        assert cut.missing_messages == total - tr.messages, tr.text()
        assert cut.known_from == "metadata.yaml"


def _last_file(bag: Path) -> Path:
    return sorted(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))[-1]


def test_the_sqlite3_cut_at_a_third_keeps_about_a_third(bags):
    whole, cases, _ = bags
    got = read_series(cases["sqlite3 at a third"][0], [SP, PP])
    ref = read_topics(whole["sqlite3"], [SP, PP])
    frac = sum(s.t_s.size for s in got.series.values()) / sum(s.t_s.size for s in ref.values())
    assert 0.8 / 3 < frac <= 1 / 3  # the messages table is most of the file, index beside it
    cut = got.truncation.cuts[0]
    assert "bytes into a page" in cut.why and "shorter than its header says" in cut.why
    assert cut.missing_bytes and cut.missing_bytes > 0


def test_a_whole_bag_says_nothing(bags, capsys):
    whole, _, _ = bags
    for b in whole.values():
        assert read_series(b, [SP, PP]).truncation is None
        assert main(["analyse", str(b), "--json", "-"]) == 0
        out = capsys.readouterr()
        assert "warning" not in out.err and json.loads(out.out)["truncated"] is None


def _warnings(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("warning:")]


@pytest.mark.parametrize("case", CASES)
def test_analyse_warns_once_reports_in_json_and_strict_refuses(bags, case, capsys):
    _, cases, _ = bags
    bag = cases[case][0]
    assert main(["analyse", str(bag), "--output-topic", PP, "--json", "-"]) == 0
    out = capsys.readouterr()
    warn = _warnings(out.err)
    assert len(warn) == 1 and _last_file(bag).name in warn[0] and "bag recover" in warn[0]
    doc = json.loads(out.out)["truncated"]
    assert doc["files"][0]["file"].endswith(_last_file(bag).name)
    assert doc["read"]["messages"] > 0 and doc["read"]["seconds"] > 0
    assert doc["text"] == warn[0][len("warning: "):]
    assert "recover" in doc["recover"]
    assert main(["analyse", str(bag), "--output-topic", PP, "--strict"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("stewart-emulator analyse: error: bag "), err
    assert "is cut off" in err[0] and "--strict" in err[0]


def test_every_command_that_reads_bags_says_the_same(bags, tmp_path, capsys):
    _, cases, _ = bags
    bag = cases["mcap at a third"][0]
    model = tmp_path / "m.yaml"
    model.write_text("name: m\nblocks: [{effect: platform_filter, fb_hz: 5.0}, "
                     "{effect: delay, tau_s: 0.035}]\n")
    texts = []
    for argv in (["bag", "info", str(bag)], ["compare", str(bag), "--model", str(model)],
                 ["diagnose", str(bag), "--model", str(model)],
                 ["compensate", str(bag), "--target", str(model), "--sensor", "ideal",
                  "--write-model", str(tmp_path / "e.yaml")]):
        assert main([*argv, "--json", "-"]) == 0, argv
        out = capsys.readouterr()
        warn = _warnings(out.err)
        assert len(warn) == 1, (argv, out.err)
        doc = json.loads(out.out)
        assert doc["truncated"]["text"] == warn[0][len("warning: "):]
        texts.append(warn[0])
        assert main([*argv, "--strict"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is cut off" in err[0] and ": error: " in err[0], err
    assert len(set(texts)) == 1  # one account, whichever command read the bag


def test_reports_carry_the_warning(bags, tmp_path, capsys):
    _, cases, _ = bags
    bag = cases["sqlite3 at a third"][0]
    assert main(["analyse", str(bag), "--report", str(tmp_path / "rep")]) == 0
    page = (tmp_path / "rep" / "index.html").read_text()
    assert "Warning: bag " in page and "is cut off" in page and "bag recover" in page


@pytest.mark.parametrize("case", ["sqlite3 at a third", "sqlite3 killed in its transaction",
                                  "split sqlite3, last file cut"])
def test_bag_recover_writes_a_whole_copy_of_a_cut_sqlite3_bag(bags, case, tmp_path):
    _, cases, _ = bags
    bag = cases[case][0]
    rep = recover_bag(bag, tmp_path / "fixed")
    fixed = read_series(tmp_path / "fixed", [SP, PP])
    assert fixed.truncation is None
    cut = read_series(bag, [SP, PP])
    for t in (SP, PP):
        np.testing.assert_array_equal(fixed.series[t].t_s, cut.series[t].t_s)
        np.testing.assert_array_equal(fixed.series[t].values, cut.series[t].values)
    assert rep.messages == cut.truncation.messages and rep.notes
    from rosbags.highlevel import AnyReader  # others open the copy too

    with AnyReader([tmp_path / "fixed"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert sum(1 for _ in r.messages()) == rep.messages
