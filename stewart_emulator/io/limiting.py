"""Whether the emulator's motion limits held a recording's motion back while its signal ran.

The emulator node reports its safety counters on ``/diagnostics`` once a second
(``ros/emulator_node.py``): ``ticks``, ``limited_ticks`` -- the ticks whose output its
limiter held inside the platform's envelope (position, velocity, acceleration, the legs) --
and per reason ``limited_<reason>``.  Their growth over the signal's window (the first to
the last setpoint received) says on how many ticks the setpoint -> motion path was not the
model's but the limiter's: a fit there, or a diagnosis, describes the clipping too (a
turbulent flight through ``mpi_table1`` limited 6166 of 14163 ticks, and ``diagnose`` named
a resonance at 24 Hz).  A bag without the emulator's ``/diagnostics`` (an imported log, a
recorder that left it out) says nothing either way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from stewart_emulator.core.series import stamp_ns_to_s

DIAGNOSTICS_TOPIC = "/diagnostics"
#: The diagnostics' period (s): the status that counts a window's last ticks comes up to
#: this much after it.
REPORT_SLACK_S = 1.5
#: ``limited_<reason>`` keys that are no reason.
_NOT_REASONS = ("limited_ticks",)


@dataclass(frozen=True)
class Limiting:
    """The emulator's limiting over one recording's signal: ``limited_ticks`` of ``ticks``,
    per reason (``reasons``: reason -> ticks; a tick may have more than one).  Counted
    between the statuses that bracket the window (one a second): the ticks include up to a
    second of rest on each side, the limited ticks only what the limiter did."""

    bag: str
    limited_ticks: int
    ticks: int
    reasons: dict = field(default_factory=dict)

    @property
    def share(self) -> float:
        return self.limited_ticks / self.ticks if self.ticks > 0 else float("nan")

    def text(self) -> str:
        why = ", ".join(f"{k} {v}" for k, v in sorted(self.reasons.items()))
        of = f" of {self.ticks} ticks ({100 * self.share:.1f} %)" if self.ticks > 0 \
            else " ticks"
        return (f"{self.bag}: the emulator's motion limits held the motion back on "
                f"{self.limited_ticks}{of} while the signal ran"
                + (f" ({why})" if why else "") + ": there the setpoint -> motion path is the "
                "limiter's, not the model's, and what is fitted to it describes the clipping "
                "too (the emulator's /diagnostics)")

    def to_json(self) -> dict:
        return {"bag": self.bag, "limited_ticks": self.limited_ticks, "ticks": self.ticks,
                "share": self.share if self.ticks > 0 else None, "reasons": dict(self.reasons)}


def _int(value) -> int:
    try:
        return int(float(value))
    except (TypeError, ValueError):
        return 0


def emulator_status(series: dict, setpoint_topic: str = "/stewart/setpoint"):
    """The key-value series of the emulator that took ``setpoint_topic``: its status is named
    ``stewart_emulator: [ns/]emulator_node`` (``ros/node_base.py``), the namespace the
    topic's (``/sim2/stewart/setpoint``: ``sim2``); for a topic of another name, the bag's
    one emulator.  None when there is none, or several and none by that name."""
    suffix = "/stewart/setpoint"
    if setpoint_topic.endswith(suffix):
        ns = setpoint_topic[:-len(suffix)].strip("/")
        name = f"stewart_emulator: {ns + '/' if ns else ''}emulator_node"
        if name in series:
            return series[name]
    found = [n for n in series if n.rsplit("/", 1)[-1].rsplit(" ", 1)[-1] == "emulator_node"]
    return series[found[0]] if len(found) == 1 else None


def recording_limiting(bag: str | Path, setpoint_topic: str = "/stewart/setpoint"
                       ) -> Limiting | None:
    """:class:`Limiting` over the window of ``setpoint_topic`` in ``bag``; None when the bag
    holds no emulator status on ``/diagnostics`` or no setpoints."""
    from stewart_emulator.io.bag import read_raw
    from stewart_emulator.io.key_values import key_values_from_raw

    raws = read_raw(bag, [DIAGNOSTICS_TOPIC, setpoint_topic])  # the bag read once for both
    if DIAGNOSTICS_TOPIC not in raws or setpoint_topic not in raws:
        return None
    status = emulator_status(key_values_from_raw(raws[DIAGNOSTICS_TOPIC], DIAGNOSTICS_TOPIC),
                             setpoint_topic)
    stamps = raws[setpoint_topic].log_ns
    if status is None or not stamps:
        return None
    t0, t1 = stamp_ns_to_s(min(stamps)), stamp_ns_to_s(max(stamps))
    first = status.last_before(t0) or {}  # none yet: the node's counters began at zero
    last = status.last_before(t1 + REPORT_SLACK_S) or status.values[-1]
    grown = {k: _int(v) - _int(first.get(k, 0)) for k, v in last.items()}
    reasons = {k[len("limited_"):]: n for k, n in grown.items()
               if k.startswith("limited_") and k not in _NOT_REASONS and n > 0}
    return Limiting(str(bag), max(grown.get("limited_ticks", 0), 0),
                    max(grown.get("ticks", 0), 0), reasons)
