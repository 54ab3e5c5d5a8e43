"""`mil trace JUNIT.xml`: the traceability files of a test run, rebuilt from its JUnit XML."""

from __future__ import annotations

import argparse
from pathlib import Path

from mil import trace
from mil.catalog import load_catalog
from mil.errors import UserError


def _command(args: argparse.Namespace) -> int:
    junit = Path(args.junit)
    catalog = load_catalog(Path(args.catalog))
    model = trace.build(catalog, trace.results_from_junit(junit), str(junit))
    out = Path(args.out) if args.out else junit.parent
    for path in trace.write_outputs(model, out):
        print(path)
    s = model.summary()
    print(f"{s['requirements']} requirements: " + ", ".join(f"{s[v]} {v}" for v in trace.VERDICTS))
    for r in model.requirements:
        if r.verdict != trace.VERIFIED:
            print(f"  {r.verdict}: {r.id} {r.title}")
    for r in model.unknown:
        print(f"  not in the catalog: {r.id} (on {len(r.tests)} test(s))")
    problems = []
    if model.missing:
        problems.append(f"requirements without a test: {', '.join(model.missing)}")
    if model.unknown:
        problems.append(f"IDs not in the catalog: {', '.join(r.id for r in model.unknown)}")
    if args.strict and problems:
        raise UserError("--strict: " + "; ".join(problems))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "trace",
        help="write traceability.json/.csv/.html from a JUnit XML file",
        description=__doc__,
    )
    p.add_argument("junit", metavar="JUNIT.xml", help="JUnit XML file of a pytest run")
    p.add_argument(
        "--catalog",
        default=str(Path("mil_tests") / "requirements.toml"),
        metavar="FILE",
        help="requirements catalog (its requirements.d/*.toml are read too); "
        "default mil_tests/requirements.toml",
    )
    p.add_argument(
        "--out", metavar="DIR", help="output directory; default: the JUnit file's directory"
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit with an error when a requirement has no test or a test names an unknown ID",
    )
    p.set_defaults(func=_command)
