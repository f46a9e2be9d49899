"""A probe of the machine itself: one small process per CPU, pinned to it, that sleeps 2 ms at
a time and notes every wake-up more than 50 ms late.

On a virtual machine the host can take a CPU away for hundreds of milliseconds (its other
guests); no process on that CPU runs meanwhile, whatever its priority, and a real-time
pipeline on it misses its deadlines without a fault of its own.  The probe runs at a real-time
priority above the nodes' when the system grants one (``SCHED_FIFO`` 41 against their 40), so a
late wake-up is the CPU taken from the guest (or the kernel's own work), not a node's load.
Its cost: about 500 wake-ups per second per CPU, a few microseconds each.

:class:`StallProbes` starts one per CPU and collects what they saw: ``[(cpu, end_s, late_s)]``
with ``end_s`` on the system clock (the stamps' clock).  Run alone::

    python -m stewart_emulator.ros.stall_probe CPU OUT.json
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

#: The probe's sleep (s) ...
PERIOD_S = 0.002
#: ... and how late a wake-up must be to count as the CPU taken away (s).
THRESHOLD_S = 0.050
#: Real-time priority of the probe (the nodes ask for 40: ``executors.DEFAULT_RT_PRIORITY``).
PRIORITY = 41


def probe(cpu: int, out: str) -> int:
    """Pin to ``cpu``, sleep :data:`PERIOD_S` at a time until SIGTERM or SIGINT, then write
    ``{"cpu", "scheduling", "stalls": [[end_s, late_s], ...]}`` to ``out``."""
    os.sched_setaffinity(0, {cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
        how = f"SCHED_FIFO {PRIORITY}"
    except (PermissionError, OSError):
        how = "SCHED_OTHER"
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    stalls = []
    last = time.monotonic()
    while not stop:
        time.sleep(PERIOD_S)
        now = time.monotonic()
        late = now - last - PERIOD_S
        if late > THRESHOLD_S:
            stalls.append([time.time(), late])
        last = now
    Path(out).write_text(json.dumps({"cpu": cpu, "scheduling": how, "stalls": stalls}))
    return 0


class StallProbes:
    """One :func:`probe` process per CPU this process may run on; :meth:`stop` returns what
    they saw, ``[(cpu, end_s, late_s)]`` oldest first."""

    def __init__(self, work: Path) -> None:
        self.work = Path(work)
        self.work.mkdir(parents=True, exist_ok=True)
        self.procs = {}
        for cpu in sorted(os.sched_getaffinity(0)):
            out = self.work / f"stall_probe_cpu{cpu}.json"
            self.procs[cpu] = (subprocess.Popen(
                [sys.executable, "-m", "stewart_emulator.ros.stall_probe", str(cpu), str(out)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL), out)

    def stop(self) -> list[tuple[int, float, float]]:
        seen = []
        for cpu, (proc, out) in self.procs.items():
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                continue
            try:
                doc = json.loads(out.read_text())
            except (OSError, ValueError):
                continue
            seen += [(cpu, float(end), float(late)) for end, late in doc.get("stalls", [])]
        self.procs = {}
        return sorted(seen, key=lambda s: s[1])


if __name__ == "__main__":
    raise SystemExit(probe(int(sys.argv[1]), sys.argv[2]))
