"""The estimator is chosen on evidence and says why (issue 27, 2).

Data from the independent simulator (``test/physics_cases``: numpy/scipy/rosbags only):
chirps of constant acceleration amplitude (``chirp.py``), linear and exponential, played once
or three times back to back, and multisines, through a known chain (platform filter 6 Hz,
35 ms) with a hidden first-order low-pass at 4 Hz, IMU noise 0.02 m/s^2.  A linear chirp
played three times used to be taken for "1 periods of 33.8 s" and reduced by the line
estimator; it must go to the estimator for any input, and the diagnosis must name the
low-pass with a 95 % interval that holds 4 Hz.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from stewart_emulator.analysis.estimator_choice import (
    MIN_LINE_POWER, MIN_PERIODS, choose_estimator)
from stewart_emulator.cli.main import main

PHYSICS = Path(__file__).resolve().parents[1] / "physics_cases"
sys.path.insert(0, str(PHYSICS))
import chirp  # noqa: E402
import generate  # noqa: E402
import simulator as sim  # noqa: E402

KNOWN = [{"effect": "platform_filter", "fb_hz": 6.0}, {"effect": "delay", "tau_s": 0.035}]
HIDDEN = {"effect": "lowpass", "fc_hz": 4.0, "order": 1}
RATE_HZ = 100.0
#: The issue's chirp: 33.8 s, 0.3-8 Hz, constant acceleration amplitude.
SWEEP = dict(f0_hz=0.3, f1_hz=8.0, sweep_s=33.8, acc_m_s2=0.2)


def _chirp(kind: str, repeats: int) -> chirp.Chirp:
    return chirp.Chirp(kind=kind, repeats=repeats, **SWEEP)


def _multisine(n_periods: int, seed: int = 5) -> sim.Multisine:
    return generate.draw_multisine(np.random.default_rng(seed), "heave", n_periods, 10.0)


def _setpoint(signal) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(signal.duration_s * RATE_HZ)) / RATE_HZ
    return t, signal(t)[0]


# --- the rule on the input alone -----------------------------------------------------------


@pytest.mark.parametrize("kind, repeats", [("linear", 1), ("linear", 3), ("exponential", 1),
                                           ("exponential", 3)])
def test_a_chirp_goes_to_the_estimator_for_any_input_with_a_reason(kind, repeats):
    t, x = _setpoint(_chirp(kind, repeats))
    c = choose_estimator(t, x, max_freq_hz=0.45 * RATE_HZ)
    assert c.estimator == "fir" and c.requested == "auto"
    assert c.reason and "\n" not in c.reason
    if c.n_periods is not None:  # a "period" was found: the evidence against it is stated
        assert (c.n_periods < MIN_PERIODS or c.line_power_fraction < MIN_LINE_POWER), c
        assert f"{c.n_periods} whole period" in c.reason
        assert f"{100 * c.line_power_fraction:.1f} %" in c.reason
    else:
        assert "not a periodic test signal" in c.reason


def test_the_chirp_played_three_times_is_refused_for_its_one_period():
    """The issue's case: a period of ~33.8 s is found, with one steady period and little of
    the input's power on the lines picked."""
    t, x = _setpoint(_chirp("linear", 3))
    c = choose_estimator(t, x, max_freq_hz=0.45 * RATE_HZ)
    assert c.n_periods == 1 and abs(c.period_s - 33.8) < 0.1
    assert c.line_power_fraction < 0.5
    assert "needs at least 2 whole periods" in c.reason


@pytest.mark.parametrize("n_periods", [3, 4])
def test_a_multisine_of_two_whole_periods_or_more_goes_to_the_lines(n_periods):
    # the simulator fades in over the first period: n_periods - 1 steady ones
    t, x = _setpoint(_multisine(n_periods))
    c = choose_estimator(t, x, max_freq_hz=0.45 * RATE_HZ)
    assert c.estimator == "lines", c.reason
    assert c.n_periods >= MIN_PERIODS and c.line_power_fraction > 0.999
    assert c.reason.startswith(f"periodic: {c.n_periods} whole periods of 10 s")


def test_one_steady_period_of_a_multisine_is_not_enough():
    # three periods: faded in over the first (the simulator), out over the third (here)
    t, x = _setpoint(_multisine(3))
    x = x * np.where(t < 20.0, 1.0, np.cos(0.5 * np.pi * np.clip(t - 20.0, 0, 10) / 10) ** 2)
    c = choose_estimator(t, x, max_freq_hz=0.45 * RATE_HZ)
    assert c.estimator == "fir" and c.n_periods == 1
    assert c.line_power_fraction > 0.99  # the lines are right, one period is too few


