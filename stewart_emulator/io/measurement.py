"""Loading a measurement from recorded bags: which topics, which DOF, the reduced
:class:`~stewart_emulator.analysis.measurement.Measurement`.

It lives here, with the bag reading it needs (``io`` sits above ``analysis`` and below the
nodes and the CLI), so that ``analyse``, ``compare``, ``diagnose`` and any other caller load
a measurement the same way without going through a CLI module (``cli/compare.py`` and
``cli/analyse.py`` re-export these names).
"""

from __future__ import annotations

import sys
from pathlib import Path

DEFAULT_INPUT = "/stewart/setpoint"
DEFAULT_OUTPUTS = ("/stewart/imu/data", "/stewart/platform/pose")


def resolve_topics(bag, input_topic: str | None, output_topic: str | None) -> tuple[str, str]:
    """The input and output topics to use (defaults: the setpoint; the IMU when recorded,
    else the platform pose); BagFormatError naming the bag's topics when one is missing."""
    from stewart_emulator.errors import BagFormatError
    from stewart_emulator.io.bag import list_topics

    topics = list_topics(bag)
    in_topic = input_topic or DEFAULT_INPUT
    out_topic = output_topic or next((t for t in DEFAULT_OUTPUTS if t in topics), None)
    for name, t in (("input", in_topic), ("output", out_topic)):
        if t is None or t not in topics:
            raise BagFormatError(f"{bag}: no {name} topic {t or ' '.join(DEFAULT_OUTPUTS)} "
                                 f"(topics: {', '.join(sorted(topics)) or 'none'})")
    return in_topic, out_topic


def load_measurement(bags, input_topic, output_topic, dof, period_s=None, sensor="average",
                     estimator="auto"):
    """Read the bags and reduce them to a :class:`~stewart_emulator.analysis.compare.
    Measurement`; raises BagFormatError / AnalysisError / ConfigError on bad input."""
    return load_measurement_checked(bags, input_topic, output_topic, dof, period_s, sensor,
                                    estimator)[0]


def load_measurement_checked(bags, input_topic, output_topic, dof, period_s=None,
                             sensor="average", estimator="auto", strict=False,
                             on_truncation=None):
    """:func:`load_measurement` and, per bag, its :class:`~stewart_emulator.io.truncation.
    Truncation` (None for a whole bag).  Each bag's truncation is handed to
    ``on_truncation`` (with ``strict``) as soon as the bag is read, before any analysis: the
    CLI's warning line, or its refusal under ``--strict``."""
    from stewart_emulator.analysis.describing import most_excited_dof
    from stewart_emulator.analysis.measurement import make_run, measure
    from stewart_emulator.errors import ConfigError
    from stewart_emulator.io.bag import read_series

    if period_s is not None and not period_s > 0:
        raise ConfigError(f"--period-s must be positive, got {period_s}")
    runs, cuts = [], []
    for i, bag in enumerate(bags):
        in_topic, out_topic = resolve_topics(bag, input_topic, output_topic)
        got = read_series(bag, [in_topic, out_topic])
        cuts.append(got.truncation)
        if on_truncation is not None:
            on_truncation(got.truncation, strict)
        sp, out = got.series[in_topic], got.series[out_topic]
        driven = most_excited_dof(sp)
        if dof is not None and dof != driven and not _excited(sp, dof, period_s, estimator):
            print(f"note: {dof} is not driven in {bag}; analysing the driven DOF {driven} "
                  f"(its response in {dof} is a cross-axis channel)", file=sys.stderr)
            dof = driven
        dof = dof or driven
        runs.append(make_run(sp, out, dof, label=Path(bag).name or f"run{i}",
                             period_s=period_s, sensor=sensor, estimator=estimator))
    meas = measure(runs, dof)
    if meas.estimator != "lines":
        from stewart_emulator.analysis.spectral import measurement_note
        print(measurement_note(meas), file=sys.stderr)
    return meas, cuts


def _excited(setpoint, dof: str, period_s: float | None, estimator: str = "lines") -> bool:
    """Whether the setpoint carries a periodic test signal in ``dof``; unless the estimator
    is ``lines``, also whether ``dof`` moves (its second differences) at least a tenth as
    much as the most excited DOF (any input)."""
    import numpy as np

    from stewart_emulator.analysis.describing import find_excitation, most_excited_dof
    from stewart_emulator.errors import AnalysisError

    x = setpoint.column(dof)
    if not float(x.max() - x.min()) > 0.0:
        return False
    if estimator != "fir":
        try:
            find_excitation(setpoint.t_s - setpoint.t_s[0], x, period_s=period_s)
            return True
        except AnalysisError:
            if estimator == "lines":
                return False
    top = setpoint.column(most_excited_dof(setpoint))
    return float(np.std(np.diff(x, 2))) >= 0.1 * float(np.std(np.diff(top, 2)))
