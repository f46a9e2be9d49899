"""The JSBSim flight as a vehicle (core/flight.py): its axes and units against JSBSim's own
properties -- at rest on the runway, in a steady turn -- and the frames' conversion against
the rotation matrices it stands for.  Real JSBSim, no ROS."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from stewart_emulator.core.frames import (
    FT_TO_M, body_rates_to_euler, euler_to_matrix, frd_to_flu_scalar, ned_frd_euler_to_rep103,
    quat_to_euler, quat_to_matrix)
from stewart_emulator.errors import ConfigError

jsbsim = pytest.importorskip("jsbsim")

from stewart_emulator.core.flight import (  # noqa: E402  (after the skip)
    Flight, FlightConfig, FlightError, data_root, resolve_script, script_times, shipped_scripts)

#: JSBSim's own unit of its ``accelerations/n-pilot-*-norm``: a-pilot / 32.174049 ft/s^2
#: (its ``slugtolb``).
G0_M_S2 = 32.174049 * FT_TO_M
#: NED -> ENU and FRD -> FLU as matrices (what ned_frd_euler_to_rep103 stands for).
T_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
D_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def test_attitude_conversion_is_the_rotation_it_claims():
    rng = np.random.default_rng(3)
    for phi, theta, psi in zip(rng.uniform(-3, 3, 200), rng.uniform(-1.5, 1.5, 200),
                               rng.uniform(0, 2 * np.pi, 200)):
        r_ned_frd = euler_to_matrix(np.array([phi, theta, psi]))  # aerospace Z-Y-X
        want = T_ENU_NED @ r_ned_frd @ D_FRD_FLU
        got = euler_to_matrix(np.array(ned_frd_euler_to_rep103(phi, theta, psi)))
        np.testing.assert_allclose(got, want, atol=1e-12)
    # level, heading north: the FLU body's x is ENU's y (north), so yaw is +90 deg
    assert ned_frd_euler_to_rep103(0.0, 0.0, 0.0) == (0.0, -0.0, pytest.approx(math.pi / 2))
    # a vector: gravity's reaction (FRD z up = -z) reads +z in FLU; feet to metres
    assert frd_to_flu_scalar(1.0, 2.0, -32.174, FT_TO_M) == pytest.approx(
        (0.3048, -0.6096, 9.8066352))


def _rest_samples():
    """The C172 standing on the runway, brakes free, engine off (its reset_at_rest): 3 s
    for the gear to settle, then 3 s of samples with JSBSim's own figures beside them."""
    f = Flight(FlightConfig("", aircraft="c172x", initialize="reset_at_rest", duration_s=6.0))
    rows = []
    while f.step():
        if f.model_time_s >= 3.0:
            rows.append(f.imu_floats() + [f.property(f"accelerations/n-pilot-{a}-norm")
                                          for a in "xyz"])
    return np.array(rows)


def test_at_rest_on_the_runway_reads_plus_g_on_z():
    a = _rest_samples()
    force, quat, n_pilot = a[:, 0:3], a[:, 6:10], a[:, 10:13]
    # the conversion is JSBSim's own normalised reading, axis by axis: (x, -y, -z) * g0
    # (to 1e-7: the constant JSBSim divides by is 32.174049 rounded)
    np.testing.assert_allclose(force, n_pilot * [1, -1, -1] * G0_M_S2, rtol=1e-7, atol=1e-12)
    # +9.81 on z: within 0.03 m/s^2.  The local effective gravity at the runway (29.8 deg N,
    # 1.3 m) is not the standard 9.81: WGS-84 normal gravity there is 9.793 and JSBSim's
    # reading 9.806 (its gravitational 9.82 less the earth's rotation); the gear's residual
    # oscillation after 3 s is below 0.002 m/s^2 on z (its std)
    assert np.mean(force[:, 2]) == pytest.approx(9.81, abs=0.03)
    assert np.std(force[:, 2]) < 0.005
    assert np.all(np.abs(force[:, :2]) < 0.2)  # standing: a 0.6 deg nose-up attitude on its gear
    # the attitude says where gravity is: rotated into ENU the specific force points up,
    # within 0.05 m/s^2 (0.3 deg) horizontally: the earth's rotation leaves 0.015 m/s^2 of
    # centrifugal force there (omega^2 R cos(lat) sin(lat)), the gear rocks a little more
    up = np.einsum("nij,nj->ni", quat_to_matrix(quat), force)
    np.testing.assert_allclose(up[:, :2], 0.0, atol=0.05)
    assert np.all(up[:, 2] > 9.79)
    # and a nose-up attitude (REP-103 pitch < 0) gives the forward specific force g sin(theta)
    pitch = quat_to_euler(quat)[:, 1]
    np.testing.assert_allclose(force[:, 0], -9.806 * np.sin(pitch), atol=0.01)


