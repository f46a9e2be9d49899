"""``stewart-emulator diagnose BAG --model MODEL.yaml``: which physical effect is missing.

Every candidate of the effect library (adding an effect block, or refitting a parameter the
model has) is fitted to the measurement with 95 % intervals and scored against the
measurement's uncertainty; the verdict is the best significant one, or null.  With
``--write-model NEW.yaml`` the model with the verdict applied is written, so that ``compare``
shows the error fall and a second ``diagnose`` on NEW.yaml returns a null verdict.
See docs/diagnosis.md.
"""

from __future__ import annotations

import argparse
import sys

from stewart_emulator.cli.compare import (  # noqa: F401  (load_measurement re-exported)
    add_measurement_options, limiting_json, load_checked, load_measurement)
from stewart_emulator.cli.integrity import truncation_json
from stewart_emulator.cli.paths import write_json

COMMAND = "diagnose"
HELP = "which physical effect is missing from a model: fitted candidates, verdict, new model"


def configure(p: argparse.ArgumentParser) -> None:
    add_measurement_options(p, many_bags=True)
    p.add_argument("--model", required=True, metavar="MODEL.yaml", help="the model to diagnose")
    p.add_argument("--write-model", metavar="NEW.yaml", help="write MODEL with the verdict "
                   "applied (MODEL unchanged when the verdict is null)")
    p.add_argument("--write-test", metavar="TEST.yaml", help="write the experiment that tells "
                   "the verdict from its look-alikes as a scenario for `stewart-emulator run` "
                   "(the recording's rates, inside the platform envelope and the host's band)")
    p.add_argument("--host", default="srs", metavar="PRESET", help="host motion system whose "
                   "band bounds the test (a preset of core/imu.py; default srs, 'none': rigid)")


def run(args: argparse.Namespace) -> int:
    from stewart_emulator.analysis.diagnose import diagnose
    from stewart_emulator.core.model import Model

    from stewart_emulator.core.imu import host_model

    model = Model.load(args.model)
    host = host_model(args.host)
    meas, cuts, notes, limits = load_checked(args, args.bag)
    d = diagnose(meas, model, host=host)
    print(d.summary(), file=sys.stderr)
    doc = d.to_json()
    doc["estimator"] = meas.estimator
    doc["estimator_choices"] = meas.estimator_choices()
    doc["truncated"] = ([truncation_json(c) for c in cuts] if len(cuts) > 1
                        else truncation_json(cuts[0]))
    doc["limited"] = limiting_json(limits)
    write_json(doc, args.json)
    if args.write_model:
        new = d.applied_model()
        new.save(args.write_model)
        print(f"model {args.write_model}: {new.describe()}", file=sys.stderr)
    if args.write_test:
        _write_test(d, args)
    if args.report:
        _report(meas, model, d, args.report, notes)
    return 0


def _write_test(d, args) -> None:
    """Write the discriminating test as a scenario, or say why there is none."""
    from pathlib import Path

    import yaml

    from stewart_emulator.analysis.diagnosis.experiment import scenario_document

    test = d.discriminating_test
    if test is None or not test.get("separable") or "signal" not in test:
        why = ("no look-alikes to tell apart" if test is None else test["text"])
        print(f"no test written to {args.write_test}: {why}", file=sys.stderr)
        return
    doc = scenario_document(test, str(Path(args.model).resolve()), host=args.host)
    Path(args.write_test).write_text(yaml.safe_dump(doc, sort_keys=False))
    print(f"test {args.write_test}: {test['text']}", file=sys.stderr)


def _report(meas, model, d, out_dir, notes=()) -> None:
    from stewart_emulator.analysis.compare import compare
    from stewart_emulator.analysis.compare_report import write_diagnosis_report

    models = [("before", model)] + ([("after", d.applied_model())] if d.verdict else [])
    if d.next is not None:  # two effects found together: the pair too
        both = d.next.candidate.apply(d.applied_model(), d.next.params, d.dof)
        models.append(("after both", both))
    res = compare(meas, models)
    print(f"report {write_diagnosis_report(res, d, out_dir, notes)}", file=sys.stderr)
