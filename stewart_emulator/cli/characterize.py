"""``stewart-emulator characterize MODEL.yaml [--json OUT]``: the paper's Table 4 procedure.

Simulates the model on the describing-function test signals (a multisine in the acceleration
domain, one DOF at a time) and fits ``1 / (t_b s + 1) e^{-tau s}`` per DOF.  By default each DOF
is simulated at ``--rate`` and twice that, and ``t_b`` is extrapolated to ``dt -> 0``
(:mod:`stewart_emulator.analysis.characterize`): the table states both rates, the ``t_b`` at
each, the converged value and its correction.
"""

from __future__ import annotations

import argparse
import sys

from stewart_emulator.cli.paths import write_json
from stewart_emulator.core.dofs import DOFS, dof_index

COMMAND = "characterize"
HELP = ("simulate a model on the describing-function test signals in every DOF and fit a "
        "first order plus delay per DOF (the paper's Table 4)")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("model", help="model YAML file")
    p.add_argument("--json", metavar="OUT", help="write the results as JSON to OUT ('-': stdout)")
    p.add_argument("--dof", action="append", choices=DOFS, help="DOF to characterize "
                   "(repeatable; default: all six)")
    p.add_argument("--rate", type=float, default=1000.0, help="simulation rate in Hz; t_b is "
                   "also simulated at twice the rate and extrapolated to dt -> 0 "
                   "(default: 1000)")
    p.add_argument("--single-rate", action="store_true", help="simulate at --rate only (no "
                   "extrapolation; faster, but the sub-ms heave t_b then carries the "
                   "simulation's own first-order-hold lag)")
    p.add_argument("--periods", type=int, default=3, help="whole periods of the 10 s "
                   "multisine (default: 3)")
    p.add_argument("--report", metavar="DIR", help="write an HTML report (Bode plot, table)")


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.characterize import characterize_model
    from stewart_emulator.core.model import Model
    from stewart_emulator.errors import ConfigError

    model = Model.load(args.model)
    if not args.rate > 0 or args.periods < 1:
        raise ConfigError("--rate must be positive and --periods at least 1")
    dofs = tuple(args.dof) if args.dof else DOFS
    for d in dofs:
        dof_index(d)
    from stewart_emulator.cli.progress import Progress

    rates = (args.rate,) if args.single_rate else (args.rate, 2.0 * args.rate)
    prog = Progress("characterize", total=len(dofs) * len(rates))
    res = characterize_model(model, dofs=dofs, rate_hz=args.rate, n_periods=args.periods,
                             rates_hz=rates, progress=lambda note: prog.step(note=note))
    prog.finish(f"{len(dofs)} DOF x {len(rates)} rate(s)")
    doc = res.to_json()
    _print_table(doc)
    write_json(doc, args.json)
    if args.report:
        _report(res, args.report)
    return 0


def _print_table(doc: dict) -> None:
    w = sys.stderr
    print(f"model {doc['model']}: first order + delay per DOF ({doc['signal']})", file=w)
    rates = doc.get("rates_hz")
    if rates:
        print(f"t_b at {' and '.join(f'{r:g}' for r in rates)} Hz, extrapolated to dt -> 0 "
              "(Richardson on t_b^2); tau at the finer rate", file=w)
        head = "".join(f"{'t_b@' + format(r, 'g'):>11}" for r in rates)
        print(f"{'dof':>6}{head} {'t_b (ms)':>9} {'95% CI':>18} {'corr.':>7} {'conv.':>5} "
              f"{'tau (ms)':>9} {'95% CI':>18}", file=w)
    else:
        print(f"single rate {doc['rate_hz']:g} Hz (no extrapolation)", file=w)
        print(f"{'dof':>6} {'t_b (ms)':>9} {'95% CI':>18} {'tau (ms)':>9} {'95% CI':>18}",
              file=w)
    for d, r in doc["dofs"].items():
        tb, tau = r["t_b_ci95"], r["tau_ci95"]
        by = "".join(f"{1e3 * v:11.3f}" for v in r.get("t_b_by_rate_s", {}).values())
        conv = (f" {r['t_b_correction_pct']:+6.1f}% {'yes' if r['converged'] else 'no':>5}"
                if "converged" in r else "")
        print(f"{d:>6}{by} {1e3 * r['t_b_s']:9.3f} [{1e3 * tb[0]:7.3f}, {1e3 * tb[1]:7.3f}]"
              f"{conv} {1e3 * r['tau_s']:9.2f} [{1e3 * tau[0]:7.2f}, {1e3 * tau[1]:7.2f}]",
              file=w)


def _report(res, out_dir: str) -> None:
    from stewart_emulator.analysis.report import html_table, write_html

    rows = [{"dof": d, "t_b (ms)": 1e3 * c.fit.t_b_s, "tau (ms)": 1e3 * c.fit.tau_s,
             "t_b 95% (ms)": [1e3 * x for x in c.fit.t_b_ci95],
             "tau 95% (ms)": [1e3 * x for x in c.fit.tau_ci95],
             "rms gain (dB)": c.fit.rms_gain_db, "rms phase (deg)": c.fit.rms_phase_deg}
            for d, c in res.dofs.items()]
    path = write_html(out_dir, f"characterize {res.model_name}",
                      {"bode_all_dofs": res.plot_bode()},
                      [html_table(rows, "first order + delay per DOF (paper Table 4)")],
                      [res.signal])
    print(f"report {path}", file=sys.stderr)
