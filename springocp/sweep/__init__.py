"""Sweeps: one base problem file, many ``--set`` overrides, solved on a serial, process-pool or Dask executor.

A sweep is a grid (product or zip) of parameter values over the keys of a problem file, each point the
file with ``--set`` overrides, each with one or more starts (the best kept). Points are planned and
validated here (:func:`plan_sweep`), run by an executor (:mod:`springocp.sweep.executors`) and written
one normal result folder per point, named by a hash of the point's resolved overrides; a re-run skips
finished points (by that hash and the base file's). See ``docs/sweeps.md``.

    from springocp.sweep import SweepSpec, run_sweep, make_executor
    spec = SweepSpec(problem="problems/haddadin_2011_case_a.yaml", fixed={"collocation.intervals": 40},
                     grid={"motor.velocity_max": [0.5, 1.0, 2.0]})
    run = run_sweep(spec, "out/sweep", executor=make_executor("pool", workers=2))
    print(run.rows)
"""

from springocp.sweep.engine import SweepInterrupted, SweepRun, point_state, run_sweep
from springocp.sweep.executors import DaskExecutor, Executor, PoolExecutor, SerialExecutor, make_executor
from springocp.sweep.spec import (
           Plan,
           Point,
           SweepSpec,
           add_cli_grid,
           is_sweep_file,
           parse_values,
           plan_sweep,
           read_sweep_file,
)

__all__ = ["DaskExecutor", "Executor", "Plan", "Point", "PoolExecutor", "SerialExecutor", "SweepInterrupted",
           "SweepRun", "SweepSpec", "add_cli_grid", "is_sweep_file", "make_executor", "parse_values", "plan_sweep",
           "point_state", "read_sweep_file", "run_sweep"]
