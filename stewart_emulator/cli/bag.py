"""``stewart-emulator bag {info,recover}``: the ``ros2 bag`` tools a pip install lacks.

* ``bag info BAG [--json OUT]``: storage, compression, files, start, duration and, per topic,
  type, message count and mean rate, for every storage the analysis reads.
* ``bag recover IN OUT [--json OUT]``: rewrite a truncated or footer-less MCAP recording (a
  killed recorder), or a cut sqlite3 one, as a complete rosbag2 bag that rosbags, ``ros2 bag``
  and Foxglove open; says what was recovered and what was lost.  Never overwrites IN or an
  existing OUT.
* ``bag info BAG [--strict]``: a file that ends early is said (one line on stderr, and
  ``truncated`` in the JSON); ``--strict`` refuses it.
* ``bag import FILE --map MAP.yaml OUT [--start TIME] [--strict] [--json OUT]``: a lab's
  CSV, Parquet, HDF5 or MATLAB log as a rosbag2 MCAP bag with the standard setpoint and IMU
  messages, through a column map (docs/import.md); the source, its SHA-256, the map and the
  tool's version in the bag's metadata; all or nothing.
"""

from __future__ import annotations

import argparse
import sys

from stewart_emulator.cli.integrity import add_strict_option, announce
from stewart_emulator.cli.paths import write_json

COMMAND = "bag"
HELP = ("bag tools: info (what a bag holds), recover (repair a killed recorder's bag), "
        "import (a CSV/Parquet/HDF5/MATLAB log as a bag)")


def configure(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="bag_action", metavar="ACTION", required=True,
                           parser_class=type(p))
    info = sub.add_parser("info", help="storage, files, times and topics of a bag (any "
                          "storage)", description="storage, compression, files, start, "
                          "duration and per topic its type, message count and mean rate")
    info.add_argument("bag", help="rosbag2 directory, .mcap, .db3 or ROS 1 .bag file")
    info.add_argument("--json", metavar="OUT", help="write the summary as JSON ('-': stdout)")
    add_strict_option(info)
    info.set_defaults(_bag_run=_info)
    rec = sub.add_parser("recover", help="rewrite a truncated or footer-less MCAP recording, "
                         "or a cut sqlite3 one, as a complete rosbag2 (MCAP) bag",
                         description="keep every complete chunk and message, schemas and "
                         "channels; rebuild summary, index and metadata.yaml; report what was "
                         "lost (a sqlite3 file is read page by page)")
    rec.add_argument("input", metavar="IN", help="the damaged bag (directory, .mcap or .db3)")
    rec.add_argument("output", metavar="OUT", help="bag directory to create (must not exist)")
    rec.add_argument("--json", metavar="REPORT", help="write the recovery report as JSON "
                     "('-': stdout)")
    rec.set_defaults(_bag_run=_recover)
    imp = sub.add_parser("import", help="a CSV, Parquet, HDF5 or MATLAB log as a rosbag2 "
                         "MCAP bag (setpoint and IMU messages) through a column map",
                         description="read the log with its format's library, convert "
                         "units, signs and axes as the column map says (docs/import.md), "
                         "write /stewart/setpoint and /stewart/imu/data; nothing is left on "
                         "an error")
    imp.add_argument("input", metavar="FILE", help="the log (.csv, .parquet, .h5, .mat)")
    imp.add_argument("--map", required=True, metavar="MAP.yaml", help="the column map "
                     "(example: config/maps/)")
    imp.add_argument("output", metavar="OUT", help="bag directory to create (must not exist)")
    imp.add_argument("--start", metavar="TIME", help="time 0 of the log's time column: ISO "
                     "8601 (2026-12-01T08:00:00+01:00; without a zone in the map's time.zone, "
                     "default UTC) or integer ns since the epoch; over the map's time.start")
    imp.add_argument("--strict", action="store_true", help="refuse a log that ends early "
                     "(exit 2) instead of reading its whole rows")
    imp.add_argument("--json", metavar="REPORT", help="write what was imported as JSON "
                     "('-': stdout)")
    imp.set_defaults(_bag_run=_import)


def _info(args: argparse.Namespace) -> int:
    from stewart_emulator.io.info import bag_info

    res = bag_info(args.bag)
    announce(res.truncation, args.strict)
    print(res.text(), file=sys.stderr if args.json == "-" else sys.stdout)
    write_json(res.to_json(), args.json)
    return 0


def _recover(args: argparse.Namespace) -> int:
    from stewart_emulator.io.recover import recover_bag

    res = recover_bag(args.input, args.output)
    print(res.text(), file=sys.stderr)
    write_json(res.to_json(), args.json)
    return 0


def _import(args: argparse.Namespace) -> int:
    from stewart_emulator.io.importer import ColumnMap, import_log

    res = import_log(args.input, ColumnMap.load(args.map), args.output, start=args.start,
                     strict=args.strict)
    for line in res.warnings():
        print(f"warning: {line}", file=sys.stderr)
    print(res.text(), file=sys.stderr)
    write_json(res.to_json(), args.json)
    return 0


def run(args: argparse.Namespace) -> int:
    return args._bag_run(args)