def test_power_between_the_lines_sends_a_periodic_input_to_fir():
    """Three steady periods, but a chirp added on top: the power off the lines decides."""
    t, x = _setpoint(_multisine(4))
    acc = float(np.sqrt(np.mean(_multisine(4).acc_amps ** 2)))
    mixed = x + chirp.Chirp(0.3, 8.0, t[-1], acc)(t)[0]
    c = choose_estimator(t, mixed, max_freq_hz=0.45 * RATE_HZ)
    assert c.estimator == "fir"
    assert c.n_periods >= MIN_PERIODS and c.line_power_fraction < MIN_LINE_POWER, c
    assert f"at least {100 * MIN_LINE_POWER:.0f} % there" in c.reason
    weaker = x + chirp.Chirp(0.3, 8.0, t[-1], 0.3 * acc)(t)[0]  # a little power off them
    assert choose_estimator(t, weaker, max_freq_hz=0.45 * RATE_HZ).estimator == "lines"


def test_an_estimator_asked_for_is_used_and_the_evidence_still_said():
    t, x = _setpoint(_chirp("linear", 3))
    lines = choose_estimator(t, x, requested="lines", max_freq_hz=0.45 * RATE_HZ)
    assert lines.estimator == "lines" and lines.reason.startswith("asked for")
    assert "1 whole period" in lines.reason
    fir = choose_estimator(*_setpoint(_multisine(4)), requested="fir")
    assert fir.estimator == "fir" and fir.reason.startswith("asked for")


# --- through bags and the commands ---------------------------------------------------------


def _write_case(out: Path, signal, seed: int) -> Path:
    rec = sim.simulate(signal, "heave", KNOWN + [HIDDEN], RATE_HZ, RATE_HZ, 0.02, 0.003,
                       np.random.default_rng(seed))
    out.mkdir(parents=True)
    sim.write_bag(rec, out / "bag")
    (out / "model.yaml").write_text(yaml.safe_dump({"name": "known", "blocks": KNOWN}))
    return out


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    d = tmp_path_factory.mktemp("choice")
    return {"linear x3": _write_case(d / "lin3", _chirp("linear", 3), 27),
            "exponential": _write_case(d / "exp1", _chirp("exponential", 1), 28),
            "multisine": _write_case(d / "ms", _multisine(4), 29)}


def _cli(args, capsys) -> tuple[dict, str]:
    code = main([*args, "--json", "-"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out), out.err


@pytest.mark.parametrize("case", ["linear x3", "exponential"])
def test_analyse_and_diagnose_a_chirp_with_no_option(cases, case, capsys):
    bag, model = cases[case] / "bag", cases[case] / "model.yaml"
    doc, err = _cli(["analyse", str(bag)], capsys)
    assert doc["estimator"] == "fir"
    choice = doc["estimator_choice"]
    assert choice["estimator"] == "fir" and choice["requested"] == "auto" and choice["reason"]
    assert f"heave: estimator fir (auto): {choice['reason']}" in err.splitlines()
    assert "periods of" not in err.splitlines()[1]  # no "1 periods of 33.8 s"

    doc, err = _cli(["diagnose", str(bag), "--model", str(model)], capsys)
    assert doc["estimator"] == "fir"
    assert [c["estimator"] for c in doc["estimator_choices"]] == ["fir"]
    assert f"bag: estimator fir (auto): {doc['estimator_choices'][0]['reason']}" in err
    v = doc["verdict"]
    assert (v["effect"], v["action"]) == ("lowpass", "add"), err
    top = doc["candidates"][0]
    assert top["effect"] == "lowpass"
    lo, hi = top["ci95"]["fc_hz"]
    assert lo <= HIDDEN["fc_hz"] <= hi, (lo, v["params"], hi)
    assert hi - lo < 0.05 * HIDDEN["fc_hz"]  # an interval that says something


def test_a_multisine_still_goes_to_the_lines_and_says_why(cases, capsys):
    bag, model = cases["multisine"] / "bag", cases["multisine"] / "model.yaml"
    doc, err = _cli(["analyse", str(bag)], capsys)
    choice = doc["estimator_choice"]
    assert doc["estimator"] == "lines" and choice["estimator"] == "lines"
    assert choice["reason"].startswith("periodic: 3 whole periods of 10 s")
    assert f"heave: estimator lines (auto): {choice['reason']}" in err.splitlines()
    doc, err = _cli(["compare", str(bag), "--model", str(model)], capsys)
    assert doc["estimator"] == "lines"
    assert doc["estimator_choices"][0]["reason"].startswith("periodic: 3 whole periods")


def test_estimator_lines_is_obeyed_on_the_chirp(cases, capsys):
    doc, err = _cli(["analyse", str(cases["linear x3"] / "bag"), "--estimator", "lines"],
                    capsys)
    assert doc["estimator"] == "lines"
    assert doc["estimator_choice"]["requested"] == "lines"
    assert doc["estimator_choice"]["reason"].startswith("asked for (--estimator lines)")
