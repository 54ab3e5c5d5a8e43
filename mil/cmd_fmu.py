"""`mil fmu build|info|validate [--fmi 2|3]`: the plant FMU, FMI 2.0 or 3.0 (built on demand from
fmu_src/, both versions from the same model and variable table)."""

from __future__ import annotations

import argparse
import json

from fmpy import read_model_description
from fmpy.validation import validate_fmu

from models.fmu_build import ensure_build


def _start(variable) -> float | bool | None:
    """A variable's start value as JSON can hold it (Booleans as true/false)."""
    if variable.start is None:
        return None
    if variable.type == "Boolean":
        return variable.start in (True, "true", "1")
    return float(variable.start)


def _build(args: argparse.Namespace) -> int:
    build = ensure_build()
    fmu = build.fmu_of(args.fmi)
    if args.json:
        print(
            json.dumps(
                {"hash": build.hash, "fmi": args.fmi, "fmu": str(fmu), "bench": str(build.bench)}
            )
        )
    else:
        print(fmu)
    return 0


def _info(args: argparse.Namespace) -> int:
    fmu = ensure_build().fmu_of(args.fmi)
    md = read_model_description(str(fmu))
    rows = [
        {
            "name": v.name,
            "vr": v.valueReference,
            "causality": v.causality,
            "unit": v.unit,
            "type": v.type,
            "start": _start(v),
            "description": v.description,
        }
        for v in md.modelVariables
    ]
    if args.json:
        print(
            json.dumps({"fmu": str(fmu), "fmi": md.fmiVersion, "guid": md.guid, "variables": rows})
        )
        return 0
    print(f"{fmu}\nmodel {md.modelName} {md.version}, FMI {md.fmiVersion}, GUID {md.guid}")
    print(md.description)
    for causality in ("input", "output", "parameter"):
        group = [r for r in rows if r["causality"] == causality]
        print(f"\n{causality}s ({len(group)}):")
        for r in group:
            start = "" if r["start"] is None else f" = {r['start']}"
            print(f"  {r['name']:28s} [{r['unit']}]{start}  {r['description']}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    fmu = ensure_build().fmu_of(args.fmi)
    problems = validate_fmu(str(fmu))
    if args.json:
        print(json.dumps({"fmu": str(fmu), "problems": problems}))
    elif problems:
        print(f"{fmu}: {len(problems)} problem(s)")
        for problem in problems:
            print(f"  {problem}")
    else:
        print(f"{fmu}: no problems found")
    return 1 if problems else 0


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
        q.add_argument(
            "--fmi",
            type=int,
            choices=(2, 3),
            default=2,
            help="FMI version of the FMU (default 2; both are built from the same sources)",
        )
        q.set_defaults(func=func)
