"""``springocp sweep``: the subcommand's arguments and handler (``springocp.cli`` only wires them in).

    springocp sweep FILE [--grid KEY=VALUES ...] [--set KEY=VALUE ...] [--zip] [--starts N] [--start-key KEY]
                         [--metric NAME ...] [--serial | --dask local | --scheduler tcp://host:port]
                         [--workers N] [--retry-failed] [--point-figures] [--no-figure] [--no-verify] [--rebuild]
                         [--split-starts] [--continuation [PASSES]] [--quiet] [--out DIR]

FILE is a sweep file (top-level ``sweep:``) or a problem file (then ``--grid`` gives the grid). Exit
status: 0 every point solved, 1 some point failed (the tables say which), 2 bad input (also: another sweep
is writing to the folder), 130 interrupted by Ctrl-C, 143 by SIGTERM, 129 by SIGHUP (re-run the same command
to resume).
"""

from __future__ import annotations

import argparse
import contextlib
import os
from pathlib import Path

EXIT_OK, EXIT_SOLVER, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``sweep`` subparser's arguments."""
    parser.add_argument("file", help="a sweep file (top-level sweep:) or a problem file")
    parser.add_argument("--grid", action="append", default=[], metavar="KEY.PATH=VALUES",
                        help="a grid parameter: a,b,c | linspace(lo,hi,n) | geomspace(lo,hi,n) | range(a,b[,step]) "
                             "(repeatable; replaces the sweep file's entry of that key)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                        help="a fixed override of every point (repeatable)")
    parser.add_argument("--zip", action="store_true", help="zip the grid parameters (equal lengths) instead of "
                                                           "their product")
    parser.add_argument("--starts", type=int, default=None, metavar="N",
                        help="starts per point (the best is kept); start k sets --start-key to k")
    parser.add_argument("--start-key", default=None, metavar="KEY.PATH",
                        help="the key a start sets (default multistart.seed where the problem has one)")
    parser.add_argument("--metric", action="append", default=[], metavar="NAME",
                        help="a result metric to tabulate and plot (repeatable)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--serial", action="store_true", help="solve in this process, one point after the other")
    where.add_argument("--dask", choices=["local"], default=None,
                       help="run on a Dask LocalCluster of --workers processes")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a running Dask scheduler: tcp://host:8786, or a scheduler file (*.json)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: the cores)")
    parser.add_argument("--retry-failed", action="store_true", help="re-run points that finished unsuccessfully")
    parser.add_argument("--point-figures", action="store_true", help="write each point's PNG figures (slow)")
    parser.add_argument("--no-figure", action="store_true", help="skip sweep.png")
    parser.add_argument("--no-verify", action="store_true",
                        help="skip each point's verification (re-simulation; about the cost of a solve)")
    parser.add_argument("--rebuild", action="store_true",
                        help="build every point's NLP afresh (default: a worker re-solves a compiled solver of the "
                             "same graph)")
    parser.add_argument("--split-starts", action="store_true",
                        help="one task per (point, start): a point's starts spread over the workers")
    parser.add_argument("--continuation", nargs="?", type=int, const=-1, default=None, metavar="PASSES",
                        help="after the starts, re-solve each point from every finished grid neighbour's saved "
                             "solves, while a pass improves some point (at most PASSES, default 3)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--out", default=None, help="output folder (default out/<sweep name>)")


def build_spec(args):
    """The :class:`SweepSpec` of the arguments (a sweep file's, with the command line's additions)."""
    from springocp.problem import ProblemError
    from springocp.sweep.spec import SweepSpec, add_cli_grid, is_sweep_file, read_sweep_file

    path = Path(args.file)
    if not path.exists():
        raise ProblemError(str(path), "file not found")
    if is_sweep_file(path):
        spec = read_sweep_file(path)
    else:
        if not args.grid:
            raise ProblemError("--grid", f"{path} is a problem file: give at least one --grid KEY=VALUES "
                                         "(or a sweep file with a sweep: block)")
        from springocp.sweep.guard import slug

        spec = SweepSpec(problem=path, name=slug(path.stem + "_sweep"))
    add_cli_grid(spec, args.grid, args.set)
    if args.zip:
        spec.mode = "zip"
    if args.starts is not None:
        if args.starts < 1:
            raise ProblemError("--starts", "at least 1")
        spec.starts, spec.start_count = [], args.starts
    if args.start_key is not None:
        spec.start_key = args.start_key
    spec.metrics = list(dict.fromkeys([*spec.metrics, *args.metric]))
    spec.point_figures = spec.point_figures or args.point_figures
    if getattr(args, "no_verify", False):
        spec.verify = False
    if getattr(args, "rebuild", False):
        spec.build_once = False
    if getattr(args, "continuation", None) is not None:
        from springocp.sweep.spec import CONTINUATION_PASSES

        if args.continuation < -1:
            raise ProblemError("--continuation", "a number of passes ≥ 0")
        spec.continuation = CONTINUATION_PASSES if args.continuation == -1 else args.continuation
    if getattr(args, "split_starts", False):
        if spec.point_figures:
            raise ProblemError("--split-starts", "point figures are written by one task per point: drop "
                                                 "--point-figures")
        spec.split_starts = True
    return spec


def run(args) -> int:
    """Handle ``springocp sweep`` (``args.argv``: the command line, for provenance)."""
    import sys

    from springocp.cli import _output_dir
    from springocp.problem import ProblemError, load_problem
    from springocp.solve.nlp import check_solver_options
    from springocp.sweep.engine import SweepInterrupted, run_sweep
    from springocp.sweep.executors import make_executor
    from springocp.sweep.guard import make_dirs, signal_number, slug
    from springocp.sweep.spec import plan_sweep

    check_workers(args.workers, remote=args.scheduler is not None)
    spec = build_spec(args)
    plan = plan_sweep(spec)
    if not plan.points:
        raise ProblemError("--grid", "the sweep has no points")
    check_solver_options(load_problem(plan.problem_path, plan.points[0].overrides).solver)
    out = Path(args.out or Path("out") / (spec.name or slug(plan.problem_path.stem)))
    with contextlib.suppress(OSError):  # 0755 whatever the umask; _output_dir reports what cannot be made
        make_dirs(out)
    out = _output_dir(out)
    kind = "serial" if args.serial else ("dask" if args.dask else "pool")
    executor = make_executor(kind, workers=args.workers, scheduler=args.scheduler)
    try:
        result = run_sweep(plan, out, executor=executor, retry_failed=args.retry_failed,
                           progress=False if args.quiet else None,
                           command=["springocp", *getattr(args, "argv", [])], figure=not args.no_figure)
    except SweepInterrupted as exc:
        r = exc.run
        done = len(plan.points) - r.pending
        _say(f"springocp: sweep interrupted ({_signal_name(exc.signum)}): {done} of {len(plan.points)} points "
             f"finished; tables written to {out}; re-run the same command to resume", sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt as exc:  # before the run started (taking the lock): nothing to tabulate
        _say(f"springocp: sweep interrupted ({_signal_name(signal_number(exc))}) before it started", sys.stderr)
        return 128 + signal_number(exc)
    s = result.summary()
    print(f"sweep {spec.name}: {s['points']} points, {s['solved']} solved now ({s['solves']} solves), "
          f"{s['skipped']} finished before, {s['failed']} failed; {s['wall_s']:.1f} s on {s['executor']}"
          + (f", {s['worker_restarts']} worker restarts" if s.get("worker_restarts") else ""))
    for p in s.get("continuation") or []:
        print(f"  continuation pass {p['pass']}: {p['solves']} solves of {p['links']} neighbour links, "
              f"{p['improved']} points improved")
    print(f"  wrote {out / 'sweep.csv'}, {out / 'sweep.md'}" + ("" if args.no_figure else f", {out / 'sweep.png'}"))
    return EXIT_OK if result.success else EXIT_SOLVER


def check_workers(workers: int | None, remote: bool = False) -> None:
    """``--workers``: at least 1 and, for processes on this machine (not a remote Dask scheduler's), at most
    its cores (``os.cpu_count()``); ProblemError keyed ``--workers`` otherwise."""
    from springocp.problem import ProblemError

    if workers is None:
        return
    if workers < 1:
        raise ProblemError("--workers", "at least 1")
    cores = os.cpu_count() or 1
    if not remote and workers > cores:
        raise ProblemError("--workers", f"{workers} worker processes on {cores} cores: at most {cores}")


def _signal_name(signum: int) -> str:
    import signal

    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def _say(text: str, stream) -> None:
    """Print a line; a closed terminal (SIGHUP) or pipe is no error: the tables are written."""
    try:
        print(text, file=stream, flush=True)
    except (OSError, ValueError):
        pass
