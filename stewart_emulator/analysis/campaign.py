"""A campaign: the same check recorded again and again, analysed and diagnosed per recording,
and the trend of each fitted parameter against the reference.

Per recording (pure; the CLI loads the bags and schedules the work on its workers):
:func:`analyse_recording` runs what ``analyse`` and ``diagnose`` run -- :func:`~stewart_emulator.
analysis.report.run_analysis` (the describing function, the delay fit with fb held at the
model's, the first-order-plus-delay fit) and :func:`~stewart_emulator.analysis.diagnosis.
diagnose` -- and keeps a :class:`RecordingResult`: every fitted parameter with its 95 %
interval, the verdict and its statement.  A recording that cannot be analysed is a result with
its error (:func:`failed`), never a lost campaign.

Across recordings, :func:`trends`: recordings in date order (the bag's start time); the
**reference** of each parameter is the pooled estimate of the first ``k_reference`` analysed
recordings: their inverse-variance weighted mean, with a standard error widened by the Birge
ratio when they scatter more than their own intervals say (``se = max(1, sqrt(chi2 /
(k - 1))) / sqrt(sum w)``), and its 95 % interval ``mean +- 1.96 se``.  A recording **leaves**
the reference when its own 95 % interval and the reference's do not overlap; the first one that
does is flagged with what the diagnosis named there.  The diagnosis is followed too: the first
recording whose verdict names each effect.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

#: The parameters of the table and of the trends: key -> (what it is, unit shown, scale).
PARAMS = {
    "delay_tau_s": ("delay of Eq. 9 (fb held at the model's, or fitted with it)", "ms", 1e3),
    "delay_fb_hz": ("break frequency of Eq. 9 when fitted (no fb in the model)", "Hz", 1.0),
    "first_order_t_b_s": ("time constant of the first order + delay fit", "ms", 1e3),
    "first_order_tau_s": ("delay of the first order + delay fit", "ms", 1e3),
}
#: Two-sided 95 % normal quantile (the reference interval).
Z95 = 1.959963984540054
#: Version of the per-recording result (part of the cache key: a change recomputes).
RESULT_VERSION = 2
#: Where an imported recording came from (``bag import``'s record in the bag's metadata,
#: :func:`stewart_emulator.io.recordings.provenance`): table column -> what it holds ('' for
#: a bag that was recorded, not imported).
PROVENANCE_COLUMNS = {
    "source_file": "the log the bag was imported from (absolute path at the import)",
    "source_sha256": "SHA-256 of that log's bytes",
    "source_ends_early": "what the import said when the log ended early ('' if whole)",
    "import_map": "the column map it was imported with (path)",
    "import_map_sha256": "SHA-256 of the map's text (kept whole in the bag's metadata)",
    "import_start_from": "where the recording's date came from (--start, the map, a header "
                         "line, the file name)",
    "import_tool": "the tool and version that imported it",
}


@dataclass(frozen=True)
class Estimate:
    """A fitted value and its 95 % interval (SI units)."""

    value: float
    lo: float
    hi: float

    @property
    def se(self) -> float:
        """Standard error from the interval's half-width (normal)."""
        return (self.hi - self.lo) / (2.0 * Z95)

    @property
    def finite(self) -> bool:
        return all(math.isfinite(x) for x in (self.value, self.lo, self.hi)) and \
            self.hi >= self.lo


