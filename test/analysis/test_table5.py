"""The virtual Table 5: one configuration through simulated bag and the analyse path."""

from __future__ import annotations

import pytest

from stewart_emulator.cli import table5 as t5


@pytest.mark.parametrize("fb_hz,tau_s", [(None, 0.0), (5.0, 0.035)])
def test_one_configuration_reads_back_the_host_and_model_delays(tmp_path, fb_hz, tau_s):
    model = t5.platform_model("x", fb_hz, tau_s)
    bag = tmp_path / "bag"
    t5.simulate_bag(bag, model, n_periods=3, seed=2, rate_hz=100.0)
    series = t5._read(bag, [topic for *_, topic in t5.DEVICES])
    expect = {"heave": 0.024 + tau_s, "pitch": 0.023 + tau_s}
    for dof, want in expect.items():
        mpi = t5.analyse_cell(series, "/stewart/imu/data", dof, fb_hz).fits["delay_given_fb"]
        assert abs(mpi.tau_s - want) < 0.002
        assert mpi.ci95[0] - 0.0005 < want < mpi.ci95[1] + 0.0005
        raw = t5.analyse_cell(series, "/stewart/imu/srs_raw", dof, fb_hz).fits["delay_given_fb"]
        assert abs(raw.tau_s - (want + 0.022)) < 0.003  # the SRS IMU's extra 22 ms
        filt = t5.analyse_cell(series, "/stewart/imu/srs", dof, fb_hz).fits["delay_given_fb"]
        assert filt.tau_s > raw.tau_s + 0.02  # its 5 Hz filter reads as more delay
