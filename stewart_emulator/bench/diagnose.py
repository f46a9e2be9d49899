"""Benchmark of ``diagnose`` and ``compare``: a periodic test, an ordinary drive and the
complete model as the base, each beside the describing function alone.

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
  (``diagnose_pair_ok``: the verdict and its ``next`` are those two);
* ``diagnose_car_s``: an ordinary run, no test signal: a 90 s car drive (accelerating,
  braking, lane changes on a rough road, :func:`car_vehicle`) through the project's
  classical washout (``mpi_table1``, :class:`~stewart_emulator.core.cueing.Washout`) at
  100 Hz, the reduced model with two hidden effects in surge (a 2 Hz low-pass and 15 ms of
  extra delay, so that pairs are fitted) simulated offline, setpoint and pose in a real MCAP
  bag; diagnosed in surge by the any-input (fir) estimator.  Baseline
  ``diagnose_car_df_only_s``: the bag read plus the fir describing function alone
  (:func:`~stewart_emulator.analysis.spectral.estimate_any`); ``diagnose_car_verdict_ok``:
  the verdict and its ``next`` are the low-pass and the delay;
* ``diagnose_full_s``: the complete Section III model (``config/models/mpi_full.yaml``) as
  the base, an 80 s pitch multisine (7 periods of 10 s, 5 s fades, 100 Hz), the truth that
  model with a hidden pitch resonance; baseline ``diagnose_full_df_only_s``;
  ``compare_full_s``: one ``compare`` of the same bag against ``mpi_full``;
* ``*_s_per_min``: seconds of diagnosis per minute of recording;
* ``*_cpu_s``: the same diagnosis's processor time (s) -- on a shared machine the wall time
  also counts other work (and a multi-threaded BLAS waiting for cores), the processor time
  only this one.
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
#: Pose noise of the synthetic recordings (m, rad).
POSE_NOISE = 2e-5
#: The ordinary drive: length (s), rate (Hz) and its manoeuvres (start s, length s, axis,
#: peak acceleration m/s^2; a lane change goes out and back).
CAR_S, CAR_RATE_HZ = 90.0, 100.0
CAR_MANOEUVRES = (
    (2.0, 8.0, "x", 1.5), (13.0, 4.0, "y", 1.2), (20.0, 4.0, "x", -2.4),
    (27.0, 10.0, "x", 1.2), (40.0, 4.0, "y", -1.5), (47.0, 4.0, "y", 1.2),
    (55.0, 4.0, "x", -1.8), (62.0, 6.0, "x", 0.9), (71.0, 4.0, "y", -1.2),
    (79.0, 3.0, "x", -3.0))
#: Road roughness, band-limited (Hz), RMS: longitudinal, lateral, vertical (m/s^2) and roll,
#: pitch rate (rad/s).
ROAD_BAND_HZ = (0.5, 8.0)
ROAD_RMS = (0.3, 0.3, 0.4, 0.02, 0.02)
#: Speed (m/s) that turns a lateral acceleration into a yaw rate.
CAR_SPEED_M_S = 20.0
#: The complete-model case: rate (Hz), periods and fade (s) of the pitch multisine.
FULL_RATE_HZ, FULL_PERIODS, FULL_FADE_S = 100.0, 7, 5.0
FULL_MODEL = "mpi_full"


def _stamps(t: np.ndarray) -> np.ndarray:
    return np.array([1_700_000_000 * 10**9 + s_to_stamp_ns(float(x)) for x in t])


def _write(path: Path, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> None:
    from stewart_emulator.io.bag import BagWriter

    stamps = _stamps(t)
    with BagWriter(path) as w:
        w.write_series(INPUT, "geometry_msgs/msg/PoseStamped", stamps, u, "platform_neutral")
        w.write_series(OUTPUT, "geometry_msgs/msg/PoseStamped", stamps, y, "platform_neutral")


def _write_bag(path: Path, truth: Model, seed: int = 0) -> None:
    sig = default_multisine("heave", n_periods=5, fade_s=5.0)
    t = np.arange(0.0, sig.duration_s, 1.0 / RATE_HZ)
    u = sig.sample(t)
    y = truth.simulate(t, u)[0] + np.random.default_rng(seed).normal(0.0, POSE_NOISE, u.shape)
    _write(path, t, u, y)


# --- an ordinary drive ---------------------------------------------------------------------


def _pulse(t: np.ndarray, t0_s: float, dur_s: float) -> np.ndarray:
    s = np.clip((t - t0_s) / dur_s, 0.0, 1.0)
    return np.sin(np.pi * s) ** 2


def car_vehicle(t_s: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A car's specific force ``(n, 3)`` (m/s^2, gravity included, body axes REP-103) and
    body rate ``(n, 3)`` (rad/s) on ``t_s``: :data:`CAR_MANOEUVRES` plus road roughness."""
    from stewart_emulator.core.frames import GRAVITY_M_S2

    acc, rate = np.zeros((t_s.size, 3)), np.zeros((t_s.size, 3))
    for t0, dur, axis, a in CAR_MANOEUVRES:
        if axis == "x":
            acc[:, 0] += a * _pulse(t_s, t0, dur)
        else:
            s = np.clip((t_s - t0) / dur, 0.0, 1.0)
            acc[:, 1] += a * np.sin(2 * np.pi * s)
    rng = np.random.default_rng(seed)
    f = np.fft.rfftfreq(t_s.size, float(t_s[1] - t_s[0]))
    band = (f > ROAD_BAND_HZ[0]) & (f < ROAD_BAND_HZ[1])

    def rough(rms: float) -> np.ndarray:
        x = np.fft.irfft(np.where(band, rng.normal(size=f.size)
                                  + 1j * rng.normal(size=f.size), 0.0), t_s.size)
        return rms * x / np.std(x)

    for j, rms in enumerate(ROAD_RMS[:3]):
        acc[:, j] += rough(rms)
    for j, rms in enumerate(ROAD_RMS[3:]):
        rate[:, j] += rough(rms)
    rate[:, 2] = acc[:, 1] / CAR_SPEED_M_S
    acc[:, 2] += GRAVITY_M_S2
    return acc, rate


