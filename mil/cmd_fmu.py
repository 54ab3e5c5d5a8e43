"""`mil fmu build|info|validate`: the plant FMU (built on demand from fmu_src/)."""

from __future__ import annotations

import argparse
import json

from fmpy import read_model_description
from fmpy.validation import validate_fmu

from mil.exit_codes import add_no_fail, verdict
from mil.fmu_notice import announce_build
from models.fmu_build import FmuBuild
from models.fmu_build import ensure_build as _ensure_build


def ensure_build() -> FmuBuild:
    """The FMU build of the current sources, announced on stderr when it is built first."""
    announce_build()
    return _ensure_build()


def _build(args: argparse.Namespace) -> int:
    build = ensure_build()
    if args.json:
        print(json.dumps({"hash": build.hash, "fmu": str(build.fmu), "bench": str(build.bench)}))
    else:
        print(build.fmu)
    return 0


def _info(args: argparse.Namespace) -> int:
    build = ensure_build()
    md = read_model_description(str(build.fmu))
    rows = [
        {
            "name": v.name,
            "vr": v.valueReference,
            "causality": v.causality,
            "unit": v.unit,
            "start": None if v.start is None else float(v.start),
            "description": v.description,
        }
        for v in md.modelVariables
    ]
    if args.json:
        print(json.dumps({"fmu": str(build.fmu), "guid": md.guid, "variables": rows}))
        return 0
    print(f"{build.fmu}\nmodel {md.modelName}, FMI {md.fmiVersion}, GUID {md.guid}")
    print(md.description)
    for causality in ("input", "output", "parameter"):
        group = [r for r in rows if r["causality"] == causality]
        print(f"\n{causality}s ({len(group)}):")
        for r in group:
            start = "" if r["start"] is None else f" = {r['start']:g}"
            print(f"  {r['name']:28s} [{r['unit']}]{start}  {r['description']}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    build = ensure_build()
    problems = validate_fmu(str(build.fmu))
    if args.json:
        print(json.dumps({"fmu": str(build.fmu), "problems": problems}))
    elif problems:
        print(f"{build.fmu}: {len(problems)} problem(s)")
        for problem in problems:
            print(f"  {problem}")
    else:
        print(f"{build.fmu}: no problems found")
    return verdict(not problems, args)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("fmu", help="build, describe or validate the plant FMU")
    sub = p.add_subparsers(dest="fmu_command", required=True)
    for name, func, text in (
        ("build", _build, "build the FMU if its sources changed; print its path"),
        ("info", _info, "list the FMU's inputs, outputs and parameters"),
        ("validate", _validate, "validate the FMU with fmpy (exit code 1 on problems)"),
    ):
        q = sub.add_parser(name, help=text)
        q.add_argument("--json", action="store_true", help="print one JSON object")
        if name == "validate":
            add_no_fail(q)
        q.set_defaults(func=func)
