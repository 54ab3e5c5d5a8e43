"""`mil run`, `mil scenarios` and `mil reproduce`: single runs, the built-in library, the paper."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from common.errors import UserError
from mil.exit_codes import add_no_fail, verdict

if TYPE_CHECKING:
    from mil.scenario import Scenario

# A paper comparison row whose note starts so is a criterion not met (exit code 1).
NOT_MET_NOTES = ("EXCEEDS", "DIFFERS", "COLLISION")


def _m(v: float | None, unit: str = "m", digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f} {unit}"


def summary_lines(kpis: dict) -> str:
    """The KPIs of one run as the few lines `mil run` prints."""
    fi = kpis["first_intervention"]
    first = "none" if fi is None else f"{fi['mode']} at t = {fi['t']:.2f} s, gap {_m(fi['gap'])}"
    lines = [
        f"collision:          {kpis['collision']} (impact {_m(kpis['impact_speed'], 'm/s')})",
        f"maneuver:           {kpis['maneuver']}",
        f"first intervention: {first}",
        f"min distance:       {_m(kpis['min_distance'])}",
        f"final gap:          {_m(kpis['final_gap'])}",
        f"max |ax|, |ay|:     {_m(kpis['max_abs_ax'], 'm/s^2')}, {_m(kpis['max_abs_ay'], 'm/s^2')}",
        f"max lateral error:  {_m(kpis['max_lateral_error'], 'm', 3)} (to the plan followed), "
        f"{_m(kpis.get('max_lateral_error_first_plan'), 'm', 3)} (to the first plan)",
        f"max heading error:  {_m(kpis['max_heading_error'], 'rad', 4)}",
        f"simulated {kpis['sim_time']:.2f} s in {kpis['wall_time']:.2f} s",
    ]
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> int:
    from mil import provenance
    from mil.fmu_notice import ensure_fmu
    from mil.results import make_out_dir, mdf_available
    from mil.runner import make_controller, plant_spec, run_scenario

    if args.mf4 and not mdf_available():
        raise UserError(
            "--mf4: asammdf is not installed; install the mdf extra (pip install asammdf)"
        )
    scenario = scenario_from_args(args)
    out = make_out_dir(Path(args.out) if args.out else Path("results") / scenario.name)
    controller = make_controller(args.profile)
    fmu = ensure_fmu()
    spec = plant_spec(scenario)  # a scenario's own plant FMU is the one that ran
    plant_fmu = spec.fmu if spec is not None else fmu
    record = provenance.record(args.argv, profile=args.profile, scenario=scenario, fmu=plant_fmu)
    result = run_scenario(
        scenario,
        fmu_path=fmu,
        controller=controller,
        out_dir=out,
        plots=not args.no_plots,
        reference=not args.no_reference,
        provenance=record,
        mf4=args.mf4,
    )
    for note in result.notes:
        print(f"mil: note: {note}", file=sys.stderr)
    if args.json:
        print(json.dumps(result.kpis))
    else:
        print(f"{scenario.name}: {scenario.description}")
        print(summary_lines(result.kpis))
        print(f"files in {out}")
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    from mil.scenario import builtin_names, load_scenario, protocol_names

    rows = [(n, "paper", load_scenario(n).description) for n in builtin_names()]
    rows += [(n, "protocol", load_scenario(n).description) for n in protocol_names()]
    if args.json:
        print(json.dumps([{"name": n, "kind": k, "description": d} for n, k, d in rows]))
    else:
        width = max(len(n) for n, _, _ in rows)
        for kind, title in (("paper", "the paper's runs"), ("protocol", "protocol bases")):
            print(f"{title}:")
            for n, k, d in rows:
                if k == kind:
                    print(f"  {n:<{width}}  {d}")
        print("(run one with `mil run NAME`; `mil protocols` runs every protocol point)")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from mil import provenance
    from mil.fmu_notice import ensure_fmu
    from mil.reproduce import reproduce
    from mil.results import make_out_dir
    from mil.runner import make_controller, run_scenario

    out = make_out_dir(Path(args.out) if args.out else Path("results") / "reproduce")
    make_controller(args.profile)  # an unknown profile fails before any run
    fmu = ensure_fmu()

    def run(scenario: Scenario, out_dir: Path) -> dict:
        rec = provenance.record(args.argv, profile=args.profile, scenario=scenario, fmu=fmu)
        return run_scenario(
            scenario, fmu_path=fmu, profile=args.profile, out_dir=out_dir, provenance=rec
        ).kpis

    report = reproduce(out, profile=args.profile, run=run)
    provenance.write(out / "run.json", provenance.record(args.argv, profile=args.profile, fmu=fmu))
    if args.json:
        print(json.dumps(report.rows))
    else:
        print(report.markdown_path.read_text(encoding="utf-8"))
        print(f"report: {report.markdown_path} and {report.html_path}")
    return verdict(not any(r["note"].startswith(NOT_MET_NOTES) for r in report.rows), args)


def add_scenario_options(p: argparse.ArgumentParser) -> None:
    """`--set` and `--ego`, for every command that runs one scenario."""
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


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario `args.scenario` with the `add_scenario_options` overrides applied."""
    from mil.scenario import load_scenario, parse_set

    overrides = parse_set(args.set)
    if args.ego:
        overrides["osc.ego"] = args.ego
    return load_scenario(args.scenario, overrides)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("run", help="run one scenario (a built-in name, TOML or .xosc)")
    p.add_argument(
        "scenario", metavar="SCENARIO", help="built-in name (see `mil scenarios`) or file"
    )
    p.add_argument("--out", metavar="DIR", help="result folder (default results/<name>)")
    p.add_argument("--json", action="store_true", help="print the KPIs as one JSON object")
    add_scenario_options(p)
    p.add_argument(
        "--profile", default="paper", metavar="NAME", help="controller profile (default paper)"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument(
        "--mf4",
        action="store_true",
        help="also write timeseries.mf4 (ASAM MDF4, needs asammdf; costs about 1 s of imports)",
    )
    p.add_argument(
        "--no-reference",
        action="store_true",
        help="skip ref_brake (full braking forked from the trigger)",
    )
    p.set_defaults(func=_run)

    p = subparsers.add_parser("scenarios", help="list the built-in and protocol scenarios")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=_scenarios)

    p = subparsers.add_parser("reproduce", help="the paper's seven runs and a comparison report")
    p.add_argument("--out", metavar="DIR", help="report folder (default results/reproduce)")
    p.add_argument("--json", action="store_true", help="print the comparison rows as JSON")
    p.add_argument(
        "--profile", default="paper", metavar="NAME", help="controller profile (default paper)"
    )
    add_no_fail(p)
    p.set_defaults(func=_reproduce)
