#!/usr/bin/env python3
"""Score the diagnosis on a directory of cases (the judge's logic of shared/blind-cases/score.py),
and check that the truth is accepted.

    python test/physics_cases/score_cases.py CLI CASES RES [c1 c2 ...] [--out REPORT.md]
                                             [--no-accept] [--no-diagnose]

CLI is the command (e.g. ``.venv/bin/stewart-emulator``, or a quoted ``"python -m ..."``).
Per case: the rounds of diagnose (each on the model the previous one wrote), PASS/FAIL, and
the truth acceptance (``compare BAG --model true_model.yaml``: reduced chi2, lines outside).
Then a confusion summary (expected effect set vs what was named, per round) as Markdown.
Logs and JSON of every run are in RES (``cN.rK.log``, ``cN.rK.json``, ``cN.truth.json``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from collections import Counter, defaultdict
from pathlib import Path

import yaml


# --------------------------------------------------------------------- the judge's matching
def total_delay(model_path, dof):
    m = yaml.safe_load(Path(model_path).read_text())
    return sum(b.get('tau_s', 0.0) for b in m.get('blocks', [])
               if b.get('effect') == 'delay' and dof in b.get('dofs', [dof]))


def close(a, b, rel):
    return a is not None and b and abs(a / b - 1) <= rel


def matches(h, v, truth, written):
    """Does verdict v (with the model it wrote) account for hidden effect h?"""
    eff, p = v.get('effect'), v.get('params', {})
    e = h['effect']
    if e == 'delay':
        if eff != 'delay' or written is None:
            return False
        return abs(total_delay(written, truth['dof']) - (sum(truth['known_delays_s']) + h['tau_s'])) <= 0.002
    if e == 'lowpass' and h['order'] == 2 and eff == 'resonance':   # the same transfer function
        return close(p.get('freq_hz'), h['fc_hz'], 0.05) and close(p.get('damping'), 2 ** -0.5, 0.15)
    if eff != e:
        return False
    if e == 'resonance':
        return close(p.get('freq_hz'), h['freq_hz'], 0.05) and close(p.get('damping'), h['damping'], 0.3)
    if e == 'lowpass':
        return int(p.get('order', 0)) == h['order'] and close(p.get('fc_hz'), h['fc_hz'], 0.15)
    if e == 'gain':
        return p.get('k') is not None and abs(p['k'] - h['k']) <= 0.03
    if e == 'rate_limit':
        return close(p.get('max_rate'), h['max_rate'], 0.3)
    if e == 'backlash':
        return close(p.get('width'), h['width'], 0.3)
    if e == 'platform_filter':
        return v.get('action') == 'refit' and close(p.get('fb_hz'), h['fb_hz'], 0.05)
    return False


def hidden_of(truth):
    hidden = list(truth['hidden'])
    if truth.get('model_fb_hz', truth['true_fb_hz']) != truth['true_fb_hz']:
        hidden.append({'effect': 'platform_filter', 'fb_hz': truth['true_fb_hz']})
    return hidden


def label(h):
    """Effect label for the confusion table (lowpass with its order)."""
    if h is None:
        return 'none'
    e = h.get('effect')
    if e == 'lowpass':
        o = h.get('order', h.get('params', {}).get('order'))
        return f'lowpass{int(o)}' if o is not None else 'lowpass'
    if e == 'platform_filter' and h.get('action') == 'refit':
        return 'platform_filter(refit)'
    return str(e)


# --------------------------------------------------------------------- running the CLI
def run(cli, args, log, timeout=240):
    try:
        p = subprocess.run(list(cli) + list(args), capture_output=True, text=True, timeout=timeout)
        Path(log).write_text(' '.join(args) + '\n' + p.stdout + p.stderr)
        return p.returncode
    except Exception as e:  # noqa: BLE001 - a crash is a failed round
        Path(log).write_text(repr(e))
        return None


#: extra arguments for every diagnose / compare (investigation only: the judge passes none)
EXTRA: list = []
#: pass the truth's period with --period-s (investigation only: the judge does not)
PERIOD_FROM_TRUTH = False


def _extra(truth):
    x = list(EXTRA)
    if PERIOD_FROM_TRUTH and 'multisine' in truth:
        x += ['--period-s', str(truth['multisine']['period_s'])]
    return x


def diagnose(cli, cases, res, case, model, tag, truth):
    out = res / f'{case}.{tag}'
    rc = run(cli, ['diagnose', str(cases / case / 'bag'), '--model', str(model), '--dof', truth['dof'],
                   '--input-topic', '/stewart/setpoint', '--output-topic', '/stewart/imu/data',
                   '--json', f'{out}.json', '--write-model', f'{out}.yaml'] + _extra(truth),
             res / f'{case}.{tag}.log')
    try:
        return json.loads(Path(f'{out}.json').read_text()) if rc is not None else None
    except Exception:  # noqa: BLE001
        return None


def score_case(cli, cases, res, case):
    """The judge's rounds on one case: dict(good, story, rounds=[named labels], hidden)."""
    truth = json.loads((cases / case / 'truth.json').read_text())
    hidden = hidden_of(truth)
    for f in res.glob(f'{case}.r*'):
        f.unlink()
    model, todo, story, e0, good, named = cases / case / 'model.yaml', list(hidden), [], None, True, []
    for r in range(len(hidden) + 1):
        d = diagnose(cli, cases, res, case, model, f'r{r}', truth)
        if d is None:
            story.append('crash'); named.append('crash'); good = False; break
        e0 = d['baseline']['error'] if e0 is None else e0
        v = d.get('verdict')
        nxt = (v or {}).get('next')
        named.append((label(v) + (f' (+{label(nxt)} next)' if isinstance(nxt, dict) else '')) if v else 'none')
        if not todo:                      # every effect found: this round must be null
            story.append(f'then {v["effect"]} {v.get("action")} (false alarm)' if v else 'then none')
            good = good and v is None
            if good and hidden:
                e = d['baseline']['error']; limit = 0.5 if len(hidden) == 1 else 1 / 3
                good = e <= limit * e0
                story.append(f'error {e0:.3g}->{e:.3g}')
            break
        if v is None:
            story.append('none (missed)'); good = False; break
        written = res / f'{case}.r{r}.yaml'
        hit = next((h for h in todo if matches(h, v, truth, written if written.exists() else None)), None)
        pr = {k: round(x, 4) for k, x in v.get('params', {}).items() if isinstance(x, (int, float))}
        story.append(f'{v.get("action")} {v["effect"]} {pr}' + ('' if hit else ' (wrong)'))
        if not hit:
            good = False; break
        todo.remove(hit)
        model = written
    return {'case': case, 'good': bool(good), 'story': story, 'named': named, 'truth': truth,
            'hidden': hidden}