def _turn_samples():
    """The 737's steady level turn (shipped script): trimmed at 5.1 s of its run; 10 s
    from 6 s on, with JSBSim's bank angle, gravity and Euler-angle rates beside."""
    f = Flight(FlightConfig("737_cruise_steady_turn", start_s=6.0, duration_s=10.0))
    rows = []
    while f.step():
        rows.append(f.imu_floats() + [f.property(p) for p in (
            "attitude/phi-rad", "accelerations/gravity-ft_sec2", "velocities/phidot-rad_sec",
            "velocities/thetadot-rad_sec", "velocities/psidot-rad_sec")])
    return np.array(rows)


def test_steady_turn_load_factor_is_one_over_cos_bank():
    a = _turn_samples()
    force, rate, quat = a[:, 0:3], a[:, 3:6], a[:, 6:10]
    phi, g_local = a[:, 10], a[:, 11] * FT_TO_M
    assert np.degrees(phi).min() > 29.0  # the script's 30 deg turn
    n = np.linalg.norm(force, axis=1) / g_local
    # n = 1/cos(phi) for a level coordinated turn on a flat, still earth; within 0.5 %:
    # the earth's rotation takes up to omega^2 R = 0.034 m/s^2 (0.35 % of g) off gravity
    # (0.2 % here, at 47 deg N), the pilot's offset from the centre of gravity adds r^2 l
    # (0.021 rad/s, 15 m: 0.07 %), the climb rate is 0.15 m/s
    np.testing.assert_allclose(n * np.cos(phi), 1.0, atol=0.005)
    # in ENU the specific force is g up and g tan(phi) towards the turn's centre
    world = np.einsum("nij,nj->ni", quat_to_matrix(quat), force)
    np.testing.assert_allclose(world[:, 2], g_local, rtol=0.005)
    np.testing.assert_allclose(np.linalg.norm(world[:, :2], axis=1), g_local * np.tan(phi),
                               rtol=0.01)
    # a right turn (phi > 0): the centre lies to the right, the FLU body's -y
    right = -quat_to_matrix(quat)[:, :, 1]
    assert np.all(np.einsum("ni,ni->n", world[:, :2], right[:, :2]) > 0.99 * np.linalg.norm(
        world[:, :2], axis=1) * np.linalg.norm(right[:, :2], axis=1))
    # body rates and attitude agree with JSBSim's own Euler-angle rates in REP-103 signs
    # (roll rate = phidot, pitch = -thetadot, yaw = -psidot: turning right is yaw down)
    euler_rates = body_rates_to_euler(quat_to_euler(quat), rate)
    np.testing.assert_allclose(euler_rates, a[:, 12:15] * [1, -1, -1], atol=1e-9)
    assert np.all(rate[:, 2] < 0) and np.all(a[:, 14] > 0.01)


def test_the_flight_ends_with_its_script_or_its_duration():
    f = Flight(FlightConfig("rudder_kick"))
    assert script_times(f.script_path) == (0.0, 20.0, 0.008333)
    assert f.planned_duration_s == pytest.approx(20.0)
    n = 0
    while f.step():
        n += 1
    assert f.finished and f.model_time_s == pytest.approx(20.0, abs=f.dt_s)
    assert not f.step() and f.steps == n + 1  # a finished flight does not step again
    g = Flight(FlightConfig("c1723", duration_s=1.0, rate_hz=100.0))
    assert g.dt_s == pytest.approx(0.01) and g.planned_duration_s == 1.0
    while g.step():
        pass
    assert g.steps == 100 and g.ended_by == "its duration"


