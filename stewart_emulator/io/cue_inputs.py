"""What the cue-fidelity figures (``analysis/cues.py``) need from a recording: the
vehicle's and the cabin's IMU streams, the platform's pose, the setpoints, the flight's own
data, the nodes' clipping counters at the window's ends, the washout preset, the window.

The window: the one given; else the flight's (the stamps of ``vehicle/flight``, which
``flight_node`` publishes only while it flies); else where the vehicle and the cabin
streams overlap.  Counters: the newest ``/diagnostics`` status of the emulator and of the
cueing node at or before the window's start and end (+ 1.5 s: they report once a second).
"""

from __future__ import annotations

from pathlib import Path

from stewart_emulator.errors import BagFormatError, ConfigError
from stewart_emulator.io.bag import list_topics, read_topics
from stewart_emulator.io.key_values import read_flight_data, read_key_values
from stewart_emulator.io.limiting import DIAGNOSTICS_TOPIC, REPORT_SLACK_S

VEHICLE_TOPIC = "/vehicle/imu"
CABIN_TOPIC = "/stewart/imu/data"
POSE_TOPIC = "/stewart/platform/pose"
SETPOINT_TOPIC = "/stewart/setpoint"
FLIGHT_TOPIC = "/vehicle/flight"


def _node_status(series: dict, node: str):
    """The key-value series of a node's status (``stewart_emulator: [ns/]node``)."""
    names = [n for n in series if n.split("/")[-1] == node or n.endswith(f": {node}")]
    return series[names[0]] if names else None


def load_cue_inputs(bag: str | Path, *, vehicle_topic: str = VEHICLE_TOPIC,
                    cabin_topic: str = CABIN_TOPIC, window: tuple[float, float] | None = None,
                    preset: str | None = None) -> dict:
    """Keyword arguments of :func:`~stewart_emulator.analysis.cues.cue_fidelity` (the
    vehicle and cabin series first) read from ``bag``; BagFormatError naming what is
    missing.  ``preset``: a washout preset (path or shipped name) for the tilt; by default
    the one the cueing node reported (by name, when it is shipped)."""
    from stewart_emulator.core.cueing import load_washout

    topics = list_topics(bag)
    for need in (vehicle_topic, cabin_topic):
        if need not in topics:
            raise BagFormatError(f"bag {bag} has no {need}: the cue figures need the vehicle's "
                                 f"({vehicle_topic}) and the cabin's ({cabin_topic}) IMU "
                                 f"streams (topics: {', '.join(sorted(topics))})")
    wanted = [vehicle_topic, cabin_topic] + [t for t in (POSE_TOPIC, SETPOINT_TOPIC)
                                             if t in topics]
    series = read_topics(bag, wanted)
    vehicle, cabin = series[vehicle_topic], series[cabin_topic]
    flight = read_flight_data(bag, FLIGHT_TOPIC) if FLIGHT_TOPIC in topics else None
    if window is None:
        if flight is not None and len(flight) > 1:
            window = (float(flight.t_s[0]), float(flight.t_s[-1]))
            source = "the flight (vehicle/flight)"
        else:
            window = (max(vehicle.t_s[0], cabin.t_s[0]), min(vehicle.t_s[-1], cabin.t_s[-1]))
            source = "where the vehicle and cabin streams overlap"
    else:
        source = "given"
    diag = read_key_values(bag, DIAGNOSTICS_TOPIC) if DIAGNOSTICS_TOPIC in topics else {}
    start, end, preset_name = {}, {}, None
    for node, key in (("emulator_node", "emulator"), ("cueing_node", "cueing")):
        st = _node_status(diag, node)
        if st is None:
            continue
        start[key] = st.last_before(window[0]) or {}
        end[key] = st.last_before(window[1] + REPORT_SLACK_S) or {}
        if key == "cueing":
            preset_name = (end[key] or st.values[-1]).get("preset")
    washout, preset_used = None, None
    for cand in ([preset] if preset else []) + ([preset_name] if preset_name else []):
        try:
            washout, preset_used = load_washout(cand), cand
            break
        except ConfigError:
            if cand == preset:
                raise
    meta = {"bag": str(bag), "window_source": source, "vehicle_topic": vehicle_topic,
            "cabin_topic": cabin_topic, "preset": preset_used,
            "preset_reported": preset_name}
    return {"vehicle": vehicle, "cabin": cabin, "window": window,
            "pose": series.get(POSE_TOPIC), "setpoint": series.get(SETPOINT_TOPIC),
            "washout": washout, "counters_start": start, "counters_end": end,
            "flight": flight, "meta": meta}
