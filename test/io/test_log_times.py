"""``io/log_times.py``: text and numbers to integer ns, exactly (no float on the way)."""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest

from stewart_emulator.io.log_times import (StartRule, TimeTextError, decimal_ns, float_ns,
                                           iso_ns, iso_text_ns, ns_text, parse_zone,
                                           start_value_ns)

S = 1_000_000_000


def test_decimal_text_to_ns_exactly():
    cells = np.array(["1796108400.123456789", "-0.5", " 7 ", ".25", "1.5e3", "12",
                      "0.0000000015", "0.0000000014", "-0.0000000015", "", None, "x", "-",
                      "1e400", "99999999999999999999"], dtype=object)
    p = decimal_ns(cells, S)
    assert p.ns[:9].tolist() == [1796108400123456789, -500_000_000, 7 * S, 250_000_000,
                                 1500 * S, 12 * S, 2, 1, -2]
    assert p.empty.tolist() == [False] * 9 + [True, True] + [False] * 4
    assert p.bad.tolist() == [False] * 11 + [True] * 4
    # every unit; the last representable ns; integers as cells; a decimal comma
    assert decimal_ns(np.array(["9223372036854775807", 5], dtype=object), 1).ns.tolist() == [
        9223372036854775807, 5]
    assert decimal_ns(np.array(["1.0015"], dtype=object), 1000).ns.tolist() == [1002]
    assert decimal_ns(np.array(["1,5"], dtype=object), 1_000_000, ",").ns.tolist() == [
        1_500_000]


def test_float_to_the_ns_nearest_its_own_value():
    t = np.array([1796108400.123456789, 0.1, -2.5, np.nan, np.inf])
    p = float_ns(t, S)
    exact = [int((Decimal(float(x)) * S).to_integral_value()) for x in t[:3]]
    assert p.ns[:3].tolist() == exact
    assert p.empty.tolist() == [False, False, False, True, False]
    assert p.bad.tolist() == [False] * 4 + [True]
    # the product rounded once more is off by up to 128 ns at an epoch: this is not
    assert int(np.round(t[0] * S)) != exact[0]


def test_iso_texts_zones_and_fractions():
    berlin = parse_zone("Europe/Berlin")
    cells = np.array(["2026-12-01T08:00:00.123456789+01:00", "2026-12-01T07:00:00Z",
                      "20261201T070000Z", "2026-12-01 08:00:00", "2026-12-01",
                      b"2026-12-01T07:00:00.5Z", "", "2026-12-01T08:00:00+0130", "noon"],
                     dtype=object)
    p = iso_ns(cells, berlin)
    assert [ns_text(x) for x in p.ns[:8]] == [
        "2026-12-01T07:00:00.123456789Z", "2026-12-01T07:00:00Z", "2026-12-01T07:00:00Z",
        "2026-12-01T07:00:00Z", "2026-11-30T23:00:00Z", "2026-12-01T07:00:00.500000000Z",
        "1970-01-01T00:00:00Z", "2026-12-01T06:30:00Z"]
    assert p.empty.tolist() == [False] * 6 + [True, False, False]
    assert p.bad.tolist() == [False] * 8 + [True]


def test_one_text_strictly():
    assert iso_text_ns("2026-12-01T08:00:00.000000001+01:00") == 1796108400 * S + 1
    assert iso_text_ns("01.12.2026 08:00", parse_zone("+01:00"), "%d.%m.%Y %H:%M") == \
        1796108400 * S
    assert start_value_ns("1796108400000000000") == start_value_ns(1796108400 * S)
    for bad in ("yesterday", "2026-13-01", True, 1.5):
        with pytest.raises(TimeTextError):
            start_value_ns(bad)
    with pytest.raises(TimeTextError, match="does not exist"):
        iso_text_ns("2026-03-29T02:30:00", parse_zone("Europe/Berlin"))
    with pytest.raises(TimeTextError, match="ambiguous"):
        iso_text_ns("2026-10-25T02:30:00", parse_zone("Europe/Berlin"))
    with pytest.raises(TimeTextError, match="not a time zone"):
        parse_zone("Mars/Olympus")


def test_start_rules():
    rule = StartRule("file_name", r"_(?P<start>\d{8})_(\d{4})", "%Y%m%d")
    ns, text = rule.find(["rig_20261201_0800.csv"], parse_zone("UTC"))
    assert ns == iso_text_ns("2026-12-01T00:00:00Z") and text == "rig_20261201_0800.csv"
    whole = StartRule("header", r"\d{4}-\d\d-\d\dT\S+")
    assert whole.find(["x", "# at 2026-12-01T07:00:00Z"], parse_zone("UTC"))[0] == \
        1796108400 * S
    with pytest.raises(TimeTextError, match="matches the start pattern but"):
        StartRule("header", r"at (\S+)").find(["at noon"], parse_zone("UTC"))
    with pytest.raises(TimeTextError, match="no header line matches"):
        whole.find(["nothing"], parse_zone("UTC"))
