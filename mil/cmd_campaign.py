"""`mil campaign`: run a campaign (locally or on Dask), report it, export it, re-run one run."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from common.errors import UserError
from mil.campaign.case import Case
from mil.exit_codes import add_no_fail, verdict
from mil.interrupts import hint
from mil.outputs import out_dir, out_file

if TYPE_CHECKING:
    from mil.campaign.spec import Campaign


def make_job(campaign: Campaign) -> Any:
    """The campaign's run function; the FMU is built here, once, before anything is dispatched."""
    from mil.campaign.jobs import FunctionJob, ScenarioJob

    if campaign.runner is not None:
        return FunctionJob(campaign.runner)
    from mil.fmu_notice import ensure_fmu

    return ScenarioJob.for_fmu(ensure_fmu())


def check_cases(campaign: Campaign, job: Any) -> None:
    """Let the job refuse bad overrides up front (every sweep run, each envelope cell's first)."""
    from mil.campaign import envelope

    if campaign.envelope is None:
        cases = campaign.cases()
    else:
        cells = envelope.results(campaign, [])
        cases = [envelope.probe(campaign, k, c) for k, c in enumerate(cells)]
    for case in cases:
        job.check(case)


def make_executor(args: argparse.Namespace, job: Any, time_limit: float) -> Any:
    from mil.campaign.executors import DaskExecutor, LocalExecutor

    if args.scheduler or args.dask_local:
        if args.workers is not None:
            raise UserError("--workers applies to local workers; Dask sizes its own cluster")
        return DaskExecutor(
            job, scheduler=args.scheduler, local_workers=args.dask_local, time_limit=time_limit
        )
    return LocalExecutor(job, workers=args.workers, time_limit=time_limit)


def default_db(campaign: Campaign) -> Path:
    return Path("results") / "campaigns" / f"{campaign.name}.sqlite"


def _load(source: str) -> Campaign:
    """A campaign file, a built-in campaign or an OpenSCENARIO ParameterValueDistribution."""
    if source.lower().endswith(".xosc"):
        from mil.openscenario.distribution import load_distribution

        if not Path(source).is_file():
            raise UserError(f"{source}: no such file")
        return load_distribution(Path(source).resolve())
    from mil.campaign.spec import load_campaign

    return load_campaign(source)


def _with_profile(campaign: Campaign, profile: str) -> Campaign:
    """The campaign under another shipped controller profile, stored as `NAME-PROFILE`."""
    import dataclasses

    from mil.campaign.spec import _with_id
    from mil.controller_files import profile_names

    if profile not in profile_names():
        raise UserError(f"--profile {profile}: unknown; known: {', '.join(profile_names())}")
    return _with_id(
        dataclasses.replace(campaign, name=f"{campaign.name}-{profile}", profile=profile)
    )


