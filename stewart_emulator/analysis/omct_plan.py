"""The OMCT's drive: which recordings drive which tests, at which amplitudes, and what that
leaves of the departures from ICAO 9625 (``docs/cueing.md``).

Two drives.  *Grouped* (the default, :func:`~stewart_emulator.analysis.omct.plan_omct`): two
recordings, each group's three drives at once at the same frequency.  *One at a time*
(:func:`plan_one_at_a_time`, ``omct --one-at-a-time``): one recording per test (``test<N>``),
one DOF at one frequency at a time, nothing else moving -- as ICAO 9625 drives its tests --
at the amplitudes of the user's file (:func:`load_amplitudes`, ``--amplitudes FILE``) where it
gives them, else the project's per-chain amplitudes (the largest the chain allows), labelled so.
ICAO 9625's own table values are not available to this project (no copy here, none found in
the reference material searched): none ship, none are made up.

:class:`Drive` says which drive ran (the report's header, the terminal, the JSON's
``drive``) and lists the departures that remain for it (:meth:`Drive.departures`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from stewart_emulator.analysis.omct import (
    BOUND_OMEGA_SLACK, FULL_TIMING, ICAO_DEPARTURES, OMCT_OMEGA_RAD_S, TESTS, CueingChain,
    OmctPlan, OmctTest, OmctTiming, group_of, per_test_entries, plan_omct)
from stewart_emulator.core.dofs import dof_index
from stewart_emulator.core.safety import MPI_AXIS_LIMITS
from stewart_emulator.errors import ConfigError

#: The units an amplitude file may state, and the factor (times ``omega ** -power``) to the
#: plan's amplitude: a rotation drive's vehicle attitude in rad, a translation drive's
#: vehicle specific force in m/s^2.  A rate amplitude is the attitude's times omega, an
#: angular acceleration's times omega^2.
ROTATION_UNITS: dict[str, tuple[float, int]] = {
    "rad": (1.0, 0), "deg": (math.pi / 180, 0),
    "rad/s": (1.0, 1), "deg/s": (math.pi / 180, 1),
    "rad/s^2": (1.0, 2), "deg/s^2": (math.pi / 180, 2)}
#: ``g`` is the unit, standard gravity 9.80665 m/s^2 (not the model's gravity constant).
STANDARD_GRAVITY_M_S2 = 9.80665
TRANSLATION_UNITS: dict[str, tuple[float, int]] = {"m/s^2": (1.0, 0),
                                                   "g": (STANDARD_GRAVITY_M_S2, 0)}
#: The keys of a test's entry in an amplitude file.
AMPLITUDE_KEYS = ("unit", "amplitude", "omega_rad_s")
#: Short names of the departures (the terminal's list; the docs' bold titles), in the order
#: of :data:`~stewart_emulator.analysis.omct.ICAO_DEPARTURES`.
DEPARTURE_TITLES = ("Amplitudes", "Drives at once", "Tolerance",
                    "Tests 7 and 8 equal tests 1 and 2", "Sensor included")
#: Recordings of the one-at-a-time drive running at once on the pipeline, each on its own
#: pipeline and namespace (two, as the grouped drive's two groups; ``--sequential``: one).
PIPELINES_AT_ONCE = 2


def _units(test: OmctTest) -> dict[str, tuple[float, int]]:
    return ROTATION_UNITS if dof_index(test.drive) >= 3 else TRANSLATION_UNITS


def _norm_unit(u: str) -> str:
    return u.strip().replace("²", "^2").replace("m/s2", "m/s^2").replace("/s2", "/s^2")


def load_amplitudes(path) -> dict:
    """A user's amplitude file (format in ``docs/cueing.md``) as ``{"name", "source",
    "path", "tests": {test name: {"unit", "amplitude": array, "omega_rad_s": array or
    None}}}``; test names or numbers as ``--tests`` takes them; raises ConfigError (one
    line) on anything it cannot plan by."""
    p, data, entries = per_test_entries(path, "amplitudes")
    out: dict = {}
    for t, name, spec in entries:
        where = f"{p}: test {name!r}"
        if not isinstance(spec, Mapping) or "amplitude" not in spec or "unit" not in spec:
            raise ConfigError(f"{where} needs 'unit' and 'amplitude'")
        unknown = sorted(set(map(str, spec)) - set(AMPLITUDE_KEYS))
        if unknown:
            raise ConfigError(f"{where}: unknown key {unknown[0]!r}; known: "
                              + ", ".join(AMPLITUDE_KEYS))
        unit = _norm_unit(str(spec["unit"]))
        if unit not in _units(t):
            raise ConfigError(f"{where}: unit {spec['unit']!r} is not one of "
                              + ", ".join(_units(t)) + f" (its drive, {t.drive}, is a "
                              + ("rotation" if dof_index(t.drive) >= 3 else "translation")
                              + ")")
        try:
            amp = np.atleast_1d(np.asarray(spec["amplitude"], float))
            w = (None if spec.get("omega_rad_s") is None
                 else np.atleast_1d(np.asarray(spec["omega_rad_s"], float)))
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: amplitude and omega_rad_s must be numbers") from None
        if amp.ndim != 1 or amp.size < 1 or not np.all(np.isfinite(amp)) or np.any(amp <= 0):
            raise ConfigError(f"{where}: every amplitude must be a positive number")
        if w is not None:
            if (w.ndim != 1 or not np.all(np.isfinite(w)) or not np.all(w > 0)
                    or np.any(np.diff(w) <= 0)):
                raise ConfigError(f"{where}: omega_rad_s must be a list of increasing "
                                  "positive frequencies")
            if amp.size not in (1, w.size):
                raise ConfigError(f"{where}: {amp.size} amplitudes for {w.size} frequencies "
                                  "(give one per frequency, or a single value)")
        elif amp.size not in (1, len(OMCT_OMEGA_RAD_S)):
            raise ConfigError(f"{where}: {amp.size} amplitudes without omega_rad_s (give one "
                              f"per OMCT frequency, {len(OMCT_OMEGA_RAD_S)}, or a single "
                              "value, or omega_rad_s)")
        out[t.name] = {"unit": unit, "amplitude": amp, "omega_rad_s": w}
    return {"name": str(data.get("name", p.stem)), "source": str(data.get("source", "")),
            "path": str(p), "tests": out}


def file_amplitude(spec: Mapping, test: OmctTest, omega: float, where: str = "") -> float:
    """The plan's amplitude (rad of attitude, m/s^2 of specific force) of ``test`` at
    ``omega`` from its entry of :func:`load_amplitudes`; ConfigError when it gives none."""
    amp, w = spec["amplitude"], spec["omega_rad_s"]
    if w is None:
        w = np.asarray(OMCT_OMEGA_RAD_S) if amp.size > 1 else None
    if w is None:
        a = float(amp[0])
    else:
        k = int(np.argmin(np.abs(np.log(w / omega))))
        if abs(math.log(w[k] / omega)) > math.log(BOUND_OMEGA_SLACK):
            raise ConfigError(f"{where}test {test.name!r} has no amplitude at {omega:.3g} "
                              "rad/s (its omega_rad_s: "
                              + ", ".join(f"{x:.3g}" for x in w) + ")")
        a = float(amp[k] if amp.size > 1 else amp[0])
    scale, power = _units(test)[spec["unit"]]
    return a * scale / omega**power


def table1_share(chain: CueingChain, test: OmctTest, omega: float, amplitude: float) -> float:
    """The largest share of Table 1 (range, speed, acceleration, any DOF) the emulated
    platform's predicted motion takes driven by ``test`` at ``omega`` with ``amplitude``
    (linear: above 1 the chain limits and the prediction no longer holds)."""
    lim = MPI_AXIS_LIMITS
    rng = np.minimum(-np.asarray(lim.pos_lo), np.asarray(lim.pos_hi))
    vel, acc = np.asarray(lim.vel_max), np.asarray(lim.acc_max)
    j = dof_index(test.drive)
    col = np.abs(chain.platform_response(np.array([omega / (2 * np.pi)]))[0][:, j])
    pos = amplitude / omega**2 if j < 3 else amplitude  # vehicle position / attitude
    return float(max(np.max(pos * col / rng), np.max(pos * omega * col / vel),
                     np.max(pos * omega**2 * col / acc)))


@dataclass(frozen=True)
class Drive:
    """How the tests were driven: ``mode`` "grouped" or "one at a time"; per test the
    amplitudes' source ("file" or "project default"); the file's name, source and path."""

    mode: str = "grouped"
    sources: dict = field(default_factory=dict)
    file: dict | None = None

    @property
    def one_at_a_time(self) -> bool:
        return self.mode == "one at a time"

    def from_file(self) -> list[str]:
        return [t for t, s in self.sources.items() if s == "file"]

    def by_default(self) -> list[str]:
        return [t for t, s in self.sources.items() if s != "file"]

    def amplitude_source(self) -> str:
        """Where the amplitudes came from, in one phrase."""
        f, d = self.from_file(), self.by_default()
        parts = []
        if f:
            parts.append(f"the user's amplitude file {self.file['name']!r} "
                         f"({self.file['path']}; its stated source: "
                         f"{self.file['source'] or 'none given'}) for "
                         + ("every test" if not d else "tests " + ", ".join(f)))
        if d or not self.sources:
            parts.append("the project's per-chain amplitudes (the largest the chain allows; "
                         "not ICAO 9625's tables, not available here) for "
                         + ("every test" if not f else "tests " + ", ".join(d)))
        return "; ".join(parts)

    def describe(self) -> str:
        """The drive in one line (the report's header, the terminal, the JSON)."""
        if self.one_at_a_time:
            how = (f"one test at a time: one recording per test ({len(self.sources)}), one "
                   "DOF at one frequency, nothing else moving")
        else:
            how = ("grouped: two recordings, each group's drives at once at the same "
                   "frequency (pitch, roll, yaw; surge, sway, heave)")
        return f"drive: {how}; amplitudes: {self.amplitude_source()}"

    def departure_items(self) -> list[tuple[str, str]]:
        """``(title, text)`` of each departure from ICAO 9625 that remains for this drive."""
        items = list(zip(DEPARTURE_TITLES, ICAO_DEPARTURES))
        if not self.one_at_a_time:
            return items
        out = []
        for title, text in items:
            if title == "Drives at once":
                continue  # each test alone: this departure is gone
            if title == "Amplitudes":
                f, d = self.from_file(), self.by_default()
                text = ""
                if d:
                    text = ("Amplitudes of " + ("every test" if not f else "tests "
                                                + ", ".join(d))
                            + " are chosen per chain (the largest it allows: the platform "
                            "within 15 % of Table 1, the tilt within half its limits, at most "
                            "0.1 rad, 0.5 rad/s, 2 m/s²), not taken from ICAO 9625's tables "
                            "(not available here; --amplitudes FILE gives them): a linear "
                            "chain's gain and phase do not depend on them, a limited one's "
                            "would.")
                if f:
                    text += ((" " if text else "") + "Amplitudes of "
                             + ("every test" if not d else "tests " + ", ".join(f))
                             + f" are the user's file's ({self.file['name']!r}, its stated "
                             f"source: {self.file['source'] or 'none given'}): this project "
                             "holds no copy of ICAO 9625's tables to check them against.")
            out.append((title, text))
        return out

    def departures(self) -> list[str]:
        return [text for _, text in self.departure_items()]

    def to_dict(self) -> dict:
        return {"mode": self.mode, "one_at_a_time": self.one_at_a_time,
                "description": self.describe(),
                "amplitude_sources": dict(self.sources),
                "amplitude_file": None if self.file is None else {
                    k: self.file[k] for k in ("name", "source", "path")},
                "departures": [{"title": t, "text": x} for t, x in self.departure_items()]}

    @staticmethod
    def from_dict(d: Mapping | None) -> "Drive":
        if not d:
            return Drive()
        return Drive(str(d.get("mode", "grouped")), dict(d.get("amplitude_sources") or {}),
                     d.get("amplitude_file"))


def grouped_drive(tests: Sequence[OmctTest] | None = None) -> Drive:
    return Drive("grouped", {t.name: "project default" for t in (tests or TESTS)})


def plan_one_at_a_time(chain: CueingChain, omegas: Sequence[float] = OMCT_OMEGA_RAD_S,
                       timing: OmctTiming = FULL_TIMING, amplitudes: Mapping | None = None,
                       tests: Sequence[OmctTest] | None = None) -> tuple[OmctPlan, Drive]:
    """One recording per test (``test<N>``: its drive alone, each frequency one after the
    other), at the file's amplitudes (:func:`load_amplitudes`) where it gives them, else
    :func:`plan_omct`'s; ``tests``: only those (default: all ten)."""
    chosen = list(tests) if tests else list(TESTS)
    default = plan_omct(chain, omegas, timing)
    given = (amplitudes or {}).get("tests", {})
    where = f"{amplitudes['path']}: " if amplitudes else ""
    amps: dict = {}
    sources: dict = {}
    for t in sorted(chosen, key=lambda x: x.number):
        if t.name in given:
            row = [file_amplitude(given[t.name], t, w, where) for w in default.omegas]
            sources[t.name] = "file"
        else:
            row = list(default.amplitudes[group_of(t)][t.drive])
            sources[t.name] = "project default"
        amps[f"test{t.number}"] = {t.drive: row}
    drive = Drive("one at a time", sources, None if amplitudes is None else {
        k: amplitudes[k] for k in ("name", "source", "path")})
    return OmctPlan(default.omegas, amps, timing), drive


def over_table1(chain: CueingChain, plan: OmctPlan) -> list[tuple[str, float, float]]:
    """``(test, omega, share)`` of every planned line whose predicted platform motion goes
    beyond Table 1 (the chain limits there; the closed-form prediction no longer holds)."""
    out = []
    for g in plan.groups:
        for t in plan.tests_of(g):
            for w, a in zip(plan.omegas, plan.amplitudes[g][t.drive]):
                share = table1_share(chain, t, w, a)
                if share > 1.0:
                    out.append((t.name, w, share))
    return out


def batches(plan: OmctPlan, sequential: bool) -> list[list[str]]:
    """The recordings run at once on the pipeline: :data:`PIPELINES_AT_ONCE` at a time
    (each on its own pipeline) for the one-at-a-time drive, both groups at once for the
    grouped one; one after the other with ``sequential``."""
    groups = list(plan.groups)
    if sequential:
        return [[g] for g in groups]
    if not plan.one_at_a_time:
        return [groups]
    n = PIPELINES_AT_ONCE
    return [groups[k:k + n] for k in range(0, len(groups), n)]


def run_length_s(plan: OmctPlan, sequential: bool) -> float:
    """The planned motion's length in real time (the batches one after the other), lead
    and tail not included."""
    return sum(max(plan.duration_s(g) for g in b) for b in batches(plan, sequential))
