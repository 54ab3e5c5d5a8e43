"""`mil whatif`: what else could have been done at an instant of a run (see `mil.whatif`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mil.cmd_run import add_scenario_options, scenario_from_args

OUTPUTS = ["whatif_topview.png", "whatif_topview.svg", "whatif.json", "run.json"]


def _whatif(args: argparse.Namespace) -> int:
    from mil import provenance
    from mil.fmu_notice import ensure_fmu
    from mil.outputs import clear_previous, out_dir
    from mil.results import write_csv
    from mil.runner import make_controller, start_plant
    from mil.whatif.session import parse_branches, whatif

    scenario = scenario_from_args(args)
    branches = parse_branches(args.branches)
    controller = make_controller(args.profile)
    out = out_dir(Path(args.out) if args.out else Path("results") / "whatif" / scenario.name)
    fmu = ensure_fmu()
    record = provenance.record(args.argv, profile=args.profile, scenario=scenario, fmu=fmu)
    plant, geometry = start_plant(scenario, fmu)
    try:
        w = whatif(scenario, plant, controller, geometry, args.at, branches)
    finally:
        plant.close()
    from mil.whatif.plot import topview

    clear_previous(out, [p.name for p in out.glob("branch_*.csv")] + OUTPUTS)
    topview(w, out)
    for o in w.branches:
        write_csv(out / f"branch_{o.name}.csv", o.recording.channels, o.recording.data)
    result = w.as_json()
    (out / "whatif.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    provenance.write(out / "run.json", record)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{scenario.name}: fork at t = {result['at']:.2f} s ({result['basis']})")
    for b in result["branches"]:
        what = f"hit at {b['impact_speed']:.2f} m/s" if b["collision"] else "avoids"
        clear = "-" if b["min_distance"] is None else f"{b['min_distance']:.2f} m"
        flags = "" if b["on_road"] and b["within_friction"] else "  (leaves road/friction)"
        print(
            f"  {b['name']:<18} {what:<18} min distance {clear:<9} max |ay| "
            f"{b['max_abs_ay']:.2f}  max decel {b['max_decel']:.2f} m/s^2{flags}"
        )
    fmt = lambda v: "-" if v is None else f"{v:.2f} s"  # noqa: E731
    print(
        f"best: {result['best']}; ttb {fmt(result['ttb'])}, tts {fmt(result['tts'])}, "
        f"ttb margin {fmt(result['ttb_margin'])}"
    )
    print(f"files in {out}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "whatif", help="fork a run and play the reference branches (brake, steer, ...) from it"
    )
    p.add_argument("scenario", metavar="SCENARIO", help="built-in name or scenario file")
    p.add_argument(
        "--at",
        default="trigger",
        metavar="trigger|detect|T",
        help="fork instant: the first braking/steering cycle (default), the first cycle the "
        "primary actor is tracked, or a time in s",
    )
    p.add_argument("--branches", metavar="a,b,...", help="branches to play (default all)")
    p.add_argument("--out", metavar="DIR", help="output folder (default results/whatif/<name>)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--profile", default="paper", metavar="NAME", help="controller profile")
    add_scenario_options(p)
    p.set_defaults(func=_whatif)
