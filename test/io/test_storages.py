"""Every rosbag2 a user has reads as the same series, and ``analyse`` gives the same
describing function from each; unreadable bags are one line and exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from stewart_emulator.cli.main import main
from stewart_emulator.core.series import stamp_ns_to_s
from stewart_emulator.errors import BagFormatError
from stewart_emulator.io.bag import iter_raw, list_topics, read_topics
from stewart_emulator.io.source import open_source
from test.io import recordings as R

#: name -> writer(path, recording) -> bag path; the first is the plain MCAP reference.
STORAGES = {
    "mcap_reference": lambda p, r: R.write_reference(p, r),
    "mcap_lz4_chunks": lambda p, r: R.write_reference(p, r, compression="lz4"),
    "mcap_rosbags": lambda p, r: R.write_rosbags(p, r, "mcap"),
    "mcap_zstd_chunks_rosbags": lambda p, r: R.write_rosbags(p, r, "mcap", "storage"),
    "mcap_message_zstd": lambda p, r: R.write_rosbags(p, r, "mcap", "message"),
    "mcap_file_zstd": lambda p, r: R.write_rosbags(p, r, "mcap", "file"),
    "sqlite3": lambda p, r: R.write_rosbags(p, r, "sqlite3"),
    "sqlite3_message_zstd": lambda p, r: R.write_rosbags(p, r, "sqlite3", "message"),
    "sqlite3_file_zstd": lambda p, r: R.write_rosbags(p, r, "sqlite3", "file"),
    "mcap_split": lambda p, r: R.write_split(p, r, "mcap"),
    "sqlite3_split": lambda p, r: R.write_split(p, r, "sqlite3"),
    "humble_mcap": lambda p, r: R.write_humble_mcap(p, r),
    "humble_sqlite3": lambda p, r: R.write_humble_sqlite(p, r),
    "ros1_bag": lambda p, r: R.write_ros1(p.with_suffix(".bag"), r),
    "bare_db3_file": lambda p, r: next(R.write_rosbags(p, r, "sqlite3").glob("*.db3")),
}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("storages")
    rec = R.recording()
    return rec, {name: fn(d / name, rec) for name, fn in STORAGES.items()}


def _analyse(bag, out) -> dict:
    assert main(["analyse", str(bag), "--dof", "heave", "--fb-hz", "5", "--period-s", "4",
                 "--json", str(out)]) == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def reference_df(bags, tmp_path_factory):
    return _analyse(bags[1]["mcap_reference"], tmp_path_factory.mktemp("ref") / "df.json")


@pytest.mark.parametrize("name", sorted(STORAGES))
def test_every_storage_reads_the_same_series(bags, name):
    rec, paths = bags
    got = read_topics(paths[name], R.TOPICS)
    for topic in R.TOPICS:
        assert len(got[topic]) == len(rec.stamp_ns)
        assert np.array_equal(got[topic].t_s, stamp_ns_to_s(rec.stamp_ns))
        assert np.allclose(got[topic].values[:, 2], rec.rows[topic][:, 2], rtol=0, atol=1e-15)
    assert list_topics(paths[name]) == {t: R.POSE for t in R.TOPICS}


@pytest.mark.parametrize("name", sorted(set(STORAGES) - {"mcap_reference"}))
def test_analyse_gives_the_reference_describing_function(bags, reference_df, tmp_path, name):
    doc = _analyse(bags[1][name], tmp_path / "df.json")
    ref = reference_df["lines"]
    assert len(doc["lines"]) == len(ref) >= 5
    for a, b in zip(doc["lines"], ref):
        assert a["freq_hz"] == b["freq_hz"]
        assert abs(a["gain"] - b["gain"]) <= 1e-6 * abs(b["gain"])
        assert abs(a["phase_deg"] - b["phase_deg"]) <= 1e-4
    assert doc["fits"]["delay_given_fb"]["tau_s"] == pytest.approx(
        reference_df["fits"]["delay_given_fb"]["tau_s"], rel=1e-9)


def test_split_bag_reads_every_file_in_order(bags):
    rec, paths = bags
    src = open_source(paths["mcap_split"])
    assert [f.name for f in src.files] == ["mcap_split_0.mcap", "mcap_split_1.mcap"]
    ts = read_topics(paths["mcap_split"], R.TOPICS)[R.TOPICS[0]]
    assert ts.t_s[-1] - ts.t_s[0] == pytest.approx((rec.stamp_ns[-1] - rec.stamp_ns[0]) * 1e-9)


def test_player_source_is_cdr_for_rosbag2_and_refused_for_ros1(bags):
    _, paths = bags
    items = list(iter_raw(paths["sqlite3_message_zstd"]))
    assert len(items) == 2 * len(bags[0].stamp_ns)
    assert all(d[:4] == b"\x00\x01\x00\x00" for _, _, _, d in items)
    assert [ln for _, _, ln, _ in items] == sorted(ln for _, _, ln, _ in items)
    with pytest.raises(BagFormatError, match="ROS 1"):
        list(iter_raw(paths["ros1_bag"]))


def _garbage_bag(path, seed=3):
    """A well-formed rosbag2 whose PoseStamped payloads are random bytes."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    rng = np.random.default_rng(seed)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = [w.add_connection(t, R.POSE, typestore=store) for t in R.TOPICS]
        for k in range(400):
            for c in conns:
                n = int(rng.integers(8, 120))
                w.write(c, R.T0_NS + k * 10_000_000, rng.bytes(n))
    return path