@dataclass(frozen=True)
class CampaignOptions:
    """What the per-recording work depends on besides the bag and the model (the cache key)."""

    dof: str | None = None
    input_topic: str | None = None
    output_topic: str | None = None
    period_s: float | None = None
    sensor: str = "average"

    def key(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class RecordingResult:
    """One recording of the campaign.

    Attributes
    ----------
    recording : the bag as given (path).
    name : its name (the directory or file name).
    content_hash : hash of the bag's bytes ('' when they could not be read).
    start_ns : the bag's start time (ns since the epoch), None when unknown.
    status : ``ok`` or ``error``.
    error : the error in one line (``status == "error"``).
    dof : the DOF analysed.
    estimates : parameter (:data:`PARAMS`) -> :class:`Estimate`.
    verdict : ``"refit delay"``, ``"add resonance"``, ``"refit delay, then add resonance"``;
        ``""`` for a null verdict.
    effects : the effects the verdict names (the verdict's, then the next one's).
    verdict_params : effect parameters of the verdict (and the next one), with ``ci95``.
    statement : the diagnosis in plain words.
    baseline_error, baseline_reduced_chi2 : the model against the recording.
    explained : the model explains the recording within its uncertainty.
    n_periods, noise_ratio : of the describing function.
    provenance : where an imported bag came from (:data:`PROVENANCE_COLUMNS` -> text); read
        from the bag beside its date, empty for a recorded one.
    limited_ticks, limited_of, limited_reasons : the emulator's motion limits over the
        recording's signal, from its counters in the bag's ``/diagnostics``
        (``io/limiting.py``): the ticks its limiter held the motion back on, of how many, and
        per reason; None, None, {} for a bag without them (an imported log).  On a limited
        recording the fits and the diagnosis describe the clipping too.
    """

    recording: str
    name: str
    content_hash: str = ""
    start_ns: int | None = None
    status: str = "ok"
    error: str = ""
    dof: str = ""
    estimates: dict = field(default_factory=dict)
    verdict: str = ""
    effects: tuple[str, ...] = ()
    verdict_params: dict = field(default_factory=dict)
    statement: str = ""
    baseline_error: float = math.nan
    baseline_reduced_chi2: float = math.nan
    explained: bool = False
    n_periods: int = 0
    noise_ratio: float = math.nan
    provenance: dict = field(default_factory=dict)
    limited_ticks: int | None = None
    limited_of: int | None = None
    limited_reasons: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def limited(self) -> bool:
        """The emulator's limits held this recording's motion back on some tick."""
        return bool(self.limited_ticks)

    def limited_text(self) -> str:
        """``318 of 500 ticks (63.6 %: acc 16, rejoin 274)``; '' when not limited."""
        if not self.limited:
            return ""
        of = (f" of {self.limited_of} ticks ({100 * self.limited_ticks / self.limited_of:.1f} %"
              if self.limited_of else " ticks (")
        why = ", ".join(f"{k} {v}" for k, v in sorted(self.limited_reasons.items()))
        return f"{self.limited_ticks}{of}" + (f": {why})" if why else ")")

    def to_json(self) -> dict:
        d = asdict(self)
        d["estimates"] = {k: [e.value, e.lo, e.hi] for k, e in self.estimates.items()}
        d["effects"] = list(self.effects)
        return _json_safe(d)

    @classmethod
    def from_json(cls, d: dict) -> "RecordingResult":
        d = dict(d)
        d["estimates"] = {k: Estimate(*(_num(x) for x in v)) for k, v in
                          d.get("estimates", {}).items()}
        d["effects"] = tuple(d.get("effects", ()))
        for k in ("baseline_error", "baseline_reduced_chi2", "noise_ratio"):
            d[k] = _num(d.get(k))
        return cls(**d)

    def row(self) -> dict:
        """One flat table row: every parameter as ``p``, ``p_lo95``, ``p_hi95``."""
        r = {"recording": self.name, "path": self.recording, "start_ns": self.start_ns,
             "date_utc": date_text(self.start_ns), "status": self.status, "error": self.error,
             "dof": self.dof}
        for p in PARAMS:
            e = self.estimates.get(p)
            r[p], r[f"{p}_lo95"], r[f"{p}_hi95"] = ((e.value, e.lo, e.hi) if e is not None
                                                    else (math.nan,) * 3)
        r.update({"verdict": self.verdict, "effects": " ".join(self.effects),
                  "verdict_params": json.dumps(_json_safe(self.verdict_params),
                                               sort_keys=True) if self.verdict_params else "",
                  "baseline_error": self.baseline_error,
                  "baseline_reduced_chi2": self.baseline_reduced_chi2,
                  "explained": bool(self.explained), "n_periods": int(self.n_periods),
                  "noise_ratio": self.noise_ratio, "statement": self.statement,
                  "content_hash": self.content_hash,
                  "limited_ticks": self.limited_ticks, "limited_of": self.limited_of,
                  "limited_reasons": " ".join(f"{k}={v}" for k, v in
                                              sorted(self.limited_reasons.items()))})
        r.update({c: str(self.provenance.get(c, "")) for c in PROVENANCE_COLUMNS})
        return r


def _num(x: Any) -> float:
    return math.nan if x is None else float(x)


def _json_safe(x: Any) -> Any:
    """NaN and infinities as None (JSON has neither); tuples as lists."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, np.floating):
        return _json_safe(float(x))
    if isinstance(x, np.integer):
        return int(x)
    return x


def date_text(start_ns: int | None) -> str:
    """``YYYY-mm-ddTHH:MM:SSZ`` of a start time (ns), '' when unknown."""
    if start_ns is None:
        return ""
    from datetime import datetime, timezone

    return datetime.fromtimestamp(start_ns / 1e9, tz=timezone.utc).strftime(
        "%Y-%m-%dT%H:%M:%SZ")


# --- one recording ---------------------------------------------------------------------------


def failed(recording: str, name: str, error: BaseException | str, content_hash: str = "",
           start_ns: int | None = None) -> RecordingResult:
    """The row of a recording that could not be analysed."""
    text = error if isinstance(error, str) else _error_line(error)
    return RecordingResult(recording, name, content_hash, start_ns, "error", text)


def _error_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    msg = lines[0] if lines else ""
    return f"{type(err).__name__}: {msg}"[:300] if msg else type(err).__name__


def estimates_of(fits: dict) -> dict:
    """:data:`PARAMS` estimates from ``run_analysis``'s fits."""
    from stewart_emulator.analysis.report import delay_fit_of

    out = {}
    d = delay_fit_of(fits)
    if d is not None:
        out["delay_tau_s"] = Estimate(float(d.tau_s), *map(float, d.ci95))
        if d.fb_ci95 is not None:
            out["delay_fb_hz"] = Estimate(float(d.fb_hz), *map(float, d.fb_ci95))
    f = fits.get("first_order_delay")
    if f is not None:
        out["first_order_t_b_s"] = Estimate(float(f.t_b_s), *map(float, f.t_b_ci95))
        out["first_order_tau_s"] = Estimate(float(f.tau_s), *map(float, f.tau_ci95))
    return out


def verdict_of(diag) -> tuple[str, tuple[str, ...], dict]:
    """``(verdict text, effects named, their parameters with ci95)`` of a Diagnosis."""
    parts, effects, params = [], [], {}
    for c in (diag.verdict, diag.next):
        if c is None:
            continue
        parts.append(f"{c.candidate.action} {c.candidate.effect}")
        effects.append(c.candidate.effect)
        params[f"{c.candidate.action} {c.candidate.effect}"] = {
            "params": {k: float(v) for k, v in c.candidate.report_params(c.params).items()},
            "ci95": {k: [float(a), float(b)] for k, (a, b) in c.ci95.items()}}
    return ", then ".join(parts), tuple(effects), params


def analyse_recording(recording: str, name: str, signals: tuple, measurement, model,
                      options: CampaignOptions, content_hash: str = "",
                      start_ns: int | None = None,
                      limiting: dict | None = None) -> RecordingResult:
    """Analyse and diagnose one loaded recording, as ``analyse`` and ``diagnose`` do.

    Parameters
    ----------
    recording, name : the bag (path as given) and its name.
    signals : ``(inp, out, dof, input_domain, output_domain, meta)`` as ``analyse`` loads
        them (``cli.analyse.load_signals``).
    measurement : the :class:`~stewart_emulator.analysis.measurement.Measurement` as
        ``diagnose`` loads it (``cli.compare.load_measurement``).
    model : the :class:`~stewart_emulator.core.model.Model` the recordings are judged against.
    options : the campaign's options (period, sensor model).
    limiting : the emulator's limiting over the signal, as ``io.limiting.Limiting.to_json``
        (None: the bag holds no emulator counters).

    Raises
    ------
    StewartError
        The recording cannot be analysed (the caller turns it into a :func:`failed` row).
    """
    from stewart_emulator.analysis.diagnosis import diagnose
    from stewart_emulator.analysis.report import run_analysis

    inp, out, dof, d_in, d_out, meta = signals
    res = run_analysis(inp, out, dof, d_in, d_out, model=model, meta=meta,
                       period_s=options.period_s)
    diag = diagnose(measurement, model)
    verdict, effects, vparams = verdict_of(diag)
    return RecordingResult(
        recording, name, content_hash, start_ns, "ok", "", dof, estimates_of(res.fits),
        verdict, effects, vparams, diag.statement(), float(diag.baseline_error),
        float(diag.baseline_reduced_chi2), bool(diag.explained), int(res.df.n_periods),
        float(res.df.noise_ratio),
        **({} if limiting is None else {"limited_ticks": int(limiting["limited_ticks"]),
                                        "limited_of": int(limiting["ticks"]),
                                        "limited_reasons": dict(limiting["reasons"])}))


# --- trends ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reference:
    """The pooled estimate of a parameter over the reference recordings (module docstring)."""

    param: str
    value: float
    se: float
    lo: float
    hi: float
    n: int
    birge_ratio: float
    recordings: tuple[str, ...]


@dataclass(frozen=True)
class Departure:
    """The first recording where a parameter left its reference interval."""

    param: str
    index: int
    recording: str
    date_utc: str
    value: float
    lo: float
    hi: float
    verdict: str
    statement: str


@dataclass(frozen=True)
class EffectEvent:
    """The first recording whose diagnosis named ``effect`` (and how)."""

    effect: str
    index: int
    recording: str
    date_utc: str
    verdict: str
    statement: str


@dataclass(frozen=True)
class Trends:
    """The campaign in date order, its references, departures and diagnosis events.

    ``order`` holds the results' indices by start time (unknown dates last); ``outside[p]``
    per position in ``order``: True where the recording left the reference of ``p``, False
    inside, None where it has no estimate or is a reference recording itself.
    """

    order: tuple[int, ...]
    k_reference: int
    references: dict
    departures: dict
    outside: dict
    events: tuple[EffectEvent, ...]

    def to_json(self) -> dict:
        return _json_safe({
            "k_reference": self.k_reference,
            "reference_definition": REFERENCE_DEFINITION,
            "references": {k: asdict(v) for k, v in self.references.items()},
            "departures": {k: (asdict(v) if v is not None else None)
                           for k, v in self.departures.items()},
            "diagnosis_events": [asdict(e) for e in self.events]})


REFERENCE_DEFINITION = (
    "reference of a parameter: the inverse-variance weighted mean of the first K analysed "
    "recordings (by date), its standard error widened by the Birge ratio when they scatter "
    "more than their intervals say, and the 95 % interval mean +- 1.96 se; a recording leaves "
    "the reference when its own 95 % interval does not overlap the reference interval")


def pooled(param: str, ests: Sequence[Estimate], names: Sequence[str]) -> Reference | None:
    """Inverse-variance pooled estimate with a Birge-ratio-widened standard error."""
    pairs = [(e, n) for e, n in zip(ests, names) if e.finite and e.se > 0]
    if not pairs:
        return None
    x = np.array([e.value for e, _ in pairs])
    w = np.array([1.0 / e.se ** 2 for e, _ in pairs])
    mean = float(np.sum(w * x) / np.sum(w))
    k = len(pairs)
    birge = float(math.sqrt(np.sum(w * (x - mean) ** 2) / (k - 1))) if k > 1 else 1.0
    se = max(1.0, birge) / math.sqrt(float(np.sum(w)))
    return Reference(param, mean, se, mean - Z95 * se, mean + Z95 * se, k, birge,
                     tuple(n for _, n in pairs))


def date_order(results: Sequence[RecordingResult]) -> tuple[int, ...]:
    """Indices by start time (then name); recordings without a date last."""
    return tuple(sorted(range(len(results)), key=lambda i: (
        results[i].start_ns is None, results[i].start_ns or 0, results[i].name)))


def trends(results: Sequence[RecordingResult], k_reference: int = 3) -> Trends:
    """References, departures and diagnosis events of a campaign (module docstring)."""
    if k_reference < 1:
        from stewart_emulator.errors import ConfigError

        raise ConfigError(f"the reference needs at least one recording, got {k_reference}")
    order = date_order(results)
    ok = [i for i in order if results[i].ok]
    ref_idx = ok[:k_reference]
    refs, deps, outside = {}, {}, {}
    for p in PARAMS:
        ref = pooled(p, [results[i].estimates.get(p, Estimate(math.nan, math.nan, math.nan))
                         for i in ref_idx], [results[i].name for i in ref_idx])
        if ref is None:
            continue
        refs[p] = ref
        flags, first = [], None
        for pos, i in enumerate(order):
            e = results[i].estimates.get(p)
            if i in ref_idx or e is None or not e.finite:
                flags.append(None)
                continue
            out = bool(e.lo > ref.hi or e.hi < ref.lo)
            flags.append(out)
            if out and first is None:
                r = results[i]
                first = Departure(p, pos, r.name, date_text(r.start_ns), e.value, e.lo, e.hi,
                                  r.verdict, r.statement)
        outside[p] = flags
        deps[p] = first
    events, seen = [], set()
    for pos, i in enumerate(order):
        r = results[i]
        for eff in r.effects:
            if eff not in seen:
                seen.add(eff)
                events.append(EffectEvent(eff, pos, r.name, date_text(r.start_ns), r.verdict,
                                          r.statement))
    return Trends(order, k_reference, refs, deps, outside, tuple(events))


__all__ = ["PARAMS", "Estimate", "CampaignOptions", "RecordingResult", "analyse_recording",
           "failed", "Reference", "Departure", "EffectEvent", "Trends", "trends", "pooled",
           "date_order", "REFERENCE_DEFINITION"]
