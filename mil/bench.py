"""`mil bench`: measures the figures the issues name and prints them as one JSON object.

Each section is a module in `mil.benchmarks` with `run() -> dict`; repetitions and seeds are
fixed inside each section so that the figures are comparable between runs.
"""

from __future__ import annotations

import argparse
import importlib
import json

SECTIONS: tuple[str, ...] = (
    "plant",
    "planner",
    "mpc",
    "closed_loop",
    "campaign",
    "envelope",
    "whatif",
)


def run_sections(only: list[str] | None) -> dict:
    names = only or list(SECTIONS)
    return {name: importlib.import_module(f"mil.benchmarks.{name}").run() for name in names}


def _command(args: argparse.Namespace) -> int:
    result = run_sections(args.only)
    print(json.dumps(result, indent=None if args.json else 2))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("bench", help="measure speed and envelope figures")
    p.add_argument("--json", action="store_true", help="print one JSON object on one line")
    p.add_argument(
        "--only",
        action="append",
        choices=SECTIONS,
        metavar="SECTION",
        help=f"run only this section (repeatable): {', '.join(SECTIONS)}",
    )
    p.set_defaults(func=_command)