def car_setpoint(duration_s: float = CAR_S, rate_hz: float = CAR_RATE_HZ,
                 seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The drive through the classical washout (``mpi_table1``): ``(t_s, pose (n, 6))``."""
    from stewart_emulator.core.cueing import Washout, load_washout

    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    f, w = car_vehicle(t, seed)
    wo = Washout(load_washout("mpi_table1"), 1.0 / rate_hz)
    return t, np.array([wo.step(f[i], w[i]).copy() for i in range(t.size)])


def simulate_recorded(truth: Model, t: np.ndarray, u: np.ndarray, seed: int = 0
                      ) -> np.ndarray:
    """``truth`` driven by setpoints ``u`` (on ``t``) reconstructed by a quintic spline on a
    1 ms grid, its pose at the setpoints' stamps plus white noise (:data:`POSE_NOISE`)."""
    from scipy.interpolate import make_interp_spline

    k = max(1, int(round((t[1] - t[0]) / 0.001)))
    fine = t[0] + (t[1] - t[0]) / k * np.arange((t.size - 1) * k + 1)
    sp = make_interp_spline(t, u, k=5, axis=0)
    pos = truth.simulate(fine, sp(fine), sp(fine, 1), sp(fine, 2))[0][::k]
    return pos + np.random.default_rng(seed).normal(0.0, POSE_NOISE, u.shape)


def _write_car_bag(path: Path, truth: Model) -> None:
    t, u = car_setpoint()
    _write(path, t, u, simulate_recorded(truth, t, u))


def _write_full_bag(path: Path, truth: Model) -> None:
    sig = default_multisine("pitch", n_periods=FULL_PERIODS, fade_s=FULL_FADE_S)
    t = np.arange(0.0, sig.duration_s, 1.0 / FULL_RATE_HZ)
    u = sig.sample(t)
    _write(path, t, u, simulate_recorded(truth, t, u))


# --- what is timed -------------------------------------------------------------------------


def _measurement(bag: Path, dof: str):
    from stewart_emulator.analysis.measurement import make_run, measure
    from stewart_emulator.io.bag import read_topic

    return measure([make_run(read_topic(bag, INPUT), read_topic(bag, OUTPUT), dof)], dof)


def _diagnose(bag: Path, model: Model, dof: str = "heave"):
    from stewart_emulator.analysis.diagnose import diagnose

    return diagnose(_measurement(bag, dof), model)


def _compare(bag: Path, model: Model, dof: str):
    from stewart_emulator.analysis.compare import compare

    return compare(_measurement(bag, dof), [("model", model)])


def _df_only(bag: Path, dof: str = "heave", rate_hz: float = RATE_HZ) -> None:
    from stewart_emulator.analysis.measurement import LINE_SPAN_DB
    from stewart_emulator.analysis.describing import (Excitation, dof_signal,
                                                      estimate_describing_function,
                                                      find_excitation)
    from stewart_emulator.io.bag import read_topic

    sp, out = read_topic(bag, INPUT), read_topic(bag, OUTPUT)
    t, x, _ = dof_signal(sp, dof)
    to, y, dom = dof_signal(out, dof)
    t0 = t[0]
    exc = find_excitation(t - t0, x, max_freq_hz=0.45 * rate_hz)
    keep = exc.line_db >= exc.line_db.max() - LINE_SPAN_DB  # same line selection as compare
    exc = Excitation(exc.period_s, exc.harmonic[keep], exc.t0_s, exc.n_periods,
                     exc.line_db[keep])
    estimate_describing_function((t - t0, x), (to - t0, y), dof, "position", dom,
                                 excitation=exc)


def _df_any(bag: Path, dof: str) -> None:
    """The fir describing function alone (no model, no candidates)."""
    from stewart_emulator.analysis.describing import dof_signal
    from stewart_emulator.analysis.spectral import estimate_any
    from stewart_emulator.io.bag import read_topic

    t, x, _ = dof_signal(read_topic(bag, INPUT), dof)
    to, y, dom = dof_signal(read_topic(bag, OUTPUT), dof)
    estimate_any((t - t[0], x), (to - t[0], y), dof, "position", dom)


def _best(fn, repeats: int) -> tuple[float, object]:
    return _timed(fn, repeats)[0::2]


def _timed(fn, repeats: int) -> tuple[float, float, object]:
    """Best wall time (s), best processor time (s) and the result of ``repeats`` calls."""
    best, cpu, out = float("inf"), float("inf"), None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return best, cpu, out


def _effects(d) -> set:
    return {d.verdict.candidate.effect if d.verdict else None,
            d.next.candidate.effect if d.next else None}


def _car_figures(tmp: Path, repeats: int) -> dict[str, float]:
    base = Model.reduced(5.0, 0.035, name="baseline")
    bag = tmp / "car"
    _write_car_bag(bag, Model.reduced(5.0, 0.05).with_block(block_from_dict(
        {"effect": "lowpass", "fc_hz": 2.0, "order": 1, "dofs": ["surge"]})))
    t_diag, c_diag, d = _timed(lambda: _diagnose(bag, base, "surge"), repeats)
    t_df, c_df, _ = _timed(lambda: _df_any(bag, "surge"), repeats)
    return {"diagnose_car_s": t_diag, "diagnose_car_df_only_s": t_df,
            "diagnose_car_cpu_s": c_diag, "diagnose_car_df_only_cpu_s": c_df,
            "diagnose_car_over_df": t_diag / max(t_df, 1e-12),
            "diagnose_car_s_per_min": t_diag * 60.0 / CAR_S,
            "diagnose_car_verdict_ok": float(_effects(d) == {"lowpass", "delay"})}


def _full_figures(tmp: Path, repeats: int) -> dict[str, float]:
    from stewart_emulator.resources import config_path

    base = Model.load(config_path("models", f"{FULL_MODEL}.yaml"))
    bag = tmp / "full"
    _write_full_bag(bag, base.with_block(block_from_dict(
        {"effect": "resonance", "freq_hz": 5.7, "damping": 0.25, "dofs": ["pitch"]})))
    duration = FULL_PERIODS * 10.0 + 2 * FULL_FADE_S
    t_diag, c_diag, d = _timed(lambda: _diagnose(bag, base, "pitch"), repeats)
    t_cmp, c_cmp, _ = _timed(lambda: _compare(bag, base, "pitch"), repeats)
    t_df, _ = _best(lambda: _df_only(bag, "pitch", FULL_RATE_HZ), repeats)
    return {"diagnose_full_s": t_diag, "diagnose_full_df_only_s": t_df,
            "diagnose_full_cpu_s": c_diag, "compare_full_cpu_s": c_cmp,
            "diagnose_full_over_df": t_diag / max(t_df, 1e-12),
            "diagnose_full_s_per_min": t_diag * 60.0 / duration, "compare_full_s": t_cmp,
            "diagnose_full_verdict_ok": float(_effects(d) == {"resonance", None})}


def run(quick: bool = False) -> dict[str, float]:
    """Diagnosis times (s) and their describing-function baselines."""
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
        t_diag, c_diag, d = _timed(lambda: _diagnose(nl, base), repeats)
        t_df, c_df, _ = _timed(lambda: _df_only(nl), repeats)
        t_lin, _ = _best(lambda: _diagnose(lin, base), repeats)
        t_pair, dp = _best(lambda: _diagnose(pair, base), repeats)
        out = {"diagnose_s": t_diag, "diagnose_df_only_s": t_df,
               "diagnose_cpu_s": c_diag, "diagnose_df_only_cpu_s": c_df,
               "diagnose_over_df": t_diag / max(t_df, 1e-12),
               "diagnose_s_per_min": t_diag,  # a 60 s recording
               "diagnose_candidates": float(len(d.candidates)),
               "diagnose_linear_case_s": t_lin, "diagnose_pair_case_s": t_pair,
               "diagnose_pair_ok": float(_effects(dp) == {"delay", "resonance"}),
               "diagnose_verdict_ok": float(d.verdict is not None
                                            and d.verdict.candidate.effect == "backlash"),
               "diagnose_samples": float(60 * RATE_HZ), "diagnose_dofs": float(len(DOFS))}
        out.update(_car_figures(Path(tmp), repeats))
        # the complete model is slow to simulate: one repeat even in a full run
        out.update(_full_figures(Path(tmp), 1))
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=2))
