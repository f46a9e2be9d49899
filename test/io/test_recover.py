"""``bag recover`` and ``bag info`` on cut, damaged and foreign bags; the writer's flushing."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from stewart_emulator.cli.main import main
from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.bag import BagWriter, iter_raw, read_series, read_topic, read_topics
from stewart_emulator.io.info import bag_info
from stewart_emulator.io.recover import recover_bag
from test.io import recordings as R

POSE, IMU = "geometry_msgs/msg/PoseStamped", "sensor_msgs/msg/Imu"
N = 6000


def rosbags_counts(bag: Path) -> dict[str, int]:
    """Messages per topic as rosbags reads (and deserialises) them."""
    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        for c, _, raw in r.messages():
            r.deserialize(raw, c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + 1
        assert {t: i.msgcount for t, i in r.topics.items()} == counts
    return counts


def _write_whole(path: Path, compression: str):
    """A bag of many small chunks (closed by size), two topics interleaved."""
    from stewart_emulator.io import cdr

    stamps = R.T0_NS + np.arange(N, dtype=np.int64) * 1_000_000
    rng = np.random.default_rng(11)
    pose = rng.normal(size=(N, 6)) * 0.01
    imu = np.concatenate([rng.normal(size=(N, 6)), np.tile([0, 0, 0, 1.0], (N, 1))], axis=1)
    p_msgs = cdr.encode_fixed(POSE, stamps, pose, "platform_neutral")
    i_msgs = cdr.encode_fixed(IMU, stamps, imu, "imu_link")
    with BagWriter(path, flush_interval_s=None, chunk_size=16 * 1024,
                   compression=compression) as w:
        w.add_topic("/p", POSE)
        w.add_topic("/i", IMU)
        for k in range(N):
            w.write("/p", int(stamps[k]), p_msgs[k])
            w.write("/i", int(stamps[k]), i_msgs[k])
    return path, stamps


@pytest.fixture(scope="module")
def wholes(tmp_path_factory):
    d = tmp_path_factory.mktemp("whole")
    return {c: _write_whole(d / c / "bag", c) for c in ("zstd", "none")}


@pytest.fixture
def whole(wholes):
    return wholes["zstd"]


def _cut(whole, tmp_path, frac: float) -> Path:
    bag, _ = whole
    blob = next(bag.glob("*.mcap")).read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "metadata.yaml").write_text((bag / "metadata.yaml").read_text().replace(
        "bag_0.mcap", "cut_0.mcap"))
    (cut / "cut_0.mcap").write_bytes(blob[: int(len(blob) * frac)])
    return cut


@pytest.mark.parametrize("compression, frac", [("zstd", 0.37), ("zstd", 0.81),
                                               ("none", 0.52)])
def test_recover_keeps_every_complete_message_of_a_cut_file(wholes, tmp_path, compression,
                                                            frac):
    bag, stamps = whole = wholes[compression]
    cut = _cut(whole, tmp_path, frac)
    with pytest.raises(Exception):  # what the issue reports: rosbags refuses the cut file
        rosbags_counts(cut)
    ours_before = read_topics(cut, ["/p", "/i"])
    rep = recover_bag(cut, tmp_path / "fixed")
    counts = rosbags_counts(tmp_path / "fixed")
    assert counts == rep.counts
    # every complete chunk is kept; the complete messages of a cut chunk are salvaged where
    # its compression allows (an uncompressed chunk, whole zstd/lz4 blocks) -- by the reader
    # too (issue 27: a cut file is read to its last whole message), so both keep the same
    plain = sum(len(x) for x in ours_before.values())
    assert rep.messages == plain
    assert read_series(cut, ["/p", "/i"]).truncation.messages == plain
    got = read_topics(tmp_path / "fixed", ["/p", "/i"])
    ref = read_topics(bag, ["/p", "/i"])
    for t in ("/p", "/i"):
        n = len(got[t])
        assert 0 < n < N
        assert np.array_equal(got[t].t_s, ref[t].t_s[:n])  # a prefix, no gap, none twice
        assert np.array_equal(got[t].values, ref[t].values[:n])
    # metadata.yaml holds the true counts and times; the lost part is accounted for
    info = bag_info(tmp_path / "fixed")
    assert info.complete and {t.name: t.count for t in info.topics} == counts
    assert rep.lost_messages == 2 * N - rep.messages and not rep.lost_is_estimate
    assert rep.end_ns == max(int(stamps[len(got[t]) - 1]) for t in ("/p", "/i"))
    assert rep.lost_s == pytest.approx((stamps[-1] - rep.end_ns) * 1e-9, abs=1e-9)


def test_recover_skips_a_damaged_chunk_and_keeps_the_rest(whole, tmp_path):
    bag, _ = whole
    src = next(bag.glob("*.mcap"))
    blob = bytearray(src.read_bytes())
    mid = len(blob) // 2
    blob[mid: mid + 64] = bytes(64)  # zero 64 bytes inside a compressed chunk
    d = tmp_path / "damaged.mcap"
    d.write_bytes(bytes(blob))
    rep = recover_bag(d, tmp_path / "fixed")
    assert rep.chunks_damaged == 1 and rep.had_footer
    assert 2 * N - 400 < rep.messages < 2 * N and rep.lost_s > 0
    assert rosbags_counts(tmp_path / "fixed") == rep.counts


def test_recovered_bag_plays_like_the_original(whole, tmp_path):
    bag, _ = whole
    cut = _cut(whole, tmp_path, 0.5)
    recover_bag(cut, tmp_path / "fixed")
    played = list(iter_raw(tmp_path / "fixed"))
    original = list(iter_raw(bag))[: len(played)]
    assert len(played) > N // 2
    assert [(t, ln, d) for t, _, ln, d in played] == [(t, ln, d) for t, _, ln, d in original]


@pytest.mark.parametrize("name, storage, compression", [
    ("mcap_rosbags", "mcap", "none"), ("mcap_zstd_chunks_rosbags", "mcap", "zstd chunks"),
    ("sqlite3", "sqlite3", "none"), ("mcap_message_zstd", "mcap", "message zstd"),
    ("sqlite3_file_zstd", "sqlite3", "file zstd"), ("mcap_split", "mcap", "none"),
    ("humble_sqlite3", "sqlite3", "none"), ("ros1_bag", "rosbag1", "none")])
def test_bag_info_counts_as_rosbags_does(tmp_path, name, storage, compression, capsys):
    from test.io.test_storages import STORAGES

    rec = R.recording()
    bag = STORAGES[name](tmp_path / name, rec)
    assert main(["bag", "info", str(bag), "--json", str(tmp_path / "info.json")]) == 0
    doc = json.loads((tmp_path / "info.json").read_text())
    assert {t: v["count"] for t, v in doc["topics"].items()} == rosbags_counts(bag)
    assert (doc["storage"], doc["compression"]) == (storage, compression)
    assert doc["topics"]["/stewart/setpoint"]["type"] == POSE
    assert doc["topics"]["/stewart/setpoint"]["rate_hz"] == pytest.approx(R.RATE_HZ, rel=1e-6)
    span_s = (rec.stamp_ns[-1] - rec.stamp_ns[0]) * 1e-9
    assert doc["duration_s"] == pytest.approx(span_s, abs=1e-9)
    assert doc["start_s"] == pytest.approx(rec.stamp_ns[0] * 1e-9, abs=1e-6)
    assert doc["files"] and "/stewart/setpoint" in capsys.readouterr().out


def _bad(tmp_path: Path, case: str) -> list[str]:
    good = R.write_reference(tmp_path / "good", R.recording())
    blob = next(good.glob("*.mcap")).read_bytes()
    if case == "empty file":
        (tmp_path / "e.mcap").write_bytes(b"")
        return [str(tmp_path / "e.mcap"), str(tmp_path / "out")]
    if case == "random bytes":
        (tmp_path / "r.mcap").write_bytes(np.random.default_rng(1).bytes(4096))
        return [str(tmp_path / "r.mcap"), str(tmp_path / "out")]
    if case == "random bytes, no suffix":
        (tmp_path / "r").write_bytes(np.random.default_rng(2).bytes(4096))
        return [str(tmp_path / "r"), str(tmp_path / "out")]
    if case == "directory without a bag":
        (tmp_path / "d").mkdir()
        (tmp_path / "d" / "notes.txt").write_text("no bag here")
        return [str(tmp_path / "d"), str(tmp_path / "out")]
    if case == "only the MCAP header":
        (tmp_path / "h.mcap").write_bytes(blob[:60])
        return [str(tmp_path / "h.mcap"), str(tmp_path / "out")]
    if case == "OUT exists":
        (tmp_path / "out").mkdir()
        return [str(good), str(tmp_path / "out")]
    if case == "OUT is IN":
        return [str(good), str(good)]
    raise AssertionError(case)


BAD = ["empty file", "random bytes", "random bytes, no suffix", "directory without a bag",
       "only the MCAP header", "OUT exists", "OUT is IN"]


@pytest.mark.parametrize("case", BAD)
def test_bad_inputs_are_exit_2_and_one_line(tmp_path, case, capsys):
    bag_in, out = _bad(tmp_path, case)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    codes = [main(["bag", "recover", bag_in, out])]
    if case not in ("OUT exists", "OUT is IN", "only the MCAP header"):
        codes.append(main(["bag", "info", bag_in]))
    err = capsys.readouterr().err.strip().splitlines()
    assert codes == [2] * len(codes), (case, err)
    assert len(err) == len(codes) and all(e.startswith("stewart-emulator bag: error:")
                                          for e in err), err
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")} == before  # nothing touched


def test_writer_flushes_an_idle_chunk_within_its_interval(tmp_path):
    from stewart_emulator.io import cdr

    msgs = cdr.encode_fixed(POSE, R.T0_NS + np.arange(20), np.zeros((20, 6)), "n")
    for interval, expect in ((0.05, 20), (None, 0)):
        bag = tmp_path / f"b{interval}"
        w = BagWriter(bag, flush_interval_s=interval)
        w.add_topic("/p", POSE)
        for k, m in enumerate(msgs):
            w.write("/p", R.T0_NS + k, m)
        time.sleep(0.3)  # idle: only the background thread can flush
        mcap = next(bag.glob("*.mcap"))
        try:
            seen = len(read_topic(mcap, "/p"))
        except BagFormatError:
            seen = 0  # (nothing on disk yet: no message, the topic is unknown)
        w.close()
        assert seen == expect, interval
        assert len(read_topic(bag, "/p")) == 20


def _first_chunk_data(blob: bytes) -> int:
    """Offset of the compressed records of the file's first chunk."""
    import struct

    pos = 8
    while True:
        op, length = struct.unpack_from("<BQ", blob, pos)
        if op == 0x06:
            (clen,) = struct.unpack_from("<I", blob, pos + 9 + 28)
            return pos + 9 + 32 + clen + 8
        pos += 9 + length


@pytest.mark.parametrize("with_footer", [True, False])
def test_a_damaged_first_chunk_loses_its_channels_only_without_a_summary(whole, tmp_path,
                                                                         with_footer):
    bag, _ = whole
    blob = bytearray(next(bag.glob("*.mcap")).read_bytes())
    at = _first_chunk_data(bytes(blob))
    blob[at + 8: at + 72] = bytes(64)  # the chunk that holds the schema and channel records
    if not with_footer:
        blob = blob[: int(len(blob) * 0.9)]
    d = tmp_path / "damaged.mcap"
    d.write_bytes(bytes(blob))
    if with_footer:  # the summary repeats schemas and channels: every other chunk is kept
        rep = recover_bag(d, tmp_path / "fixed")
        assert rep.chunks_damaged == 1 and rep.orphaned == 0
        assert 2 * N - 400 < rep.messages < 2 * N
        assert rosbags_counts(tmp_path / "fixed") == rep.counts
    else:  # nothing says what the later messages are: refused, one clear error
        with pytest.raises(BagFormatError, match="nothing recoverable"):
            recover_bag(d, tmp_path / "fixed")
        assert not (tmp_path / "fixed").exists()
