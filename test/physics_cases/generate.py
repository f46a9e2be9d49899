#!/usr/bin/env python3
"""Write blind cases from the independent simulator, in the layout of shared/blind-cases.

    python test/physics_cases/generate.py OUT_DIR [--seed S] [--n N]

Case i (c1 .. cN) is drawn from its own generator seeded with S + i; its kind cycles through
KINDS (in an order shuffled by S), everything else (DOF, rates, noise, multisine, fb, known
delays, the hidden parameters) is drawn at random.  Each case: cN/bag/ (rosbag2, MCAP),
cN/model.yaml (baseline: platform filter + known delays), cN/true_model.yaml, cN/truth.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import simulator as sim  # noqa: E402

KINDS = ("none", "fb", "delay", "gain", "lowpass1", "lowpass2", "resonance", "rate_limit",
         "backlash", "resonance+delay", "lowpass+delay", "gain+resonance", "rate_limit+delay")
IMU_RATES = (100.0, 200.0, 400.0, 500.0)
SETPOINT_RATES = (50.0, 100.0, 200.0, 250.0)
PERIODS = (10.0, 12.5, 15.0, 20.0)
NOISE_ACC, NOISE_GYRO = 0.02, 0.003


def third_order_clean(k):
    """No non-trivial product of order 2 or 3 (|+-a +-b [+-c]|, trivial: a + b - b) of the
    excited harmonics lands on an excited harmonic."""
    ks = sorted(set(int(x) for x in k))
    kset = set(ks)
    for a in ks:
        for b in ks:
            if a < b and (a + b in kset or b - a in kset):
                return False
            for c in ks:
                for sb in (1, -1):
                    for sc in (1, -1):
                        if (sb == -1 and b == a) or (sc == -1 and c == a) or \
                                (sb != sc and b == c):
                            continue                       # contains x - x: trivial
                        if abs(a + sb * b + sc * c) in kset:
                            return False
    return True


def draw_multisine(rng, dof, n_periods=None, period=None):
    period = float(period or rng.choice(PERIODS))
    if n_periods is None:
        n_periods = int(rng.integers(3, 6))
        while n_periods > 3 and period * n_periods > 80.0:
            n_periods -= 1
    n_lines = int(rng.integers(5, 9))
    kmin, kmax = int(np.ceil(0.1 * period - 1e-9)), int(np.floor(7.1 * period + 1e-9))
    best = None
    for attempt in range(400):
        f_lo, f_hi = rng.uniform(0.1, 0.25), rng.uniform(6.0, 7.1)
        tgt = np.exp(np.linspace(np.log(f_lo), np.log(f_hi), n_lines)
                     + rng.normal(0, 0.08, n_lines) * (np.arange(n_lines) % (n_lines - 1) > 0))
        k = np.round((tgt * period - 1) / 2) * 2 + 1          # odd harmonics
        k = np.clip(k, kmin + (kmin % 2 == 0), kmax - (kmax % 2 == 0)).astype(int)
        k = np.unique(k)
        if len(k) < n_lines:
            continue
        best = k            # odd harmonics (even-order products miss every line), like the
        break               # shared cases; not forced clean to third order (theirs is not)
    k = best
    f = k / period
    trans = dof in sim.TRANSLATIONS
    lo = rng.uniform(0.05, 0.08) if trans else rng.uniform(0.05, 0.1)
    hi = rng.uniform(0.15, 0.2) if trans else rng.uniform(0.5, 1.0)
    amps = np.exp(np.interp(np.log(f), [np.log(f[0]), np.log(f[-1])], [np.log(lo), np.log(hi)]))
    amps = np.clip(amps * rng.uniform(0.85, 1.15, len(f)), 0.05, 0.2 if trans else 1.0)
    phases = rng.uniform(0, 2 * np.pi, len(f))
    return sim.Multisine(period, f, amps, phases, n_periods)


def draw_hidden(rng, kind):
    """Linear hidden blocks (nonlinear ones are sized after a first simulation)."""
    hid = []
    parts = kind.split("+")
    for part in parts:
        if part in ("none", "fb"):
            continue
        if part == "delay":
            hid.append({"effect": "delay", "tau_s": round(float(rng.uniform(0.005, 0.025)), 4)})
        elif part == "gain":
            k = rng.uniform(0.8, 0.93) if rng.random() < 0.5 else rng.uniform(1.07, 1.2)
            hid.append({"effect": "gain", "k": round(float(k), 3)})
        elif part in ("lowpass1", "lowpass"):
            order = 1 if part == "lowpass1" or rng.random() < 0.5 else 2
            fc = rng.uniform(2.0, 8.0) if order == 1 else rng.uniform(3.0, 9.0)
            hid.append({"effect": "lowpass", "fc_hz": round(float(fc), 2), "order": order})
        elif part == "lowpass2":
            hid.append({"effect": "lowpass", "fc_hz": round(float(rng.uniform(3.0, 9.0)), 2),
                        "order": 2})
        elif part == "resonance":
            hid.append({"effect": "resonance", "freq_hz": round(float(rng.uniform(3.5, 9.0)), 2),
                        "damping": round(float(rng.uniform(0.12, 0.45)), 3)})
        elif part in ("rate_limit", "backlash"):
            hid.append({"effect": part})                      # sized later
        else:
            raise ValueError(part)
    # order in the chain: linear, then delay, then nonlinear (a delay commutes with all)
    rank = {"delay": 1, "rate_limit": 2, "backlash": 2}
    return sorted(hid, key=lambda h: rank.get(h["effect"], 0))


def model_doc(name, fb, delays, extra=()):
    blocks = [{"effect": "platform_filter", "fb_hz": float(fb)}]
    blocks += [{"effect": "delay", "tau_s": float(d)} for d in delays]
    blocks += [dict(b) for b in extra]
    return {"name": name, "blocks": blocks}


def make_case(out, seed, kind=None, dof=None, imu_hz=None, setpoint_hz=None, n_periods=None,
              period=None, noise_scale=None, hidden=None, noise_seed=None):
    """Draw and write one case into directory ``out``; returns its truth dict.  Any argument
    given overrides the draw (``hidden``: the hidden list, nonlinear ones fully sized;
    ``noise_seed``: another realisation of the IMU noise, everything else unchanged)."""
    rng = np.random.default_rng(seed)
    kind = kind or str(rng.choice(KINDS))
    dof = dof or str(rng.choice(sim.DOFS))
    imu_hz = float(imu_hz or rng.choice(IMU_RATES))
    setpoint_hz = float(setpoint_hz or rng.choice(SETPOINT_RATES))
    ms = draw_multisine(rng, dof, n_periods, period)
    true_fb = round(float(rng.uniform(4.0, 10.0)), 1)
    model_fb = true_fb
    if kind == "fb":
        d = rng.uniform(0.25, 0.5) * (1 if rng.random() < 0.5 else -1)
        model_fb = round(true_fb * (1 + d), 1)
    known = [round(float(rng.uniform(0.030, 0.040)), 3), round(float(rng.uniform(0.015, 0.030)), 3)]
    if noise_scale is None:
        sa, sg = np.exp(rng.uniform(np.log(0.5), np.log(3.0), 2))
    else:
        sa = sg = float(noise_scale)
    noise_acc, noise_gyro = round(NOISE_ACC * sa, 5), round(NOISE_GYRO * sg, 6)
    hid = draw_hidden(rng, kind) if hidden is None else [dict(h) for h in hidden]
    base = model_doc("baseline", model_fb, known)["blocks"]
    true_base = model_doc("truth", true_fb, known)["blocks"]

    if any(h["effect"] in sim.NONLINEAR and len(h) == 1 for h in hid):
        lin = true_base + [h for h in hid if h["effect"] not in sim.NONLINEAR]
        t, y, yv, x, xv = sim.simulate_motion(ms, lin)
        steady = t >= ms.period_s
        vpk, ppk = float(np.max(np.abs(xv[steady]))), float(np.max(np.abs(x[steady])))
        for h in hid:
            if h["effect"] == "rate_limit" and "max_rate" not in h:
                h["max_rate"] = float(f"{rng.uniform(0.35, 0.70) * vpk:.4g}")
            if h["effect"] == "backlash" and "width" not in h:
                h["width"] = float(f"{rng.uniform(0.02, 0.15) * ppk:.4g}")

    chain = true_base + hid
    noise_rng = rng if noise_seed is None else np.random.default_rng([int(seed), int(noise_seed)])
    rec = sim.simulate(ms, dof, chain, imu_hz, setpoint_hz, noise_acc, noise_gyro, noise_rng)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sim.write_bag(rec, out / "bag")
    (out / "model.yaml").write_text(yaml.safe_dump(model_doc("baseline", model_fb, known),
                                                   sort_keys=False))
    (out / "true_model.yaml").write_text(yaml.safe_dump(model_doc("truth", true_fb, known, hid),
                                                        sort_keys=False))
    truth = {"dof": dof, "hidden": hid, "true_fb_hz": true_fb, "model_fb_hz": model_fb,
             "known_delays_s": known, "imu_hz": imu_hz, "noise_accel_m_s2": noise_acc,
             "noise_gyro_rad_s": noise_gyro, "setpoint_hz": setpoint_hz,
             "kind": kind, "seed": int(seed),
             "multisine": {"period_s": ms.period_s, "n_periods": ms.n_periods,
                           "freqs_hz": [round(float(f), 6) for f in ms.freqs_hz],
                           "acc_amps": [round(float(a), 5) for a in ms.acc_amps],
                           "third_order_clean": third_order_clean(
                               np.round(ms.freqs_hz * ms.period_s))},
             "peak_input_speed": rec.extra["peak_input_speed"],
             "peak_input_pos": rec.extra["peak_input_pos"]}
    (out / "truth.json").write_text(json.dumps(truth, indent=1))
    return truth


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--seed", type=int, default=7000)
    ap.add_argument("--n", type=int, default=13)
    a = ap.parse_args(argv)
    order = list(KINDS)
    np.random.default_rng(a.seed).shuffle(order)
    for i in range(1, a.n + 1):
        kind = order[(i - 1) % len(order)]
        tr = make_case(Path(a.out) / f"c{i}", a.seed + i, kind=kind)
        hid = ", ".join(f"{h['effect']} " + " ".join(f"{k}={v}" for k, v in h.items() if k != "effect")
                        for h in tr["hidden"]) or "-"
        print(f"c{i}: {kind:17s} {tr['dof']:6s} imu {tr['imu_hz']:.0f} sp {tr['setpoint_hz']:.0f} "
              f"fb {tr['true_fb_hz']}/{tr['model_fb_hz']}  {hid}", flush=True)


if __name__ == "__main__":
    main()
