"""The virtual IMU: gravity, attitude, host stage, sensor profiles."""

import numpy as np
import pytest

from stewart_emulator.analysis.describing import estimate_describing_function
from stewart_emulator.analysis.fits import fit_delay_given_fb
from stewart_emulator.core.imu import VirtualImu, host_model, profile
from stewart_emulator.core.signals import default_multisine
from stewart_emulator.errors import ConfigError


def feed(imu, pose_fn, t_end, dt=0.002):
    out = []
    for k in range(int(t_end / dt) + 1):
        t = k * dt
        pose, vel, acc = pose_fn(t)
        imu.push_platform("pose", t, pose)
        imu.push_platform("twist", t, vel)
        imu.push_platform("accel", t, acc)
        out += imu.advance_to(t)
    return out


def test_at_rest_and_tilted_reads_gravity_in_the_sensor_frame():
    theta = 0.2
    imu = VirtualImu(host_model("none"), profile("ideal"), 500.0)
    imu.start(0.0)
    out = feed(imu, lambda t: (np.array([0, 0, 0, 0, theta, 0.0]), np.zeros(6), np.zeros(6)),
               0.5)
    f = out[-1].specific_force
    assert np.allclose(f, [-9.81 * np.sin(theta), 0.0, 9.81 * np.cos(theta)], atol=1e-9)
    assert np.allclose(out[-1].quat[[1, 3]], [np.sin(theta / 2), np.cos(theta / 2)])


@pytest.mark.parametrize("dof,expected_ms", [("heave", 24.0), ("pitch", 23.0)])
def test_srs_host_preset_shows_the_papers_delays(dof, expected_ms):
    """The delay fitted to the SRS host's whole response (its mode included) is Table 5's."""
    sig = default_multisine(dof, period_s=10.0, n_periods=2, fade_s=1.0)
    t = np.arange(0.0, sig.duration_s, 0.002)
    u = sig.sample(t)
    y, _, _ = host_model("srs").simulate(t, u)
    j = ["surge", "sway", "heave", "roll", "pitch", "yaw"].index(dof)
    df = estimate_describing_function((t, u[:, j]), (t, y[:, j]), dof, period_s=10.0)
    fit = fit_delay_given_fb(df, 1000.0)
    assert abs(fit.tau_s * 1e3 - expected_ms) < 1.0
    assert 1.1 < df.gain[-1] < 1.5  # the slight resonance at the highest line


def test_srs_imu_filters_and_delays_its_output_but_not_raw():
    prof = profile("srs_imu")
    # latencies identified from the paper's Table 5 SRS-IMU rows (test_table5 checks the rows)
    np.testing.assert_allclose(prof.model().delay_s(), [0.020] * 3 + [0.033] * 3)
    np.testing.assert_allclose(prof.model(raw=True).delay_s(), [0.020] * 3 + [0.033] * 3)
    h = prof.model().frequency_response([5.0], "heave")[0]
    assert abs(abs(h) - 1 / np.sqrt(2)) < 1e-9  # 5 Hz Butterworth: -3 dB at 5 Hz
    assert abs(prof.model(raw=True).frequency_response([5.0], "heave")[0]) == pytest.approx(1)


def test_one_srs_host_definition_labelled_assumed():
    """The host numbers live in one place; the assumed mode says so."""
    from stewart_emulator.core.imu import HOST_PRESETS, SRS_MODE_DAMPING, SRS_MODE_HZ

    srs = HOST_PRESETS["srs"]
    assert "ASSUMED" in srs["description"]
    res = [b for b in srs["blocks"] if b["effect"] == "resonance"]
    assert res == [{"effect": "resonance", "freq_hz": SRS_MODE_HZ, "damping": SRS_MODE_DAMPING}]
    from stewart_emulator.cli import table5

    assert table5.host("delays").describe() == host_model("srs_delay_only").describe()


def test_bad_presets_are_clear_errors():
    with pytest.raises(ConfigError, match="unknown host preset"):
        host_model("simona")
    with pytest.raises(ConfigError, match="unknown IMU profile"):
        profile("adis")
    with pytest.raises(ConfigError, match="linear"):
        host_model({"name": "x", "blocks": [{"effect": "rate_limit", "max_rate": 1.0}]})


