"""``stewart-emulator figures --out DIR [--model MODEL.yaml]``: plots like the paper's Figs. 3-4.

The model (default: the full Section III model, ``config/models/mpi_full.yaml``) is simulated
on a yaw frequency sweep and on a horizontal circle; each figure shows commanded and simulated
motion in the driven and the undriven axes (translations in mm, rotations in deg, each axis
scaled to its own data, as in the paper).  Compute and plot are separate:
:func:`motion_response` returns a :class:`MotionResponse`, whose :meth:`~MotionResponse.plot`
draws.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stewart_emulator.core.dofs import DOFS, is_rotation

COMMAND = "figures"
HELP = ("simulate a model on a yaw sweep and a horizontal circle and plot commanded vs "
        "simulated motion in every axis (the paper's Figs. 3-4)")
DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "config" / "models" / "mpi_full.yaml"


@dataclass(frozen=True)
class MotionResponse:
    """Commanded and simulated poses of one run.

    Attributes
    ----------
    name : short name, used for the file name.
    title : what was commanded.
    t_s : (n,) time (s).
    commanded, simulated : (n, 6) poses relative to neutral (m, rad).
    """

    name: str
    title: str
    t_s: np.ndarray
    commanded: np.ndarray
    simulated: np.ndarray

    def plot(self):
        """A matplotlib Figure: one panel per DOF, commanded and simulated."""
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib import pyplot as plt

        fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
        for j, dof in enumerate(DOFS):
            ax = axes[j % 3, j // 3]
            scale, unit = (np.degrees(1.0), "deg") if is_rotation(dof) else (1e3, "mm")
            ax.plot(self.t_s, scale * self.commanded[:, j], "k--", lw=1.0, label="commanded")
            ax.plot(self.t_s, scale * self.simulated[:, j], "C0", lw=1.0, label="simulated")
            span = scale * np.ptp(self.simulated[:, j])
            ax.set_ylabel(f"{dof} ({unit})")
            ax.set_title(f"{dof}: span {span:.3g} {unit}", fontsize=9)
            ax.grid(True, alpha=0.3)
        axes[0, 0].legend(loc="upper right", fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        fig.suptitle(self.title, wrap=True)
        fig.tight_layout()
        return fig


def figure_signals(sweep_s: float):
    """The two test motions: ``[(name, title, Signal), ...]``."""
    from stewart_emulator.core import signals

    sweep = signals.ExpSweep("yaw", f0_hz=0.1, f1_hz=5.0, sweep_s=sweep_s, accel_amp=1.0,
                             pos_amp_max=0.1, fade_s=2.0)
    circle = signals.Circle(radius_m=0.1, period_s=8.0, n_turns=2, fade_s=2.0)
    for sig in (sweep, circle):
        signals.check_performable(sig)
    return [("yaw_sweep", f"frequency sweep in yaw ({sweep.describe()})", sweep),
            ("circle", f"horizontal circle ({circle.describe()})", circle)]


def motion_response(model, name: str, title: str, sig, rate_hz: float) -> MotionResponse:
    """Simulate ``model`` on signal ``sig`` sampled at ``rate_hz`` (Hz)."""
    t = np.arange(0.0, sig.duration_s, 1.0 / rate_hz)
    u = sig.sample(t)
    vel, acc = sig.sample_rates(t)
    y = model.simulate(t, u, vel, acc)[0]
    return MotionResponse(name, f"{model.name}: {title}", t, u, y)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", required=True, help="directory for the PNG files")
    p.add_argument("--model", default=str(DEFAULT_MODEL),
                   help="model YAML (default: the full Section III model)")
    p.add_argument("--rate", type=float, default=500.0, help="simulation rate in Hz "
                   "(default: 500)")
    p.add_argument("--sweep-s", type=float, default=30.0, help="length of the yaw sweep in s "
                   "(default: 30)")


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.page import png_bytes
    from stewart_emulator.core.model import Model
    from stewart_emulator.errors import ConfigError

    if not args.rate > 0 or not args.sweep_s > 0:
        raise ConfigError("--rate and --sweep-s must be positive")
    model = Model.load(args.model)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create output directory {out}: {exc.strerror}") from None
    from matplotlib import pyplot as plt

    from stewart_emulator.cli.progress import Progress

    runs = figure_signals(args.sweep_s)
    prog = Progress("figures", total=len(runs))
    for name, title, sig in runs:
        fig = motion_response(model, name, title, sig, args.rate).plot()
        path = out / f"{name}.png"
        path.write_bytes(png_bytes(fig, 110))
        plt.close(fig)
        prog.step(note=f"wrote {path}")
    prog.finish(f"{len(runs)} figures in {out}")
    return 0
