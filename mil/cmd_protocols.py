"""`mil protocols`: run the UN R152, Euro NCAP and false-positive points with one profile and
list every requirement as met or not met, with the reason for each one not met."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from mil.errors import UserError


def _command(args: argparse.Namespace) -> int:
    from controller.config import profiles
    from mil import protocol_compliance as pc
    from models.fmu_build import ensure_fmu

    if args.profile not in profiles():
        raise UserError(f"--profile {args.profile}: unknown; known: {', '.join(profiles())}")
    if args.jobs < 1:
        raise UserError(f"--jobs {args.jobs}: must be at least 1")
    runs = pc.run_all(pc.points_of(pc.CRITERIA), ensure_fmu(), args.profile, args.jobs)
    results = pc.verdicts(runs)
    out = Path(args.out) if args.out else Path("results") / "protocols"
    out.mkdir(parents=True, exist_ok=True)
    md = out / f"compliance-{args.profile}.md"
    page = out / f"compliance-{args.profile}.html"
    md.write_text(pc.render_markdown(args.profile, results), encoding="utf-8")
    page.write_text(pc.render_html(args.profile, results), encoding="utf-8")
    if args.json:
        print(json.dumps({"profile": args.profile, "requirements": [v.as_dict() for v in results]}))
        return 0
    met = sum(v.met for v in results)
    print(f"{args.profile}: {met} of {len(results)} requirements met ({len(runs)} runs)")
    for v in results:
        if not v.met:
            print(f"  not met: {v.req} {v.title} ({len(v.reasons)} point(s)); {v.reasons[0]}")
    print(md)
    print(page)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "protocols",
        help="run the R152, NCAP and false-positive points and list the profile's compliance",
        description=__doc__,
    )
    p.add_argument("--profile", default="paper", help="controller profile (default paper)")
    p.add_argument("--out", metavar="DIR", help="report folder (default results/protocols)")
    p.add_argument("--json", action="store_true", help="print the verdicts as one JSON object")
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes, each with one plant and controller (default: one per core)",
    )
    p.set_defaults(func=_command)