def test_a_sensor_without_dynamics_passes_samples_through_unchanged():
    """The MPI IMU's bypass of its (identity) sensor stage gives what the stage gives."""
    from stewart_emulator.core.stage import SignalStage

    prof = profile("mpi_imu")
    assert not prof.model().blocks
    fast = VirtualImu(host_model("srs"), prof, 500.0, seed=3)
    staged = VirtualImu(host_model("srs"), prof, 500.0, seed=3)
    staged._sensor = SignalStage(prof.model(), 500.0)
    out = {id(fast): [], id(staged): []}
    for imu in (fast, staged):
        imu.start(0.0)
        for k in range(600):
            t = k / 500.0
            pose = np.array([0, 0, 0.01 * np.sin(3 * t), 0.0, 0.02 * np.sin(2 * t), 0])
            imu.push_state(t, pose, np.zeros(6), -pose * 9.0)
            out[id(imu)] += imu.advance_to(t - 0.005)
    a, b = out[id(fast)], out[id(staged)]
    assert len(a) == len(b) > 500
    for x, y in zip(a, b):
        assert x.t_s == y.t_s
        np.testing.assert_allclose(x.specific_force, y.specific_force, atol=1e-12)
        np.testing.assert_allclose(x.rate, y.rate, atol=1e-12)


def test_the_measurement_equation_at_a_lever_arm_and_the_float_path():
    """An ideal IMU on a rigid host at lever arm r reads R^T (a + g) + dw x r + w x (w x r)
    and the body rate (the equation in arrays, here); the node's float path gives the numbers
    ``advance_to`` gives, noise and sensor stage included."""
    from stewart_emulator.core.frames import euler_to_matrix, euler_to_quat

    r = np.array([0.3, -0.2, 0.8])
    rng = np.random.default_rng(2)
    states = [(k / 500.0, *(rng.normal(scale=s, size=6) for s in (0.1, 0.5, 2.0)))
              for k in range(400)]
    ideal = VirtualImu(host_model("none"), profile("ideal"), 500.0, lever_arm_m=tuple(r))
    ideal.start(0.0)
    got = []
    for t, pose, vel, acc in states:
        ideal.push_state(t, pose, vel, acc)
        got += ideal.advance_to(t)
    by_k = {round(t * 500): (pose, vel, acc) for t, pose, vel, acc in states}
    checked = 0
    for s in got:
        pose, vel, acc = by_k[round(s.t_s * 500)]
        w, dw = vel[3:], acc[3:]
        f = (euler_to_matrix(pose[3:6]).T @ (acc[:3] + [0.0, 0.0, 9.81])
             + np.cross(dw, r) + np.cross(w, np.cross(w, r)))
        np.testing.assert_allclose(s.specific_force, f, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.rate, w, rtol=0, atol=0)
        np.testing.assert_allclose(s.quat, euler_to_quat(*pose[3:6]), atol=1e-12)
        checked += 1
    assert checked == len(got) > 390
    for name in ("mpi_imu", "srs_imu"):
        a, b = (VirtualImu(host_model("srs"), profile(name), 500.0, seed=4,
                           lever_arm_m=tuple(r)) for _ in range(2))
        a.start(0.0)
        b.start(0.0)
        n = 0
        for t, pose, vel, acc in states:
            a.push_state(t, pose, vel, acc)
            b.push_state(t, pose, vel, acc)
            for x, (t_f, v) in zip(a.advance_to(t - 0.005), b.advance_floats(t - 0.005),
                                   strict=True):
                assert x.t_s == t_f
                assert np.concatenate([x.specific_force, x.rate, x.quat]).tolist() == v
                n += 1
        assert n > 350


def test_a_frozen_machine_waits_for_the_platforms_backlog():
    """The whole machine stops for 0.6 s, the platform stream's sender with the IMU: when
    the IMU's timer runs first on resuming, it waits for the backlog (its own stall is no
    outage of the platform stream) and then samples it, none held; a stream silent for
    longer than max_input_wait_s while the IMU runs is an outage (samples on time)."""
    def state(t):
        return np.array([0, 0, 0.01 * np.sin(3 * t), 0, 0, 0]), np.zeros(6), np.zeros(6)

    imu = VirtualImu(host_model("none"), profile("ideal"), 500.0)
    imu.start(0.0)
    got = feed(imu, state, 1.0)
    assert imu.advance_to(1.6) == []  # resumed, the platform's backlog not yet here
    for k in range(501, 801):
        imu.push_state(k / 500.0, *state(k / 500.0))
    got += imu.advance_to(1.6)
    assert [round(s.t_s * 500) for s in got] == list(range(len(got)))  # every sample, in turn
    assert round(got[-1].t_s * 500) == 800 and imu.input_wait.stalls == 1
    silent = [len(imu.advance_to(1.6 + 0.002 * k)) for k in range(1, 127)]
    assert sum(silent[:125]) == 0 and silent[125] == 126  # silent 0.252 s while running