def accept_case(cli, cases, res, case):
    """compare BAG --model true_model.yaml: reduced chi2, error, lines outside / lines."""
    truth = json.loads((cases / case / 'truth.json').read_text())
    out = res / f'{case}.truth.json'
    rc = run(cli, ['compare', str(cases / case / 'bag'), '--model', str(cases / case / 'true_model.yaml'),
                   '--dof', truth['dof'], '--input-topic', '/stewart/setpoint',
                   '--output-topic', '/stewart/imu/data', '--json', str(out)] + _extra(truth),
             res / f'{case}.truth.log')
    try:
        m = json.loads(out.read_text())['models'][0]
    except Exception:  # noqa: BLE001
        return {'case': case, 'ok': False, 'rc': rc, 'reduced_chi2': None, 'outside': None,
                'lines': None, 'error': None}
    n_out = len(m.get('outside_hz', []))
    chi2 = m.get('reduced_chi2')
    return {'case': case, 'rc': rc, 'reduced_chi2': chi2, 'error': m.get('error'),
            'outside': n_out, 'outside_hz': m.get('outside_hz', []), 'lines': len(m.get('lines', [])),
            'ok': chi2 is not None and chi2 <= 2.0 and n_out <= 1}


# --------------------------------------------------------------------- report
def case_names(cases):
    return sorted((p.name for p in cases.iterdir() if (p / 'truth.json').exists()),
                  key=lambda s: (s.rstrip('0123456789'), int(s[len(s.rstrip('0123456789')):] or 0)))


def describe(truth):
    hs = hidden_of(truth)
    parts = []
    for h in hs:
        kv = ' '.join(f'{k}={v}' for k, v in h.items() if k != 'effect')
        parts.append(f'{label(h)} {kv}')
    return '; '.join(parts) or 'nothing'


