"""The machine-stall probe (``ros/stall_probe.py``) and how a run's result reads it: a fade is
the machine's only when a CPU was taken away for 200 ms or more just before it; what else may
hold a node up without taking its CPU (pages read from disk, the machine's I/O and memory
pressure) is named beside a fade."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from stewart_emulator.ros.processes import (process_major_faults, process_preemptions,
                                            pressure_full_us)
from stewart_emulator.ros.runner import RunResult
from stewart_emulator.ros.stall_probe import StallProbes


def test_a_probe_that_cannot_run_reports_how_long(tmp_path):
    """A probe stopped for 0.3 s (SIGSTOP: as if its CPU were taken away) reports a stall of
    about that length on its CPU, stamped on the system clock."""
    probes = StallProbes(tmp_path)
    try:
        time.sleep(0.5)  # started, pinned, sleeping
        cpu = min(probes.procs)
        pid = probes.procs[cpu][0].pid
        os.kill(pid, signal.SIGSTOP)
        t_stop = time.time()
        time.sleep(0.3)
        os.kill(pid, signal.SIGCONT)
        time.sleep(0.1)
    finally:
        seen = probes.stop()
    mine = [s for s in seen if s[0] == cpu and s[2] >= 0.25]
    assert len(mine) == 1, seen
    _, end_s, late_s = mine[0]
    assert 0.25 <= late_s <= 0.3 + 0.5  # the stop, plus this machine's own delay to resume
    assert t_stop + 0.25 <= end_s <= t_stop + 0.3 + 0.5
    assert (Path(tmp_path) / f"stall_probe_cpu{cpu}.json").is_file()


def _result(trips: str, stalls: list, topics: dict | None = None,
            evidence: dict | None = None, cpu: dict | None = None) -> RunResult:
    return RunResult(Path("bag"), {}, 20.0, {"watchdog_trip_times_s": trips,
                                             "watchdog_trip_silence_ms": "285",
                                             "watchdog_trip_own_gap_ms": "2"},
                     topics=topics or {}, window_s=(100.0, 110.0), machine_stalls=stalls,
                     evidence=evidence or {}, cpu=cpu or {})


def test_a_fade_is_the_machines_only_with_a_long_stall_just_before_it():
    took = _result("105.0", [(1, 104.8, 0.31)])
    assert took.machine_stalled()
    assert "the machine took CPU 1 away for 310 ms then" in took.problems()[0]
    assert not _result("105.0", []).machine_stalled()  # no stall: the pipeline's
    assert not _result("105.0", [(1, 104.8, 0.12)]).machine_stalled()  # too short
    assert not _result("105.0", [(1, 102.0, 0.5)]).machine_stalled()  # long before it
    assert not _result("105.0,107.0", [(0, 104.9, 0.4)]).machine_stalled()  # one of two
    gap = {"/stewart/setpoint": {"fraction": 1.0, "max_gap_s": 0.05, "rate_hz": 500.0}}
    assert not _result("105.0", [(1, 104.8, 0.31)], gap).machine_stalled()  # and a gap
    assert not _result("", [(1, 104.8, 0.31)]).machine_stalled()  # nothing faded
    assert "took CPU" not in _result("105.0", []).problems()[0]


def test_a_fade_names_pages_read_from_disk_and_the_machines_io_stalls():
    """Beside a fade: the nodes that waited for pages read from disk and the machine's time
    with every task waiting on I/O or memory; nothing said of what is zero; the rule of a
    machine's stall is unchanged by it."""
    ev = {"major_faults": {"command_node": 3, "emulator_node": 0, "recorder_node": 12},
          "pressure_full_ms": {"io": 287.4, "memory": 0.0}}
    line = _result("105.0", [], evidence=ev).problems()[0]
    assert line.endswith("; over the signal command_node waited for 3 page(s) read from disk, "
                         "recorder_node waited for 12 page(s) read from disk, every task "
                         "waited on io for 287 ms"), line
    assert "emulator_node" not in line and "memory" not in line
    quiet = {"major_faults": {"command_node": 0}, "pressure_full_ms": {"io": 0.2}}
    assert "over the signal" not in _result("105.0", [], evidence=quiet).problems()[0]
    assert not _result("105.0", [], evidence=ev).machine_stalled()
    assert _result("", [], evidence=ev).problems() == []  # no fade: nothing to explain
    assert _result("105.0", [], evidence=ev).to_json()["evidence"] == ev


def test_a_fade_names_each_nodes_cpu_and_preemptions():
    """A fade's line ends with each node's CPU over the signal and how often its threads were
    switched out while runnable: late with its usual share and few preemptions, a node
    waited on something other than a CPU."""
    ev = {"major_faults": {"command_node": 0}, "preempted": {"command_node": 4,
                                                             "emulator_node": 0}}
    line = _result("105.0", [], evidence=ev, cpu={"emulator_node": 0.347,
                                                  "command_node": 0.1}).problems()[0]
    assert line.endswith("the emulator itself had not run for up to 2 ms); the nodes used "
                         "(cores) command_node 0.10 (4 preemptions), emulator_node 0.35 "
                         "(0 preemptions)"), line
    assert "over the signal" not in line  # nothing else held them up
    assert "the nodes used" not in _result("105.0", [], evidence=ev).problems()[0]  # no CPU


def test_preemptions_are_counted_over_a_processs_threads():
    """A busy process sharing one CPU with another busy one is switched out while runnable
    again and again; one that sleeps, hardly."""
    import subprocess
    import sys

    spin = "import time\nt = time.time()\nwhile time.time() - t < 1.5: pass"
    cpu = sorted(os.sched_getaffinity(0))[0]
    pinned = [subprocess.Popen([sys.executable, "-c", f"import os; os.sched_setaffinity(0, "
                                f"{{{cpu}}})\n" + spin]) for _ in range(2)]
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1.5)"])
    try:
        time.sleep(0.8)
        busy, idle = process_preemptions(pinned[0].pid), process_preemptions(sleeper.pid)
        assert busy >= 10 and idle < busy, (busy, idle)
        assert process_preemptions(pinned[0].pid) >= busy  # a count that never goes back
    finally:
        for p in (*pinned, sleeper):
            p.kill()
            p.wait()


def test_page_faults_and_pressure_are_read_as_the_kernel_counts_them():
    """``process_major_faults`` is this process's ``getrusage`` count; the pressure totals
    (where the kernel has PSI) are microseconds that never go back."""
    import resource

    mine = process_major_faults(os.getpid())
    assert mine == resource.getrusage(resource.RUSAGE_SELF).ru_majflt
    first = pressure_full_us()
    time.sleep(0.05)
    again = pressure_full_us()
    assert set(first) == set(again) <= {"io", "memory"}
    if os.path.exists("/proc/pressure/io"):
        assert set(first) == {"io", "memory"}
    assert all(again[k] >= first[k] >= 0 for k in first)
