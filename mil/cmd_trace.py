"""`mil trace JUNIT.xml`: the traceability files of a test run, rebuilt from its JUnit XML."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from common.errors import UserError
from mil.exit_codes import add_no_fail, verdict
from mil.outputs import out_dir

CATALOG_ENV = "MIL_REQ_CATALOG"
DEFAULT_CATALOG = Path("mil_tests") / "requirements.toml"
# The catalog of the checkout this package runs from (an editable install or a source tree).
CHECKOUT_CATALOG = Path(__file__).resolve().parents[1] / DEFAULT_CATALOG


def find_catalog(given: str | None) -> Path:
    """--catalog, else $MIL_REQ_CATALOG, else ./mil_tests/requirements.toml, else the catalog of
    the checkout the bench runs from; a message saying how to point at one when none exists."""
    from mil.catalog import catalog_exists  # pydantic: imported only by the command that reads it

    if given is not None:
        return Path(given)
    if os.environ.get(CATALOG_ENV):
        return Path(os.environ[CATALOG_ENV])
    for candidate in (DEFAULT_CATALOG, CHECKOUT_CATALOG):
        if catalog_exists(candidate):
            return candidate
    raise UserError(
        f"no requirements catalog: neither {DEFAULT_CATALOG} (below {Path.cwd()}) nor "
        f"{CHECKOUT_CATALOG} exists; give --catalog FILE (a mil-bench checkout's "
        f"mil_tests/requirements.toml) or set {CATALOG_ENV}"
    )


def _command(args: argparse.Namespace) -> int:
    from mil import trace
    from mil.catalog import load_catalog

    junit = Path(args.junit)
    catalog = load_catalog(find_catalog(args.catalog))
    model = trace.build(catalog, trace.results_from_junit(junit), str(junit))
    out = out_dir(Path(args.out) if args.out else junit.parent)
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
    failed = [r.id for r in model.requirements if r.verdict == trace.FAILED]
    if failed:
        print(f"mil: failed requirements: {', '.join(failed)}", file=sys.stderr)
    if args.strict and problems:
        print("mil: --strict: " + "; ".join(problems), file=sys.stderr)
    return verdict(not failed and not (args.strict and problems), args)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "trace",
        help="write traceability.json/.csv/.html from a JUnit XML file",
        description=__doc__,
    )
    p.add_argument("junit", metavar="JUNIT.xml", help="JUnit XML file of a pytest run")
    p.add_argument(
        "--catalog",
        metavar="FILE",
        help="requirements catalog (its requirements.d/*.toml are read too); default "
        f"${CATALOG_ENV}, else mil_tests/requirements.toml here, else the bench checkout's",
    )
    p.add_argument(
        "--out", metavar="DIR", help="output directory; default: the JUnit file's directory"
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 also when a requirement has no test or a test names an unknown ID",
    )
    add_no_fail(p)
    p.set_defaults(func=_command)
