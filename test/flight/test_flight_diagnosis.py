"""The diagnosis from a flight: a host that hides an effect, found from an ordinary flight's
recording -- no test signal -- and compensated as from a multisine.

The C172 cruising (JSBSim's ``c1722``) in light MIL-F-8785C turbulence (``--set
atmosphere/turb-type=3 --set atmosphere/turbulence/milspec/severity=2``) is flown through
the real pipeline (``stewart-emulator fly``: flight_node -> cueing_node -> emulator -> virtual
IMU -> bag, real nodes on real DDS, real JSBSim, in real time), the emulator running the
paper's reduced model (fb 5 Hz, 35 ms) on a host that is not what the user believes:

* 15 ms more delay than the SRS preset in every DOF: ``diagnose`` with the chain the user
  believes (model, then the SRS host) names "refit delay" on the most excited DOF with its
  95 % interval, and the hidden delay lies in it (within four standard errors: the
  estimator's own, not a tolerance of this machine's);
* a 9 Hz mode the user's host (the paper's measured SRS delays alone) lacks: ``diagnose``
  names "add resonance" at 9 Hz, damping 0.15, each in its interval; ``compensate`` on the
  same recording identifies the host per DOF (a DOF the flight leaves too quiet is said and
  left as the target), writes the emulator model, the same flight flown again with it
  moves the cabin like the target: its measured error against the target falls at least
  fourfold (13.8x when this was written).

A tilt-coordinated washout puts the cabin's own motion mostly below 2 Hz, where a delay of
15 ms is a few degrees of phase; the turbulence excites 1-16 Hz, where the host's delay and
modes show.  Each flight takes about a minute: ``slow``.
"""

from __future__ import annotations

import json
import math

import pytest
import yaml

pytest.importorskip("jsbsim")

from stewart_emulator.cli.main import main  # noqa: E402
from stewart_emulator.resources import config_path  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.pipeline]

FLIGHT = ["c1722", "--start-s", "10", "--duration-s", "30", "--hold-s", "3",
          "--set", "atmosphere/turb-type=3", "--set", "atmosphere/turbulence/milspec/severity=2"]
FB5 = str(config_path("models", "mpi_reduced_fb5.yaml"))
#: The SRS preset's blocks (core/imu.py HOST_PRESETS["srs"]) and the paper's measured SRS
#: delays (Table 5, "srs_delay_only"), as the user believes them.
SRS = [{"effect": "delay", "tau_s": 0.0215, "dofs": ["surge", "sway", "heave"]},
       {"effect": "delay", "tau_s": 0.0205, "dofs": ["roll", "pitch", "yaw"]},
       {"effect": "resonance", "freq_hz": 14.0, "damping": 0.1}]
SRS_DELAYS = [{"effect": "delay", "tau_s": 0.024, "dofs": ["surge", "sway", "heave"]},
              {"effect": "delay", "tau_s": 0.023, "dofs": ["roll", "pitch", "yaw"]}]
MODEL = [{"effect": "platform_filter", "fb_hz": 5.0}, {"effect": "delay", "tau_s": 0.035}]


def _scenario(path, host_blocks, model=FB5):
    path.write_text(yaml.safe_dump({
        "name": path.stem, "model": str(model), "rate_hz": 200, "command_rate_hz": 200,
        "host": {"name": "the host as it is", "blocks": host_blocks},
        "imu": {"profile": "mpi_imu", "rate_hz": 200, "seed": 3}}))
    return path


def _believed(path, host_blocks):
    path.write_text(yaml.safe_dump({"name": "believed chain", "blocks": MODEL + host_blocks}))
    return path


def _fly(tmp_path, name, scenario, *extra):
    out = tmp_path / name
    rc = main(["fly", *FLIGHT, "--scenario", str(scenario), "--out", str(out), *extra])
    doc = json.loads((out / "fly.json").read_text())
    assert rc == 0 and doc["problems"] == [] and doc["fit_as_measurement"], doc["problems"]
    # a washout that clips makes setpoint -> pose nonlinear: this flight stays inside
    clipped = doc["cues"]["clipping"]["in_window"]
    assert clipped["emulator.limited_ticks"] == 0, clipped
    return out / "bag"


