"""Three of JSBSim's shipped scripts flown end to end through the real pipeline
(``stewart-emulator fly``: flight_node -> cueing_node -> emulator -> virtual IMU -> bag, real
nodes on real DDS, in real time): a take-off, a steady turn, a rudder kick with aileron.
Each: every stream whole (the run's problems empty), the emulated platform inside Table 1
(the clipping counted), the flight's data recorded, the cue report written, and the cue
figures the flight's physics implies.  Shortened where the script is long (--duration-s),
at 100 Hz; 20-40 s each, so ``slow``."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("jsbsim")

from stewart_emulator.analysis.cues import CLIP_KEYS  # noqa: E402
from stewart_emulator.cli.main import main  # noqa: E402
from stewart_emulator.core.frames import GRAVITY_M_S2 as G  # noqa: E402
from stewart_emulator.io.key_values import read_flight_data  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.pipeline]

#: (script, start_s, duration_s): the C172 take-off roll from 12 s (35 kt) through
#: rotation (21.9 s) into the climb; the 737's steady 30 deg turn after its trim (5.1 s);
#: the 737's rudder kick with full aileron, after its trim (at the first step).
FLIGHTS = {"takeoff": ("c1723", 12.0, 20.0), "turn": ("737_cruise_steady_turn", 6.0, 10.0),
           "rudder_kick": ("rudder_kick", 0.5, 12.0)}


def fly(tmp_path, name, *extra):
    script, start, duration = FLIGHTS[name]
    out = tmp_path / name
    rc = main(["fly", script, "--start-s", str(start), "--duration-s", str(duration),
               "--hold-s", "3", "--rate-hz", "100", "--out", str(out), *extra])
    doc = json.loads((out / "fly.json").read_text())
    return rc, doc, out


def check_whole_and_inside(rc, doc, out, duration):
    assert rc == 0 and doc["problems"] == [] and doc["fit_as_measurement"], doc["problems"]
    fl = doc["flight"]
    assert fl["finished"] and fl["model_time_s"] == pytest.approx(duration, abs=0.01)
    for topic, q in doc["topics"].items():
        assert q["fraction"] >= 0.995 and q["recorded"] > 0, topic
    cues = doc["cues"]
    assert cues["window_s"][1] - cues["window_s"][0] == pytest.approx(duration, abs=0.01)
    # inside Table 1: the platform's pose within range and speed, its acceleration too
    # (central differences of a 100 Hz pose: 2 % for the difference's own error)
    for dof, use in cues["envelope"].items():
        assert use["position"] <= 1.0 + 1e-6 and use["velocity"] <= 1.0 + 1e-3, (dof, use)
        assert use["acceleration"] <= 1.02, (dof, use)
    assert doc["emulator"]["envelope_breaches"] == 0
    # the clipping is counted, whatever it was
    for node, keys in CLIP_KEYS.items():
        for k in keys:
            assert cues["clipping"]["in_window"][f"{node}.{k}"] >= 0
    # the washout re-run on the recorded vehicle samples is the cueing node's
    assert cues["tilt"]["resim_max_error"] < 1e-4
    report = out / "cues"
    for f in ("index.html", "traces.png", "spectra.png", "tilt.png", "envelope.png",
              "flight.png"):
        assert (report / f).is_file(), f
    assert "Agreement per channel" in (report / "index.html").read_text()
    return cues


def test_takeoff(tmp_path):
    rc, doc, out = fly(tmp_path, "takeoff")
    cues = check_whole_and_inside(rc, doc, out, 20.0)
    data = read_flight_data(out / "bag")
    agl = data.column("altitude_agl_m")
    assert agl[0] < 2.0 and agl[-1] > 20.0  # on the runway, then climbing: a take-off
    assert data.column("airspeed_cas_m_s")[0] < 20.0 < data.column("airspeed_cas_m_s").max()
    ch = cues["channels"]
    assert ch["surge"]["rms_vehicle"] > 1.0  # the roll's acceleration
    assert ch["surge"]["correlation"] > 0.3 and ch["pitch"]["excited"]  # rotation


def test_steady_turn(tmp_path):
    rc, doc, out = fly(tmp_path, "turn")
    cues = check_whole_and_inside(rc, doc, out, 10.0)
    ch = cues["channels"]
    # 1/cos(30 deg) g sustained: the vehicle's heave 1.5 m/s^2 above 1 g, no side force
    assert ch["heave"]["rms_vehicle"] == pytest.approx(G / 0.866 - G, abs=0.1)
    assert ch["sway"]["rms_vehicle"] < 0.1
    # a washout cannot hold a sustained load: the cabin's heave returns to 1 g
    assert ch["heave"]["rms_cabin"] < 0.3 and not ch["heave"]["excited"]


def test_rudder_kick(tmp_path):
    rc, doc, out = fly(tmp_path, "rudder_kick")
    cues = check_whole_and_inside(rc, doc, out, 12.0)
    ch = cues["channels"]
    assert ch["sway"]["rms_vehicle"] > 1.0  # lateral motion
    for name in ("sway", "roll", "yaw"):
        assert ch[name]["excited"], name
    assert ch["sway"]["correlation"] > 0.7 and ch["roll"]["correlation"] > 0.5


def test_rudder_kick_one_process_per_node(tmp_path):
    rc, doc, out = fly(tmp_path, "rudder_kick", "--processes")
    check_whole_and_inside(rc, doc, out, 12.0)
    assert set(doc["cpu_cores"]) == {"recorder_node", "emulator_node", "imu_node",
                                     "cueing_node", "flight_node"}
    sp = doc["topics"]["/stewart/setpoint"]
    assert doc["emulator"]["setpoints_received"] >= 0.995 * sp["sent"] > 1000