def _same_size_garbage_bag(path, seed=4):
    """Garbage of exactly a PoseStamped's size behind a valid CDR header."""
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore

    rng = np.random.default_rng(seed)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = [w.add_connection(t, R.POSE, typestore=store) for t in R.TOPICS]
        for k in range(400):
            for c in conns:
                w.write(c, R.T0_NS + k * 10_000_000, b"\x00\x01\x00\x00" + rng.bytes(88))
    return path


def _bad_inputs(d):
    rec = R.recording()
    out = {"garbage payloads": _garbage_bag(d / "garbage"),
           "same-size garbage payloads": _same_size_garbage_bag(d / "garbage2")}
    good = R.write_rosbags(d / "good", rec, "sqlite3")
    unknown = R.write_rosbags(d / "unknown", rec, "mcap")
    meta = yaml.safe_load((unknown / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["storage_identifier"] = "hdf5"
    (unknown / "metadata.yaml").write_text(yaml.safe_dump(meta))
    out["unknown storage"] = unknown
    missing = R.write_split(d / "missing", rec, "sqlite3")
    sorted(missing.glob("*.db3"))[-1].unlink()
    out["missing split file"] = missing
    (d / "random.db3").write_bytes(np.random.default_rng(5).bytes(5000))
    out["random bytes .db3"] = d / "random.db3"
    (d / "random.bag").write_bytes(np.random.default_rng(6).bytes(5000))
    out["random bytes .bag"] = d / "random.bag"
    (d / "random.bin").write_bytes(np.random.default_rng(7).bytes(5000))
    out["random bytes, no suffix"] = d / "random.bin"
    broken = d / "broken_db3"
    broken.mkdir()
    (broken / "metadata.yaml").write_text((good / "metadata.yaml").read_text())
    db3 = next(good.glob("*.db3"))
    (broken / db3.name).write_bytes(db3.read_bytes()[:3000])
    out["cut sqlite3 file"] = broken
    (d / "badmeta").mkdir()
    (d / "badmeta" / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2\n")
    out["metadata.yaml not YAML"] = d / "badmeta"
    return out


@pytest.fixture(scope="module")
def bad_inputs(tmp_path_factory):
    return _bad_inputs(tmp_path_factory.mktemp("bad"))


@pytest.mark.parametrize("case", ["garbage payloads", "same-size garbage payloads",
                                  "unknown storage", "missing split file",
                                  "random bytes .db3", "random bytes .bag",
                                  "random bytes, no suffix", "cut sqlite3 file",
                                  "metadata.yaml not YAML"])
def test_unreadable_bag_is_exit_2_and_one_line(bad_inputs, case, capsys):
    code = main(["analyse", str(bad_inputs[case])])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (case, err)
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("stewart-emulator analyse: error:"), err


def test_bag_format_errors_are_chained(bad_inputs):
    with pytest.raises(BagFormatError) as info:
        read_topics(bad_inputs["garbage payloads"], R.TOPICS)
    assert info.value.__cause__ is not None
