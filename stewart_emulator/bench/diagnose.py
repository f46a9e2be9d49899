"""Benchmark of one ``diagnose`` on a 60 s, 500 Hz recording with the whole effect library.

Keys (each beside its baseline, measured in the same run; best of ``repeats``):

* ``diagnose_s``: bag read, reduction to channels and the diagnosis of a 60 s recording
  (5 whole periods of the 10 s test multisine, 5 s fades, 500 Hz setpoint and pose) whose
  truth hides a backlash, so that the nonlinear candidates run as well as the linear ones;
* ``diagnose_df_only_s``: the baseline, the same bag read plus the describing function of the
  driven DOF alone (:func:`estimate_describing_function`); ``diagnose_over_df`` their ratio;
* ``diagnose_candidates``: candidates fitted; ``diagnose_linear_case_s``: the same recording
  with a hidden resonance (no distortion: the nonlinear candidates are not offered);
* ``diagnose_pair_case_s``: a hidden resonance *and* an extra delay, so that the best single
  effect leaves the data unexplained and the pairs are fitted jointly
  (``diagnose_pair_ok``: the verdict and its ``next`` are those two).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from stewart_emulator.core.dofs import DOFS
from stewart_emulator.core.model import Model
from stewart_emulator.core.registry import block_from_dict
from stewart_emulator.core.series import s_to_stamp_ns
from stewart_emulator.core.signals import default_multisine

RATE_HZ = 500.0
INPUT, OUTPUT = "/stewart/setpoint", "/stewart/platform/pose"


def _write_bag(path: Path, truth: Model, seed: int = 0) -> None:
    from stewart_emulator.io.bag import BagWriter

    sig = default_multisine("heave", n_periods=5, fade_s=5.0)
    t = np.arange(0.0, sig.duration_s, 1.0 / RATE_HZ)
    u = sig.sample(t)
    y = truth.simulate(t, u)[0] + np.random.default_rng(seed).normal(0.0, 2e-5, u.shape)
    stamps = np.array([1_700_000_000 * 10**9 + s_to_stamp_ns(float(x)) for x in t])
    with BagWriter(path) as w:
        w.write_series(INPUT, "geometry_msgs/msg/PoseStamped", stamps, u, "platform_neutral")
        w.write_series(OUTPUT, "geometry_msgs/msg/PoseStamped", stamps, y, "platform_neutral")


def _diagnose(bag: Path, model: Model):
    from stewart_emulator.analysis.measurement import make_run, measure
    from stewart_emulator.analysis.diagnose import diagnose
    from stewart_emulator.io.bag import read_topic

    run = make_run(read_topic(bag, INPUT), read_topic(bag, OUTPUT), "heave")
    return diagnose(measure([run], "heave"), model)


def _df_only(bag: Path) -> None:
    from stewart_emulator.analysis.measurement import LINE_SPAN_DB
    from stewart_emulator.analysis.describing import (Excitation, dof_signal,
                                                      estimate_describing_function,
                                                      find_excitation)
    from stewart_emulator.io.bag import read_topic

    sp, out = read_topic(bag, INPUT), read_topic(bag, OUTPUT)
    t, x, _ = dof_signal(sp, "heave")
    to, y, dom = dof_signal(out, "heave")
    t0 = t[0]
    exc = find_excitation(t - t0, x, max_freq_hz=0.45 * RATE_HZ)
    keep = exc.line_db >= exc.line_db.max() - LINE_SPAN_DB  # same line selection as compare
    exc = Excitation(exc.period_s, exc.harmonic[keep], exc.t0_s, exc.n_periods,
                     exc.line_db[keep])
    estimate_describing_function((t - t0, x), (to - t0, y), "heave", "position", dom,
                                 excitation=exc)


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run(quick: bool = False) -> dict[str, float]:
    """Diagnosis time of a 60 s recording (s) and its describing-function baseline."""
    import stewart_emulator.analysis.diagnose  # noqa: F401  (imports are not the diagnosis)
    import stewart_emulator.io.bag  # noqa: F401

    base = Model.reduced(5.0, 0.035, name="baseline")
    repeats = 1 if quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        nl, lin = Path(tmp) / "backlash", Path(tmp) / "resonance"
        _write_bag(nl, base.with_block(block_from_dict(
            {"effect": "backlash", "width": 0.001, "dofs": ["heave"]})))
        _write_bag(lin, base.with_block(block_from_dict(
            {"effect": "resonance", "freq_hz": 5.7, "damping": 0.25, "dofs": ["heave"]})))
        pair = Path(tmp) / "pair"
        _write_bag(pair, Model.reduced(5.0, 0.047).with_block(block_from_dict(
            {"effect": "resonance", "freq_hz": 5.7, "damping": 0.25, "dofs": ["heave"]})))
        t_diag, d = _best(lambda: _diagnose(nl, base), repeats)
        t_df, _ = _best(lambda: _df_only(nl), repeats)
        t_lin, _ = _best(lambda: _diagnose(lin, base), repeats)
        t_pair, dp = _best(lambda: _diagnose(pair, base), repeats)
        named = {dp.verdict.candidate.effect if dp.verdict else None,
                 dp.next.candidate.effect if dp.next else None}
    return {"diagnose_s": t_diag, "diagnose_df_only_s": t_df,
            "diagnose_over_df": t_diag / max(t_df, 1e-12),
            "diagnose_candidates": float(len(d.candidates)),
            "diagnose_linear_case_s": t_lin, "diagnose_pair_case_s": t_pair,
            "diagnose_pair_ok": float(named == {"delay", "resonance"}),
            "diagnose_verdict_ok": float(d.verdict is not None
                                         and d.verdict.candidate.effect == "backlash"),
            "diagnose_samples": float(60 * RATE_HZ), "diagnose_dofs": float(len(DOFS))}


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