def test_another_aircraft_flies_the_same_script_and_nothing_is_written_beside_jsbsim():
    root = data_root()
    before = {p for p in root.rglob("*") if "__pycache__" not in p.parts}
    f = Flight(FlightConfig("c1723", aircraft="c172p", duration_s=0.5))
    g = Flight(FlightConfig("c1723", duration_s=0.5))  # c172x: an input port, an output CSV
    assert "172" in f.aircraft_name and f.script_path.name == "c1723.xml"
    data = f.data()
    assert {"altitude_msl_m", "airspeed_cas_m_s", "elevator_cmd_norm",
            "throttle_cmd_norm"} <= set(data)
    while g.step():
        pass
    work = Path(g._work.name)
    assert (work / "JSBout172B.csv").is_file()  # the aircraft's output, in the flight's dir
    f.close()
    g.close()
    assert not work.exists()
    assert {p for p in root.rglob("*") if "__pycache__" not in p.parts} == before


def test_bad_inputs_are_one_clear_error(monkeypatch, tmp_path):
    with pytest.raises(ConfigError, match="c1723"):
        resolve_script("no_such_script")
    with pytest.raises(ConfigError, match="aircraft"):
        Flight(FlightConfig("c1723", aircraft="no_such_plane"))
    with pytest.raises(ConfigError, match="beyond the end"):
        Flight(FlightConfig("rudder_kick", start_s=30.0))
    with pytest.raises(ConfigError):
        FlightConfig("", aircraft="c172x")  # no script and no initial conditions
    bad = tmp_path / "bad.xml"
    bad.write_text("<runscript/>")
    with pytest.raises(ConfigError, match="<run>"):
        Flight(FlightConfig(str(bad)))
    assert {"c1723", "rudder_kick", "737_cruise_steady_turn"} <= set(shipped_scripts())
    monkeypatch.setitem(sys.modules, "jsbsim", None)
    with pytest.raises(FlightError, match=r"pip install '\.\[flight\]'"):
        Flight(FlightConfig("c1723"))


def test_jsbsim_step_cost_back_to_back_and_paced():
    from stewart_emulator.bench.flight import jsbsim_step_us

    hot, paced, rate = jsbsim_step_us(240, 12)
    assert rate == pytest.approx(120.0)
    # a step is well inside a 120 Hz period either way (8333 us), on a loaded machine too
    assert 0 < hot < 2000 and 0 < paced < 4000


def test_a_users_script_and_aircraft_directory(tmp_path):
    import shutil

    root = data_root()
    plane = tmp_path / "planes" / "c172x"
    shutil.copytree(root / "aircraft" / "c172x", plane)
    script = tmp_path / "my_takeoff.xml"
    shutil.copy(root / "scripts" / "c1724.xml", script)
    f = Flight(FlightConfig(str(script), aircraft=str(plane), duration_s=1.0))
    assert f.script_path == script.resolve() and "172" in f.aircraft_name
    while f.step():
        pass
    ref = Flight(FlightConfig("c1724", duration_s=1.0))
    while ref.step():
        pass
    assert f.imu_floats() == ref.imu_floats()  # the same aircraft from elsewhere, same flight


def test_properties_set_the_weather_the_flight_flies_in():
    """MIL-F-8785C turbulence (JSBSim's ``atmosphere/turb-type`` 3) set as the flight's
    properties: JSBSim holds the values, and the pilot's vertical specific force over 1-8 Hz
    (where a washout passes motion to the cabin) grows by more than 10x over calm air."""
    def band_rms(props):
        f = Flight(FlightConfig("c1722", start_s=10.0, duration_s=20.0, properties=props))
        for name, value in props:
            assert f.property(name) == value
        z = []
        while f.step():
            z.append(f.imu_floats()[2])
        z = np.asarray(z) - np.mean(z)
        spec = np.abs(np.fft.rfft(z)) ** 2
        fr = np.fft.rfftfreq(z.size, f.dt_s)
        return math.sqrt(float(np.sum(spec[(fr >= 1.0) & (fr <= 8.0)]))) / z.size

    calm = band_rms(())
    rough = band_rms((("atmosphere/turb-type", 3.0),
                      ("atmosphere/turbulence/milspec/severity", 2.0)))
    assert rough > 10.0 * calm, (calm, rough)
    with pytest.raises(ConfigError, match="no JSBSim property 'atmosphere/none'"):
        Flight(FlightConfig("c1722", properties="atmosphere/none=1"))
    with pytest.raises(ConfigError, match="given twice"):
        FlightConfig("c1722", properties="a/b=1, a/b=2")
    assert FlightConfig("c1722", properties={"a/b": 1}).properties_text() == "a/b=1.0"
