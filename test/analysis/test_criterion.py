"""The Advani-Hosman criterion (approximate regions) and the paper's statements about Fig. 8."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.analysis.criterion import Criterion, Region, load_criterion
from stewart_emulator.analysis.describing import describing_function_from_response
from stewart_emulator.core.model import Model
from stewart_emulator.errors import ConfigError

W_RAD_S = np.array([0.5, 1.0, 2.0, 3.0, 3.5, 5.0, 10.0, 15.0, 21.0, 25.0, 30.0, 40.0])


def _check(model: Model):
    f = W_RAD_S / (2 * np.pi)
    df = describing_function_from_response("heave", f, model.frequency_response(f, "heave"))
    return load_criterion().check(df)


def test_shipped_file_is_marked_as_an_approximation_with_its_sources():
    c = load_criterion()
    assert c.approximation
    assert "AIAA-2006-6248" in c.source and "AIAA-2007-6802" in c.source
    assert c.regions[0].name == "high fidelity"


def test_srs_meets_the_criterion_up_to_about_21_rad_s():
    """The one SRS host definition (core/imu.py, its mode ASSUMED: 14 Hz, damping 0.1)."""
    from stewart_emulator.core.imu import host_model

    r = _check(host_model("srs"))
    assert np.all(r.inside[W_RAD_S <= 21.0])
    assert not np.any(r.inside[W_RAD_S >= 40.0])
    # with the assumed 14 Hz mode the reach is 30 rad/s on this grid (the paper: 21 rad/s on
    # its lines, of which the next above 21 is not given); the approximate polygon is not
    # re-shaped to that assumption
    assert 21.0 <= 2 * np.pi * r.max_freq_inside_hz <= 30.0


@pytest.mark.parametrize("tau_s", [0.0, 0.024, 0.059])
def test_1hz_platform_filter_falls_outside_above_about_3_rad_s(tau_s):
    r = _check(Model.reduced(1.0, tau_s))
    assert np.all(r.inside[W_RAD_S <= 2.0])
    assert not np.any(r.inside[W_RAD_S >= 3.0])


def test_higher_break_frequencies_stay_inside_longer():
    reach = [_check(Model.reduced(fb, 0.024)).max_freq_inside_hz for fb in (1.0, 5.0, 10.0)]
    assert reach[0] < reach[1] < reach[2]


def test_polygon_membership_and_bad_files(tmp_path):
    sq = Region("sq", np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))
    assert list(sq.contains(np.array([0.5, 1.5, 1.0]), np.array([0.5, 0.5, 0.5]))) == [
        True, False, True]
    with pytest.raises(ConfigError):
        Criterion.from_dict({"regions": [{"polygon": [[0, 0], [1, 1]]}]})
    p = tmp_path / "c.yaml"
    p.write_text("regions: [{name: a, polygon: [[-10, -3], [10, -3], [10, 3], [-10, 3]]}]\n")
    c = load_criterion(p)
    assert not c.approximation and c.regions[0].name == "a"
    with pytest.raises(ConfigError):
        load_criterion(tmp_path / "missing.yaml")


def _df_with_interval(gain, phase_deg, gain_ci, phase_ci):
    from dataclasses import replace

    h = np.array([gain * np.exp(1j * np.radians(phase_deg))])
    df = describing_function_from_response("heave", np.array([1.0]), h)
    return replace(df, gain_ci95=np.array([gain_ci], float),
                   phase_ci95_deg=np.array([phase_ci], float))


def test_a_line_counts_inside_only_when_its_interval_is():
    """A point at 0 dB, -10 deg is in the high-fidelity region; with an interval of -29..+6 dB
    (the issue's case) it is not, and the result says the point alone was."""
    crit = load_criterion()
    tight = crit.check(_df_with_interval(1.0, -10.0, [0.98, 1.02], [-11.0, -9.0]))
    assert tight.inside[0] and not tight.uncertain[0]
    wide = crit.check(_df_with_interval(1.0, -10.0, [10 ** (-29 / 20), 10 ** (6 / 20)],
                                        [-12.0, -8.0]))
    assert not wide.inside[0] and wide.uncertain[0]
    assert wide.region_name(0) == "outside"  # -29 dB is below the medium region too
    doc = wide.to_dict()["lines"][0]
    assert doc["point_inside"] and not doc["inside"]
    phase_wide = crit.check(_df_with_interval(1.0, -10.0, [0.98, 1.02], [-60.0, 40.0]))
    assert not phase_wide.inside[0]