def _run(args: argparse.Namespace) -> int:
    from mil import provenance
    from mil.campaign.execute import run_campaign
    from mil.campaign.select import select
    from mil.campaign.store import Store

    for flag, value in (("--workers", args.workers), ("--dask-local", args.dask_local)):
        if value is not None and value < 1:
            raise UserError(f"{flag}: must be >= 1, got {value}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise UserError(f"--time-limit: must be > 0, got {args.time_limit}")
    campaign = _load(args.campaign)
    if args.profile is not None:
        campaign = _with_profile(campaign, args.profile)
    part = None
    if args.where is not None or args.limit is not None:
        if campaign.envelope is not None:
            raise UserError("--where/--limit: an envelope campaign's runs come from its bisection")
        part = select(campaign.cases(), args.where, args.limit)
        if not part:
            raise UserError(f"--where {args.where!r}: selects no run of {campaign.name}")
    time_limit = campaign.time_limit if args.time_limit is None else args.time_limit
    db = out_file(args.db or default_db(campaign), "--db", create_parent=args.db is None)
    store = Store(db)
    store.begin(campaign)
    if args.retry_errors:
        print(f"retrying {store.drop_errors()} runs that ended in an error", file=sys.stderr)
    job = make_job(campaign)
    check_cases(campaign, job)
    fmu = getattr(job, "fmu_path", None)
    extra = {"campaign_id": campaign.campaign_id, "where": args.where, "limit": args.limit}
    store.add_provenance(
        provenance.record(args.argv, profile=campaign.profile, fmu=fmu, extra=extra)
    )

    def stored() -> str:
        return f"{len(store.done_ids())} runs stored in {store.path}; run again to resume"

    with hint(stored), make_executor(args, job, time_limit) as executor:
        summary = run_campaign(campaign, store, executor, job.fmu_hash, cases=part)
    what = "" if part is None else f" (the part --where/--limit chose of {len(campaign.cases())})"
    rate = summary["runs_per_min"]
    speed = "" if rate is None else f"; {summary['executed']} run now, {rate:.1f} runs/min"
    print(
        f"campaign {campaign.campaign_id}: {summary['runs']} runs{what}, {summary['pass']} pass, "
        f"{summary['fail']} fail, {summary['error']} error, "
        f"{summary['worse_than_braking']} worse than braking{speed}; results in {store.path}"
    )
    if summary["error"]:
        print(
            f"{summary['error']} run(s) ended in an error; "
            f"`mil campaign run {args.campaign} --retry-errors"
            f"{'' if args.db is None else ' --db ' + str(args.db)}` runs them again",
            file=sys.stderr,
        )
    store.close()
    return verdict(summary["fail"] == 0 and summary["error"] == 0, args)


def _report(args: argparse.Namespace) -> int:
    from mil import provenance
    from mil.campaign.report import write_report
    from mil.campaign.store import Store

    out = Path(args.out) if args.out else Path(args.db).with_suffix(".html")
    store = Store.existing(args.db)
    out_file(out, "--out")
    write_report(store, out, args.x, args.y)
    campaign = store.campaign()
    provenance.write_beside(out, provenance.record(args.argv, profile=campaign.profile))
    print(out)
    return 0


def _export(args: argparse.Namespace) -> int:
    from mil import provenance
    from mil.campaign.store import Store, export_csv, export_parquet

    if not args.csv and not args.parquet:
        raise UserError("campaign export: give --csv FILE and/or --parquet FILE")
    store = Store.existing(args.db)
    csv = out_file(args.csv, "--csv") if args.csv else None
    parquet = out_file(args.parquet, "--parquet") if args.parquet else None
    rows = store.rows()
    record = provenance.record(args.argv, profile=store.campaign().profile)
    if csv is not None:
        export_csv(rows, csv)
        provenance.write_beside(csv, record)
    if parquet is not None:
        export_parquet(rows, parquet)
        provenance.write_beside(parquet, record)
    return 0


def _rerun(args: argparse.Namespace) -> int:
    from mil.campaign.store import Store

    store = Store.existing(args.db)
    if args.out:
        out_dir(args.out)
    campaign = store.campaign()
    row = store.row(args.run)
    overrides = dict(row.params)
    if campaign.runner is not None:
        from mil.campaign.jobs import FunctionJob

        case = Case(row.run_id, row.sweep, row.scenario, tuple(overrides.items()), campaign.profile)
        kpis = FunctionJob(campaign.runner)(case)
        out = None
    else:
        from mil import provenance
        from mil.fmu_notice import ensure_fmu
        from mil.runner import make_controller, run_scenario
        from mil.scenario import load_scenario

        out = out_dir(
            args.out or Path("results") / "rerun" / f"{campaign.campaign_id}-run{row.run_id}"
        )
        scenario = load_scenario(row.scenario, overrides=overrides)
        controller = make_controller(campaign.profile)
        fmu = ensure_fmu()
        extra = {"campaign_id": campaign.campaign_id, "run_id": row.run_id, "db": str(store.path)}
        rec = provenance.record(
            args.argv, profile=campaign.profile, scenario=scenario, fmu=fmu, extra=extra
        )
        result = run_scenario(
            scenario, fmu_path=fmu, controller=controller, out_dir=out, plots=True, provenance=rec
        )
        kpis = dict(result.kpis)
    if args.json:
        print(json.dumps({"run": row.run_id, "params": overrides, "kpis": kpis, "out": str(out)}))
        return 0
    from mil.cmd_run import summary_lines

    print(f"run {row.run_id} of {campaign.campaign_id} (sweep {row.sweep}, {row.scenario})")
    for path, value in overrides.items():
        print(f"  {path} = {value!r}")
    if out is not None:
        print(summary_lines(kpis))
        print(f"files in {out}")
    else:
        for name, value in kpis.items():
            print(f"  {name}: {value}")
    return 0


def _list(args: argparse.Namespace) -> int:
    from mil.campaign.spec import builtin_names, load_campaign

    for name in builtin_names():
        campaign = load_campaign(name)
        runs = len(campaign.cases()) if campaign.envelope is None else "bisection"
        print(f"{name:12s} {runs!s:>10}  {campaign.description}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("campaign", help="parameter sweeps: run, report, export, rerun")
    sub = p.add_subparsers(dest="campaign_command", required=True)

    r = sub.add_parser("run", help="run a campaign file or built-in campaign (resumes)")
    r.add_argument(
        "campaign",
        metavar="FILE|NAME",
        help="campaign TOML, built-in name, or an OpenSCENARIO ParameterValueDistribution (.xosc)",
    )
    r.add_argument("--db", help="results database (default results/campaigns/NAME.sqlite)")
    r.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    where = r.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler", metavar="ADDR", help="an existing Dask scheduler tcp://HOST:PORT"
    )
    where.add_argument("--dask-local", type=int, metavar="N", help="start a Dask LocalCluster of N")
    r.add_argument(
        "--time-limit", type=float, metavar="S", help="seconds per run (default: file's)"
    )
    r.add_argument("--retry-errors", action="store_true", help="run again the runs that errored")
    r.add_argument(
        "--where",
        metavar="EXPR",
        help="run only the runs whose parameters satisfy EXPR, e.g. 'ego.speed <= 20' "
        "(names: parameter paths, run_id, sweep, scenario)",
    )
    r.add_argument("--limit", type=int, metavar="N", help="run only the first N runs (of --where)")
    r.add_argument(
        "--profile", metavar="NAME", help="controller profile of every run (default: the file's)"
    )
    add_no_fail(r)
    r.set_defaults(func=_run)

    rep = sub.add_parser("report", help="write the campaign's HTML report")
    rep.add_argument("db", metavar="DB")
    rep.add_argument("--out", metavar="FILE", help="HTML file (default: DB with .html)")
    rep.add_argument("--x", metavar="PARAM", help="outcome map x axis (parameter path)")
    rep.add_argument("--y", metavar="PARAM", help="outcome map y axis (parameter path)")
    rep.set_defaults(func=_report)

    e = sub.add_parser("export", help="export the runs as CSV and/or Parquet")
    e.add_argument("db", metavar="DB")
    e.add_argument("--csv", metavar="FILE")
    e.add_argument("--parquet", metavar="FILE", help="needs pyarrow")
    e.set_defaults(func=_export)

    rr = sub.add_parser("rerun", help="re-run one run of a campaign with plots and result files")
    rr.add_argument("db", metavar="DB")
    rr.add_argument("run", type=int, metavar="RUN")
    rr.add_argument("--out", metavar="DIR", help="output folder (default results/rerun/...)")
    rr.add_argument(
        "--json", action="store_true", help="print run, params, KPIs and folder as JSON"
    )
    rr.set_defaults(func=_rerun)

    li = sub.add_parser("list", help="list the built-in campaigns")
    li.set_defaults(func=_list)
