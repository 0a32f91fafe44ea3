"""Command-line tools: ``uuv-sim run|study|campaign`` (offline runner) and ``uuv-bag info|metrics|plot`` (any run
directory).

Three layers, as evo does it: the parsers (one per tool, a subparser per command), a thin ``run_*(args)``
per command returning an exit code, and the numerics in the library modules. :func:`sim_main` and
:func:`bag_main` turn our own errors (:class:`UUVError`) into one ``error: ...`` line on stderr and exit
code 2; anything else keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from uuv_common.errors import UUVError

__all__ = ["bag_main", "bag_parser", "sim_main", "sim_parser"]

EXIT_OK = 0
EXIT_ERROR = 2
EXIT_STOPPED = 3  # `uuv-sim run`: the run directory is complete, but a runtime guard stopped the run early
_PROGRESS_EVERY = 1000  # steps between progress-bar updates

# --------------------------------------------------------------------------------------------------------
# parsers


def _common() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    return parent


def sim_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = argparse.ArgumentParser(prog="uuv-sim", description="Offline runner of the UUV output-feedback SIL stack.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("run", parents=[common], help="simulate a scenario and write a run directory",
                       description="Simulate SCENARIO and write OUT/run.yaml, bag/, metrics.json, figures/. Exit "
                       "codes: 0 completed; 2 rejected (scenario or OUT; nothing written); 3 a runtime guard "
                       "(pitch guard, divergence detector) stopped the run: OUT is complete, the reason in it.")
    p.add_argument("scenario", type=Path, metavar="SCENARIO.yaml")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="run directory to create")
    p.add_argument("--duration", type=float, metavar="S", help="override sim.duration (s)")
    p.add_argument("--seed", type=int, metavar="N", help="override the seed of the perturbation draw")
    p.add_argument("--overwrite", action="store_true", help="replace an existing DIR")
    p.add_argument("--no-figures", action="store_true", help="skip figures/")
    p.set_defaults(func=run_sim)
    p = sub.add_parser("study", parents=[common], help="run the reproduction study of docs/reproduction.md",
                       description="Run the study groups (paper, filter, alpha, step, perturbation, observer) "
                                   "and print their markdown tables.")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="where the <group>.json files go")
    p.add_argument("--jobs", type=int, default=2, metavar="N", help="parallel processes (default 2)")
    p.add_argument("--only", nargs="+", metavar="GROUP", help="run only these groups")
    p.add_argument("--tables", action="store_true", help="only print the tables of an earlier study in DIR")
    p.set_defaults(func=run_study)
    p = sub.add_parser("campaign", parents=[common], help="run (or resume) a Monte Carlo robustness campaign",
                       description="Run the perturbation draws x currents x gain variants of CAMPAIGN.yaml in "
                                   "batches and write DIR/runs.csv, summary.json, figures/ and worst/ (full run "
                                   "directories of the worst k runs). Rerunning with the same DIR resumes.")
    p.add_argument("campaign", type=Path, metavar="CAMPAIGN.yaml")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="campaign directory (created or resumed)")
    p.add_argument("--jobs", type=int, metavar="N", help="local worker processes (default: every core)")
    p.add_argument("--cluster", metavar="ADDRESS", help="run on the Dask distributed scheduler at ADDRESS "
                   "(tcp://HOST:PORT) instead of local processes")
    p.add_argument("--draws", type=int, metavar="N", help="override the campaign's number of draws")
    p.add_argument("--duration", type=float, metavar="S", help="override the campaign's duration (s)")
    p.add_argument("--no-figures", action="store_true", help="skip figures/")
    p.add_argument("--tables", action="store_true", help="then print the markdown tables of DIR (per group: worst "
                   "case and percentiles next to the paper's bounds, failures and the coefficients that drive them)")
    p.set_defaults(func=run_campaign_cmd)
    return parser


def bag_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = argparse.ArgumentParser(prog="uuv-bag", description="Inspect, evaluate and plot a run directory's bag.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("info", parents=[common], help="topics, counts, stamps and the scenario of a run")
    p.add_argument("dir", type=Path, metavar="DIR", help="run directory (or bag directory)")
    p.add_argument("--scan", action="store_true", help="also read every message and report missing steps")
    p.set_defaults(func=run_info)
    p = sub.add_parser("metrics", parents=[common], help="recompute metrics.json from the bag")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("--window", type=float, nargs=2, metavar=("START", "END"), help="steady-state window (s)")
    p.add_argument("--case", choices=("no_current", "current"), help="paper scenario to compare with "
                   "(default: from run.yaml's current speed)")
    p.set_defaults(func=run_metrics)
    p = sub.add_parser("plot", parents=[common], help="write figures/ (Figs. 2-8) from the bag")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("--out", type=Path, metavar="FIGDIR", help="figure directory (default DIR/figures)")
    p.set_defaults(func=run_plot)
    p = sub.add_parser("recover", parents=[common], help="recover the bag of a run whose recorder died before "
                       "finalizing it, then finish the run directory (run.yaml, metrics.json, figures/)")
    p.add_argument("dir", type=Path, metavar="DIR", help="run directory")
    p.add_argument("--no-figures", action="store_true", help="skip figures/")
    p.set_defaults(func=run_recover)
    return parser


# --------------------------------------------------------------------------------------------------------
# commands


def _say(args: argparse.Namespace, text: str) -> None:
    if not getattr(args, "quiet", False):
        print(text)


def _progress(total: int, quiet: bool) -> tuple[Callable[[int], None], Callable[[], None]]:
    """A progress callback updating a tqdm bar every ``_PROGRESS_EVERY`` steps, and its closer."""
    from tqdm import tqdm  # type: ignore[import-untyped]

    bar = tqdm(total=total, unit="step", unit_scale=True, mininterval=0.5, dynamic_ncols=True,
               disable=quiet or not sys.stderr.isatty(), file=sys.stderr)
    done = [0]

    def update(k: int) -> None:
        if (k + 1) % _PROGRESS_EVERY == 0:
            bar.update(k + 1 - done[0])
            done[0] = k + 1

    def close() -> None:
        bar.close()

    return update, close


def run_sim(args: argparse.Namespace) -> int:
    from uuv_common.config import load_scenario
    from uuv_sim.rundir import check_out, write_run_dir
    from uuv_sim.setup_run import build_setup
    from uuv_sim.simulate import simulate

    overrides: dict[str, Any] = {}
    if args.duration is not None:
        overrides["sim.duration"] = args.duration
    if args.seed is not None:
        overrides["seed"] = args.seed
    scenario = load_scenario(args.scenario, overrides=overrides)
    check_out(args.out, overwrite=args.overwrite)
    setup = build_setup(scenario, source=str(args.scenario))
    update, close = _progress(setup.n_steps, args.quiet)
    t0 = time.perf_counter()
    try:
        result = simulate(setup, progress=update)
    finally:
        close()
    wall = time.perf_counter() - t0
    steps = len(result.record)
    sim_s = steps * setup.dt
    status = "completed" if result.completed else f"STOPPED: {result.stop_reason}"
    _say(args, f"simulated {steps} steps ({sim_s:g} s sim) in {wall:.2f} s: {steps / max(wall, 1e-9):,.0f} steps/s, "
               f"real-time factor {sim_s / max(wall, 1e-9):,.1f}x; {status}")
    t1 = time.perf_counter()
    rd = write_run_dir(args.out, setup, result, overwrite=args.overwrite, figures=not args.no_figures,
                       wall_time_s=wall)
    _say(args, f"wrote {rd.root} in {time.perf_counter() - t1:.2f} s")
    _say(args, f"  run.yaml:     {rd.run_yaml}")
    _say(args, f"  bag:          {rd.bag} ({sum(rd.counts.values())} messages)")
    _say(args, f"  metrics.json: {rd.metrics_json} ({_summary_line(rd.metrics)})")
    if rd.figures:
        _say(args, f"  figures:      {rd.root / 'figures'} ({len(rd.figures)} PNGs)")
    return EXIT_OK if result.completed else EXIT_STOPPED


def run_study(args: argparse.Namespace) -> int:
    from uuv_sim.study import study_main

    return study_main(args.out, jobs=args.jobs, only=args.only, tables_only=args.tables)


def run_campaign_cmd(args: argparse.Namespace) -> int:
    from uuv_sim.campaign import run_campaign

    overrides: dict[str, Any] = {}
    if args.draws is not None:
        overrides["draws"] = args.draws
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.jobs is not None and args.jobs < 1:
        raise UUVError(f"--jobs {args.jobs}: expected a number of processes >= 1")
    res = run_campaign(args.campaign, args.out, jobs=args.jobs, cluster=args.cluster, overrides=overrides,
                       figures=not args.no_figures, quiet=args.quiet)
    rate = f", {res.run_steps_per_s:,.0f} run-steps/s" if res.run_steps_per_s else ""
    _say(args, f"campaign: {res.runs} runs ({res.ran_now} run now{rate}), {res.failed} stopped early; "
               f"wrote {res.out}/runs.csv, summary.json" + ("" if args.no_figures else ", figures/")
               + (", worst/" if res.summary["worst"] else "") + f" in {res.wall_s:.1f} s")
    for g, s in res.summary["groups"].items():
        ratio = s["bound_ratio"]["worst"]
        _say(args, f"  {g}: {s['completed']}/{s['runs']} completed, {s['runs_meeting_every_bound']} within every "
                   f"paper bound, worst bound ratio {'-' if ratio is None else f'{ratio:.3g}'}"
                   + (f"; failures: {s['failure_reasons']}" if s["failed"] else ""))
    if args.tables:
        from uuv_sim.campaign import failure_drivers, markdown_tables, read_table

        rows = read_table(res.out / "runs.csv")
        print(markdown_tables(res.summary, rows))
        drivers = failure_drivers(rows)
        if drivers:
            print("| coefficient | mean d, stopped runs | mean d, completed runs | correlation with stopping |")
            print("|---|---|---|---|")
            for name, ds, dc, r in drivers:
                print(f"| {name} | {ds:+.3f} | {dc:+.3f} | {r:+.2f} |")
    return EXIT_OK


def _stamp(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d} s"


def run_info(args: argparse.Namespace) -> int:
    from rosbags.highlevel import AnyReader, AnyReaderError

    from uuv_sim.bag import TOPICS, BagError, bag_dir, load_bag
    from uuv_sim.rundir import read_run_yaml

    bpath = bag_dir(args.dir)
    if not bpath.exists():
        raise BagError(f"{bpath}: no such bag directory")
    try:
        with AnyReader([bpath]) as reader:
            topics = {name: (info.msgtype or "(mixed)", info.msgcount) for name, info in reader.topics.items()}
            count = reader.message_count
            start, end = (reader.start_time, reader.end_time - 1) if count else (0, 0)
    except AnyReaderError as err:
        raise BagError(f"{bpath}: cannot read bag: {err}") from err
    lines = [f"bag:       {bpath}", f"messages:  {count}",
             f"start:     {_stamp(start)}", f"end:       {_stamp(end)}", f"duration:  {(end - start) * 1e-9:.3f} s",
             "topics:"]
    for name in [*TOPICS, *sorted(set(topics) - set(TOPICS))]:
        msgtype, n = topics.get(name, ("(absent)", 0))
        mark = "" if name in TOPICS else "  (not a run topic)"
        if name in TOPICS and name in topics and msgtype != TOPICS[name]:
            mark = f"  (expected {TOPICS[name]})"
        lines.append(f"  {name:<26} {msgtype:<45} {n:>9}{mark}")
    if args.scan:
        contents = load_bag(bpath)
        lines.append(f"aligned steps: {len(contents.record)}")
        lines.extend("  " + line for line in contents.report().splitlines())
    meta = read_run_yaml(args.dir)
    if meta is None:
        lines.append("run.yaml:  (none)")
    else:
        lines.extend(_scenario_summary(meta))
    print("\n".join(lines))
    return EXIT_OK


def _scenario_summary(meta: dict[str, Any]) -> list[str]:
    sc = meta.get("scenario") or {}
    res = meta.get("resolved") or {}
    run = meta.get("run") or {}
    sim = sc.get("sim") or {}
    pert = sc.get("perturbation") or {}
    cur = sc.get("current") or {}
    ref = sc.get("reference") or {}
    delta = res.get("delta") or {}
    dmax = max((abs(v) for v in delta.values()), default=0.0)
    status = "completed" if run.get("completed") else f"stopped: {run.get('stop_reason', '?')}"
    sw = meta.get("software") or {}
    git = sw.get("git") or {}
    return [
        "scenario:",
        f"  name:         {sc.get('name', '?')}  ({sc.get('description', '')})",
        f"  seed:         {sc.get('seed', '?')}",
        (f"  perturbation: {pert.get('mode', '?')} (bound {pert.get('bound', '?')}), "
         f"{len(delta)} coefficients drawn, max |d| = {dmax:.3f}"),
        (f"  current:      {cur.get('speed', 0)} m/s at {cur.get('direction_deg', 0)} deg "
         f"-> paper case {res.get('paper_case', '?')}"),
        f"  reference:    {ref.get('type', '?')}",
        (f"  step:         {sim.get('dt', '?')} s ({sim.get('integrator', '?')} x{sim.get('substeps', '?')}), "
         f"duration {sim.get('duration', '?')} s"),
        f"  run:          {run.get('steps_recorded', '?')} steps, {status}",
        f"  software:     python {sw.get('python', '?')}, numpy {sw.get('numpy', '?')}, "
        f"rosbags {sw.get('rosbags', '?')}, git {str(git.get('commit') or '?')[:12]}"
        + (" (dirty)" if git.get("dirty") else ""),
    ]


def _summary_line(metrics: dict[str, Any]) -> str:
    s = metrics["summary"]
    text = f"{s['met']}/{s['compared']} paper bounds met"
    if s["failed"]:
        text += f"; not met: {', '.join(s['failed'])}"
    return text


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def metrics_table(metrics: dict[str, Any]) -> str:
    """The metrics as a fixed-width table: quantity, unit, max|.|, RMS, min, max, paper bound, meets."""
    w = metrics["window"]
    lines = [
        f"paper case: {metrics['paper_case']}; window {w['start_s']:g} .. {w['end_s']:g} s ({w['steps']} steps)",
        f"{'quantity':<12} {'unit':<6} {'max|.|':>10} {'rms':>10} {'min':>10} {'max':>10}  {'paper':<14} meets",
    ]
    for name, q in metrics["quantities"].items():
        b = q["paper"]
        bound = (f"<= {b['abs_max']:g}" if "abs_max" in b else f"[{b['min']:g}, {b['max']:g}]" if "min" in b
                 else "(text)")
        meets = {True: "yes", False: "NO", None: "-"}[q["meets"]]
        if not q["counted"]:
            meets += " (info)"
        lines.append(f"{name:<12} {q['unit']:<6} {_fmt(q['max_abs']):>10} {_fmt(q['rms']):>10} {_fmt(q['min']):>10} "
                     f"{_fmt(q['max']):>10}  {bound:<14} {meets}")
    lines.append(_summary_line(metrics))
    lines.extend(f"warning: {m}" for m in metrics["warnings"])
    return "\n".join(lines)


def run_metrics(args: argparse.Namespace) -> int:
    from uuv_sim.bag import load_bag
    from uuv_sim.metrics import compute_metrics
    from uuv_sim.rundir import metrics_options, read_run_yaml, write_json_atomic

    meta = read_run_yaml(args.dir)
    window, case, completed, stop_reason = metrics_options(meta)
    if meta is None:
        print(f"warning: {args.dir}: no run.yaml; using window {window[0]:g} s .. end and the "
              f"{args.case or case} case", file=sys.stderr)
    if args.window is not None:
        window = (args.window[0], args.window[1])
    contents = load_bag(args.dir)
    metrics = compute_metrics(contents.record, window=window, paper_case=args.case or case,
                              completed=completed, stop_reason=stop_reason)
    out = Path(args.dir) / "metrics.json"
    write_json_atomic(out, metrics)
    _say(args, metrics_table(metrics))
    _say(args, f"wrote {out}")
    return EXIT_OK


def run_plot(args: argparse.Namespace) -> int:
    from uuv_sim.bag import load_bag
    from uuv_sim.plots import make_figures
    from uuv_sim.rundir import read_run_yaml

    meta = read_run_yaml(args.dir) or {}
    title = str((meta.get("scenario") or {}).get("name", Path(args.dir).resolve().name))
    record = load_bag(args.dir).record
    paths = make_figures(record, args.out or Path(args.dir) / "figures", title=title)
    _say(args, f"wrote {len(paths)} figures to {paths[0].parent if paths else args.out}")
    return EXIT_OK


# --------------------------------------------------------------------------------------------------------
# entry points


def run_recover(args: argparse.Namespace) -> int:
    from uuv_sim.recover import recover_run_dir

    rec = recover_run_dir(args.dir, figures=not args.no_figures)
    _say(args, f"recovered {rec.report()}")
    _say(args, f"the damaged bag is kept as {Path(args.dir) / 'bag.unfinalized'}; run.yaml, metrics.json and "
               "figures/ are written from the recovered bag")
    return 0


def _one_line(err: BaseException) -> str:
    return "; ".join(part.strip() for part in str(err).splitlines() if part.strip()) or type(err).__name__


def _main(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except UUVError as err:
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def sim_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uuv-sim``; returns the exit code."""
    return _main(sim_parser(), argv)


def bag_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uuv-bag``; returns the exit code."""
    return _main(bag_parser(), argv)
