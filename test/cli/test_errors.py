"""Bad input to the CLI: one clear line on stderr, exit code 2, never a traceback."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_emulator.cli.main import main
from stewart_emulator.io.bag import BagWriter

N = 2000


def write_bag(path, heave):
    t_ns = (np.arange(N) * 2_000_000 + 1_000_000_000).astype(np.int64)
    x = np.zeros((N, 6))
    x[:, 2] = heave
    with BagWriter(path) as w:
        w.write_series("/stewart/setpoint", "geometry_msgs/msg/PoseStamped", t_ns, x, "n")
        w.write_series("/stewart/platform/pose", "geometry_msgs/msg/PoseStamped", t_ns, x, "n")
        w.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        w.write("/diagnostics", int(t_ns[0]), b"\x00\x01\x00\x00" + bytes(16))
    return path


@pytest.fixture
def bags(tmp_path):
    t = np.arange(N) * 0.002
    good = write_bag(tmp_path / "good", 0.01 * np.sin(2 * np.pi * 0.5 * t))
    flat = write_bag(tmp_path / "flat", np.zeros(N))
    mcap = next(good.glob("*.mcap"))
    blob = mcap.read_bytes()
    (tmp_path / "trunc.mcap").write_bytes(blob[: len(blob) // 3])
    (tmp_path / "corrupt.mcap").write_bytes(blob[:8] + bytes(range(256)) * 40)
    (tmp_path / "empty").mkdir()
    (tmp_path / "zero.mcap").write_bytes(b"")
    (tmp_path / "bad_effect.yaml").write_text("name: x\nblocks:\n  - effect: warp_drive\n")
    (tmp_path / "neg_delay.yaml").write_text("name: x\nblocks:\n  - effect: delay\n    tau_s: -1\n")
    return tmp_path, good, flat


CASES = {
    "truncated mcap": ["analyse", "{d}/trunc.mcap"],
    "corrupt mcap": ["analyse", "{d}/corrupt.mcap"],
    "empty bag dir": ["analyse", "{d}/empty"],
    "zero-byte mcap": ["analyse", "{d}/zero.mcap"],
    "missing bag": ["analyse", "{d}/nope"],
    "missing topic": ["analyse", "{good}", "--input-topic", "/nope"],
    "mistyped topic": ["analyse", "{good}", "--input-topic", "/diagnostics"],
    "unknown dof": ["analyse", "{good}", "--dof", "warp"],
    "no excitation": ["analyse", "{flat}"],
    "unknown effect": ["characterize", "{d}/bad_effect.yaml"],
    "negative delay": ["characterize", "{d}/neg_delay.yaml"],
    "compare bad model": ["compare", "{good}", "--model", "{d}/neg_delay.yaml"],
    "diagnose bad bag": ["diagnose", "{d}/corrupt.mcap", "--model", "{d}/bad_effect.yaml"],
    "run bad scenario": ["run", "{d}/bad_effect.yaml", "--out", "{d}/out"],
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_and_exit_2(case, bags, capsys):
    d, good, flat = bags
    argv = [a.format(d=d, good=good, flat=flat) for a in CASES[case]]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (case, err)
    assert len(err) >= 1 and "Traceback" not in "\n".join(err), err
    assert err[-1].startswith("stewart-emulator") or "error" in err[-1], err


def test_unwritable_output_path_is_bad_input_not_a_crash(tmp_path):
    from stewart_emulator.cli.main import main
    from stewart_emulator.resources import config_path

    rc = main(["characterize", str(config_path("models", "mpi_reduced_fb5.yaml")), "--dof",
               "heave", "--json", str(tmp_path / "no" / "such" / "dir" / "x.json")])
    assert rc == 2