def _diagnose(tmp_path, bag, belief):
    out = tmp_path / f"{bag.parent.name}_diagnosis.json"
    assert main(["diagnose", str(bag), "--model", str(belief), "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["estimator"] == "fir", d["estimator"]  # an ordinary run, not a test signal
    return d


def _within(value, ci, truth, n_se=4.0):
    """``truth`` within ``n_se`` standard errors of ``value`` (the 95 % interval's half
    width over 1.96)."""
    se = (ci[1] - ci[0]) / (2 * 1.96)
    return abs(value - truth) <= n_se * se, f"{value:.5g} [{ci[0]:.5g}, {ci[1]:.5g}] vs {truth}"


def test_a_hidden_delay_is_named_from_a_flight(tmp_path):
    late = [dict(b, tau_s=b["tau_s"] + 0.015) if b["effect"] == "delay" else b for b in SRS]
    bag = _fly(tmp_path, "late_host", _scenario(tmp_path / "late.yaml", late), "--processes")
    d = _diagnose(tmp_path, bag, _believed(tmp_path / "believed.yaml", SRS))
    v = d["verdict"]
    assert v is not None and (v["action"], v["effect"]) == ("refit", "delay"), d["statement"]
    truth = {"surge": 0.0365, "sway": 0.0365, "heave": 0.0365, "roll": 0.0355,
             "pitch": 0.0355, "yaw": 0.0355}[d["dof"]]
    believed = truth - 0.015
    tau, ci = v["params"]["tau_s"], v["ci95"]["tau_s"]
    # the refit delay is one of the chain's two in this DOF (the model's 35 ms or the
    # host's); what it adds to it is the hidden 15 ms
    was = min((0.035, believed), key=lambda w: abs(tau - w - 0.015))
    assert f"not tau_s {was:g}" in v["evidence"], v["evidence"]
    extra = tau - was
    ok, why = _within(extra, (ci[0] - was, ci[1] - was), 0.015)
    assert ok, why
    assert f"+{1e3 * extra:.1f} ms of unmodelled delay" in d["statement"], d["statement"]


def test_a_hidden_mode_is_named_and_compensated_from_a_flight(tmp_path):
    mode = {"effect": "resonance", "freq_hz": 9.0, "damping": 0.15}
    bag = _fly(tmp_path, "mode_host", _scenario(tmp_path / "mode.yaml", SRS_DELAYS + [mode]))
    d = _diagnose(tmp_path, bag, _believed(tmp_path / "believed.yaml", SRS_DELAYS))
    v = d["verdict"]
    assert v is not None and (v["action"], v["effect"]) == ("add", "resonance"), d["statement"]
    for key in ("freq_hz", "damping"):
        ok, why = _within(v["params"][key], v["ci95"][key], mode[key])
        assert ok, (key, why)

    # compensate on the flight, as on a multisine: every DOF the flight moved
    emu, comp = tmp_path / "emulator.yaml", tmp_path / "compensate.json"
    assert main(["compensate", str(bag), "--target", FB5, "--sensor", "mpi_imu",
                 "--write-model", str(emu), "--json", str(comp)]) == 0
    c = json.loads(comp.read_text())
    assert "heave" in c["dofs"]
    assert set(c["dofs"]) | set(c["left_out"]) == {"surge", "sway", "heave", "roll", "pitch",
                                                   "yaw"}
    assert all(why for why in c["left_out"].values())
    host = c["dofs"]["heave"]["host"]
    ok, why = _within(host["delay_s"], host["delay_ci95"], 0.024)
    assert ok, why
    (m,) = [m for m in host["modes"] if abs(m["freq_hz"] - 9.0) < 1.0]
    ok, why = _within(m["freq_hz"], m["freq_ci95"], 9.0)
    assert ok, why
    before = c["dofs"]["heave"]["error_vs_target"]["before"]

    # the same flight again, the emulator running the compensated model: measured
    bag2 = _fly(tmp_path, "compensated", _scenario(tmp_path / "comp.yaml",
                                                   SRS_DELAYS + [mode], model=emu))
    comp2 = tmp_path / "compensate2.json"
    assert main(["compensate", str(bag2), "--target", FB5, "--sensor", "mpi_imu",
                 "--dof", "heave", "--write-model", str(tmp_path / "again.yaml"),
                 "--json", str(comp2)]) == 0
    after = json.loads(comp2.read_text())["dofs"]["heave"]["error_vs_target"]["before"]
    assert math.isfinite(after) and after <= before / 4.0, (before, after)
