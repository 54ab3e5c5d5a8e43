"""`mil run`, `mil scenarios` and `mil reproduce`: single runs, the built-in library, the paper."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mil.scenario import builtin_names, load_scenario, parse_set


def _m(v: float | None, unit: str = "m", digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f} {unit}"


def _summary(kpis: dict) -> str:
    fi = kpis["first_intervention"]
    first = "none" if fi is None else f"{fi['mode']} at t = {fi['t']:.2f} s, gap {_m(fi['gap'])}"
    lines = [
        f"collision:          {kpis['collision']} (impact {_m(kpis['impact_speed'], 'm/s')})",
        f"maneuver:           {kpis['maneuver']}",
        f"first intervention: {first}",
        f"min distance:       {_m(kpis['min_distance'])}",
        f"final gap:          {_m(kpis['final_gap'])}",
        f"max |ax|, |ay|:     {_m(kpis['max_abs_ax'], 'm/s^2')}, {_m(kpis['max_abs_ay'], 'm/s^2')}",
        f"max lateral error:  {_m(kpis['max_lateral_error'], 'm', 3)}",
        f"max heading error:  {_m(kpis['max_heading_error'], 'rad', 4)}",
        f"simulated {kpis['sim_time']:.2f} s in {kpis['wall_time']:.2f} s",
    ]
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from mil.results import make_out_dir
    from mil.runner import run_scenario

    overrides = parse_set(args.set)
    if args.ego:
        overrides["osc.ego"] = args.ego
    scenario = load_scenario(args.scenario, overrides)
    out = make_out_dir(Path(args.out) if args.out else Path("results") / scenario.name)
    result = run_scenario(scenario, profile=args.profile, out_dir=out, plots=not args.no_plots)
    if args.json:
        print(json.dumps(result.kpis))
    else:
        print(f"{scenario.name}: {scenario.description}")
        print(_summary(result.kpis))
        print(f"files in {out}")
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    rows = [(n, load_scenario(n).description) for n in builtin_names()]
    if args.json:
        print(json.dumps([{"name": n, "description": d} for n, d in rows]))
    else:
        width = max(len(n) for n, _ in rows)
        for n, d in rows:
            print(f"{n:<{width}}  {d}")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from mil.reproduce import reproduce

    out = Path(args.out) if args.out else Path("results") / "reproduce"
    report = reproduce(out, profile=args.profile)
    if args.json:
        print(json.dumps(report.rows))
    else:
        print(report.markdown_path.read_text(encoding="utf-8"))
        print(f"report: {report.markdown_path} and {report.html_path}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("run", help="run one scenario (a built-in name, TOML or .xosc)")
    p.add_argument(
        "scenario", metavar="SCENARIO", help="built-in name (see `mil scenarios`) or file"
    )
    p.add_argument("--out", metavar="DIR", help="result folder (default results/<name>)")
    p.add_argument("--json", action="store_true", help="print the KPIs as one JSON object")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="K=V",
        help="override a scenario value by dotted path, e.g. ego.speed=20, or an OpenSCENARIO "
        "parameter as param.NAME=V (repeatable)",
    )
    p.add_argument(
        "--ego", metavar="NAME", help="OpenSCENARIO: the ego entity (default Ego, ego or hero)"
    )
    p.add_argument(
        "--profile", default="paper", metavar="NAME", help="controller profile (default paper)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=_run)

    p = subparsers.add_parser("scenarios", help="list the built-in scenarios")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=_scenarios)

    p = subparsers.add_parser("reproduce", help="the paper's seven runs and a comparison report")
    p.add_argument("--out", metavar="DIR", help="report folder (default results/reproduce)")
    p.add_argument("--json", action="store_true", help="print the comparison rows as JSON")
    p.add_argument(
        "--profile", default="paper", metavar="NAME", help="controller profile (default paper)"
    )
    p.set_defaults(func=_reproduce)
