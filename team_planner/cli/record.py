"""``team-planner record`` and ``team-planner review``: their options, and thin mains over :mod:`recorder`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from team_planner import transport
from team_planner.recorder.process import record, summary_line
from team_planner.recorder.review import review, review_lines
from team_planner.transport.options import DURATION_HELP, number


def add_parser(commands) -> None:
    p = commands.add_parser("record", help="record the team to a Rerun file (and/or a live viewer)")
    p.add_argument("--out", metavar="FILE.rrd", help="Rerun file to write (overwritten)")
    p.add_argument("--spawn", action="store_true", help="also spawn a Rerun viewer and stream to it")
    p.add_argument(
        "--viewer", metavar="URL", help="also stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy"
    )
    p.add_argument("--duration", type=number(0.0), default=0.0, help=DURATION_HELP)
    p.add_argument(
        "--flow-field",
        type=number(0, 15, integer=True),
        metavar="ROBOT_ID",
        help="also log the flow field around this robot",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    transport.add_arguments(p)
    p.set_defaults(run=run)
    r = commands.add_parser("review", help="per-robot summary of a Rerun recording made by `record`")
    r.add_argument("file", metavar="FILE.rrd")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.set_defaults(run=run_review)


def run(args) -> int:
    if not args.out and not args.spawn and not args.viewer:
        print("error: give --out FILE.rrd, --spawn or --viewer URL", file=sys.stderr)
        return 2
    if args.out and not Path(args.out).resolve().parent.is_dir():
        print(f"error: no directory for {args.out}", file=sys.stderr)
        return 2
    config, keys = transport.config_from_args(args), transport.keys_from_args(args)
    summary = record(config, keys, args.out, args.spawn, args.viewer, args.duration, args.flow_field)
    print(summary_line(summary))
    if args.json:
        print(json.dumps(summary))
    return 0


def run_review(args) -> int:
    try:
        summary = review(args.file)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary))
    else:
        print("\n".join(review_lines(summary)))
    return 0 if summary["verdict"] == "ok" else 1