def report(scores, accepts):
    L = []
    if scores:
        ok = sum(s['good'] for s in scores)
        L.append(f'## Diagnosis: {ok}/{len(scores)} cases solved end to end\n')
        L.append('| case | dof | imu/sp Hz | hidden | result | rounds |')
        L.append('|---|---|---|---|---|---|')
        for s in scores:
            t = s['truth']
            L.append(f"| {s['case']} | {t['dof']} | {t['imu_hz']:.0f}/{t.get('setpoint_hz', 0):.0f} | "
                     f"{describe(t)} | {'PASS' if s['good'] else '**FAIL**'} | {'; '.join(s['story'])} |")
        # confusion: expected set vs named set
        L.append('\n### Confusion: expected effect set -> named (all rounds, in order)\n')
        conf = defaultdict(Counter)
        for s in scores:
            want = ' + '.join(sorted(label(h) for h in s['hidden'])) or 'none'
            conf[want][' -> '.join(s['named'])] += 1
        L.append('| expected | named (rounds) | n | passed |')
        L.append('|---|---|---|---|')
        for want in sorted(conf):
            for got, n in conf[want].most_common():
                passed = sum(1 for s in scores if (' + '.join(sorted(label(h) for h in s['hidden'])) or 'none') == want
                             and ' -> '.join(s['named']) == got and s['good'])
                L.append(f'| {want} | {got} | {n} | {passed} |')
        # per round: expected effects vs first verdict
        L.append('\n### Round 0 verdict vs expected (first effect named)\n')
        r0 = defaultdict(Counter)
        for s in scores:
            want = ' + '.join(sorted(label(h) for h in s['hidden'])) or 'none'
            r0[want][s['named'][0] if s['named'] else '-'] += 1
        names = sorted({g for c in r0.values() for g in c})
        L.append('| expected \\ round-0 named | ' + ' | '.join(names) + ' |')
        L.append('|---|' + '---|' * len(names))
        for want in sorted(r0):
            L.append(f'| {want} | ' + ' | '.join(str(r0[want].get(g, '')) for g in names) + ' |')
    if accepts:
        ok = sum(a['ok'] for a in accepts)
        L.append(f'\n## Truth acceptance (compare with true_model.yaml): {ok}/{len(accepts)} '
                 f'with reduced chi2 <= 2 and at most one line outside\n')
        chi = sorted(a['reduced_chi2'] for a in accepts if a['reduced_chi2'] is not None)
        nl = sum(a['lines'] or 0 for a in accepts); no = sum(a['outside'] or 0 for a in accepts)
        if chi:
            q = lambda p: chi[min(len(chi) - 1, int(p * (len(chi) - 1) + 0.5))]  # noqa: E731
            L.append(f'reduced chi2: min {chi[0]:.3g}, median {q(0.5):.3g}, p90 {q(0.9):.3g}, '
                     f'max {chi[-1]:.3g}; lines outside {no}/{nl} = {100 * no / max(nl, 1):.1f} % '
                     f'(a calibrated 95 % band: ~5 %)\n')
        L.append('| case | dof | hidden | error | reduced chi2 | outside / lines | outside at Hz |')
        L.append('|---|---|---|---|---|---|---|')
        for a in accepts:
            t = a.get('truth', {})
            c2 = f"{a['reduced_chi2']:.3g}" if a['reduced_chi2'] is not None else 'n/a'
            er = f"{a['error']:.3g}" if a.get('error') is not None else 'n/a'
            L.append(f"| {a['case']} | {t.get('dof', '')} | {describe(t) if t else ''} | {er} | {c2} | "
                     f"{a['outside']}/{a['lines']} | {', '.join(f'{f:.3g}' for f in a.get('outside_hz', []))}"
                     f"{'' if a['ok'] else ' **REJECTED**'} |")
    return '\n'.join(L) + '\n'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('cli'); ap.add_argument('cases'); ap.add_argument('res')
    ap.add_argument('names', nargs='*')
    ap.add_argument('--out', help='write the Markdown report here (also printed)')
    ap.add_argument('--no-accept', action='store_true', help='skip the truth-acceptance compare')
    ap.add_argument('--no-diagnose', action='store_true', help='only the truth acceptance')
    ap.add_argument('--period-from-truth', action='store_true',
                    help='pass --period-s from truth.json (investigation; the judge does not)')
    ap.add_argument('--extra', default='', help='extra CLI arguments for diagnose and compare')
    a = ap.parse_args(argv)
    global PERIOD_FROM_TRUTH
    PERIOD_FROM_TRUTH = a.period_from_truth
    EXTRA[:] = shlex.split(a.extra)
    cli = shlex.split(a.cli)
    cases, res = Path(a.cases), Path(a.res)
    res.mkdir(parents=True, exist_ok=True)
    names = a.names or case_names(cases)
    scores, accepts = [], []
    for case in names:
        if not a.no_accept:
            acc = accept_case(cli, cases, res, case)
            acc['truth'] = json.loads((cases / case / 'truth.json').read_text())
            accepts.append(acc)
            print(f"{case} truth: reduced chi2 {acc['reduced_chi2']}, outside {acc['outside']}/{acc['lines']}"
                  f"{'' if acc['ok'] else ' REJECTED'}", file=sys.stderr, flush=True)
        if not a.no_diagnose:
            s = score_case(cli, cases, res, case)
            scores.append(s)
            want = ', '.join(label(h) for h in s['hidden']) or 'nothing'
            print(f"{case} [{s['truth']['dof']}, hidden: {want}] {'PASS' if s['good'] else 'FAIL'}: "
                  + '; '.join(s['story']), file=sys.stderr, flush=True)
    text = report(scores, accepts)
    if a.out:
        Path(a.out).write_text(text)
    print(text)
    bad = (scores and not all(s['good'] for s in scores)) or (accepts and not all(x['ok'] for x in accepts))
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
