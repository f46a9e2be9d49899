"""Where an imported bag came from (issue 27): ``bag import`` records the source file, its
SHA-256, the map and the tool's version in the bag's ``metadata.yaml`` (rosbag2's
``custom_data``), and ``campaign`` carries them into its table and its report -- with each
day's date read from its file name by one map, so that the campaign's order is the days'.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pandas as pd
import pytest
import yaml

from stewart_emulator import __version__
from stewart_emulator.analysis.campaign import PROVENANCE_COLUMNS, CampaignOptions, trends
from stewart_emulator.analysis.campaign_report import write_campaign_report
from stewart_emulator.cli.campaign import run_campaign, write_table
from stewart_emulator.cli.main import main
from stewart_emulator.core.frames import GRAVITY_M_S2, STANDARD_GRAVITY_M_S2
from stewart_emulator.core.model import Model
from stewart_emulator.io.bag import read_topic
from stewart_emulator.io.log_times import iso_text_ns
from stewart_emulator.io.provenance import KEYS, PREFIX, read_provenance
from stewart_emulator.io.recordings import PROVENANCE_KEYS, content_hash, provenance
from test.analysis.simdata import imu_values, simulate, write_bag
from test.io.test_importer import export_frame

SP, IMU = "/stewart/setpoint", "/stewart/imu/data"
DAYS = ("20261203_080000", "20261201_080000", "20261202_080000")  # not in date order by name
MAP = {"time": {"column": "t_s", "unit": "s",
                "start": {"file_name": r"check_(\d{8}_\d{6})", "format": "%Y%m%d_%H%M%S"}},
       "setpoint": {"columns": {"heave": "z_m"}},
       "imu": {"columns": {"accel_z": {"column": "az_g", "unit": "g"}}}}


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """Three daily heave checks logged as CSV (time from the run's start, accelerometer in g)
    and imported by one map; beside them one bag recorded by the pipeline's writer."""
    d = tmp_path_factory.mktemp("site")
    run = simulate(Model.reduced(5.0, 0.035), "heave", rate_hz=100.0, n_periods=3,
                   period_s=4.0, lines=[1, 2, 3, 5, 8])
    recorded = d / "bags" / "recorded"
    write_bag(recorded, run, imu_values(run, accel_noise=0.02, seed=4), pose=False)
    f = export_frame(recorded)
    log = pd.DataFrame({"t_s": (f["t_ns"] - f["t_ns"].iloc[0]) / 1e9, "z_m": f["sp_heave"],
                        "az_g": f["imu_accel_z"] / STANDARD_GRAVITY_M_S2})
    map_path = d / "lab.yaml"
    map_path.write_text(yaml.safe_dump(MAP, sort_keys=False))
    bags = []
    for day in DAYS:
        src = d / "logs" / f"check_{day}.csv"
        src.parent.mkdir(exist_ok=True)
        log.to_csv(src, index=False)
        out = d / "bags" / f"day_{day[:8]}"
        assert main(["bag", "import", str(src), "--map", str(map_path), str(out)]) == 0
        bags.append(out)
    return d, map_path, bags, recorded


def test_the_bag_records_source_map_and_version(site):
    d, map_path, bags, recorded = site
    src = d / "logs" / f"check_{DAYS[0]}.csv"
    meta = yaml.safe_load((bags[0] / "metadata.yaml").read_text())
    custom = meta["rosbag2_bagfile_information"]["custom_data"]
    assert set(custom) == {PREFIX + k for k in KEYS if k != "ends_early"}
    rec = read_provenance(bags[0])
    assert rec["source"] == src.resolve().as_posix()
    assert rec["source_sha256"] == hashlib.sha256(src.read_bytes()).hexdigest()
    assert rec["source_bytes"] == str(src.stat().st_size) and rec["format"] == "csv"
    assert rec["map"] == map_path.resolve().as_posix()
    assert rec["map_yaml"] == map_path.read_text()
    assert rec["map_sha256"] == hashlib.sha256(map_path.read_bytes()).hexdigest()
    assert rec["tool"] == f"stewart_emulator {__version__}"
    assert rec["start"] == "2026-12-03T08:00:00Z"
    assert rec["start_from"] == f"file name 'check_{DAYS[0]}.csv'"
    # the messages are the log's, the date the file name's; rosbags opens the bag
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([bags[0]], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert r.start_time == iso_text_ns("2026-12-03T08:00:00Z")
    assert read_provenance(recorded) == {} and provenance(recorded) == {}


def test_the_same_log_and_map_give_the_same_bytes(site, tmp_path):
    """No wall-clock time in the import: a second import is the same recording to the
    campaign's cache (same content hash)."""
    d, map_path, bags, _ = site
    src = d / "logs" / f"check_{DAYS[0]}.csv"
    again = tmp_path / bags[0].name
    assert main(["bag", "import", str(src), "--map", str(map_path), str(again)]) == 0
    assert content_hash(again) == content_hash(bags[0])


def test_g_is_standard_gravity_and_g_9_81_the_tools(site, tmp_path):
    """The log's accelerometer in g (9.80665 m/s^2) comes back as the bag's m/s^2 within
    float rounding; the same column read as ``g_9.81`` is 9.81/9.80665 larger."""
    d, _, bags, recorded = site
    ref = read_topic(recorded, IMU).column("accel_z_m_s2")
    got = read_topic(bags[0], IMU).column("accel_z_m_s2")
    assert np.max(np.abs(got - ref)) < 1e-12
    m = json.loads(json.dumps(MAP))
    m["imu"]["columns"]["accel_z"]["unit"] = "g_9.81"
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(m))
    src = d / "logs" / f"check_{DAYS[0]}.csv"
    assert main(["bag", "import", str(src), "--map", str(tmp_path / "m.yaml"),
                 str(tmp_path / "b")]) == 0
    other = read_topic(tmp_path / "b", IMU).column("accel_z_m_s2")
    assert np.allclose(other / got, GRAVITY_M_S2 / STANDARD_GRAVITY_M_S2, rtol=1e-14)
    assert STANDARD_GRAVITY_M_S2 == 9.80665


def test_campaign_carries_the_provenance_into_its_table_and_report(site, tmp_path):
    d, map_path, bags, recorded = site
    recordings = [str(b) for b in bags] + [str(recorded)]
    model = Model.reduced(5.0, 0.035)
    results = run_campaign(recordings, model, CampaignOptions(dof="heave"), tmp_path / "c")
    assert all(r.ok for r in results), [r.error for r in results]
    tr = trends(results, 2)
    pq, csv = write_table(results, tr.order, tmp_path / "c")
    table = pd.read_parquet(pq)
    # date order from the file names (the recorded bag's date is 1970 + 100 s: first)
    assert list(table["recording"]) == ["recorded", "day_20261201", "day_20261202",
                                        "day_20261203"]
    assert list(table["date_utc"][1:]) == ["2026-12-01T08:00:00Z", "2026-12-02T08:00:00Z",
                                           "2026-12-03T08:00:00Z"]
    assert set(PROVENANCE_COLUMNS) == set(PROVENANCE_KEYS) <= set(table.columns)
    rows = table.set_index("recording")
    for day in DAYS:
        src = d / "logs" / f"check_{day}.csv"
        r = rows.loc[f"day_{day[:8]}"]
        assert r["source_file"] == src.resolve().as_posix()
        assert r["source_sha256"] == hashlib.sha256(src.read_bytes()).hexdigest()
        assert r["import_map"] == map_path.resolve().as_posix()
        assert r["import_map_sha256"] == hashlib.sha256(map_path.read_bytes()).hexdigest()
        assert r["import_tool"] == f"stewart_emulator {__version__}"
        assert r["import_start_from"] == f"file name 'check_{day}.csv'"
        assert r["source_ends_early"] == ""
    assert (rows.loc["recorded", list(PROVENANCE_COLUMNS)] == "").all()
    assert pd.read_csv(csv, keep_default_na=False)["source_sha256"].tolist() == \
        table["source_sha256"].tolist()
    # the report: a table of where each imported recording came from, full hashes
    page = write_campaign_report(results, tr, tmp_path / "c" / "report").read_text()
    assert "Where the imported recordings came from" in page
    for day in DAYS:
        src = d / "logs" / f"check_{day}.csv"
        assert hashlib.sha256(src.read_bytes()).hexdigest() in page
        assert src.resolve().as_posix() in page
    assert f"stewart_emulator {__version__}" in page
    # the JSON of a row, and a rerun from the cache, carry it too
    again = run_campaign(recordings, model, CampaignOptions(dof="heave"), tmp_path / "c")
    assert [r.provenance for r in again] == [r.provenance for r in results]
    assert again[0].to_json()["provenance"]["import_tool"] == f"stewart_emulator {__version__}"


def test_a_campaign_of_recorded_bags_has_no_provenance_table(site, tmp_path):
    _, _, _, recorded = site
    results = run_campaign([str(recorded)], Model.reduced(5.0, 0.035),
                           CampaignOptions(dof="heave"), tmp_path / "c")
    page = write_campaign_report(results, trends(results, 1), tmp_path / "r").read_text()
    assert "Where the imported recordings came from" not in page
