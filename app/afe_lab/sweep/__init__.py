"""Sweeps: a grid of settings simulated in parallel, on one machine or a Dask cluster.

``afe-lab sweep paper-sim1 --grid gains.K_F=1e-3:1e-1:10:log --grid
environment.stiffness=300:3e4:10:log --out maps/kf-ke`` runs every point of the grid
(the product of the ``--grid`` axes) and writes

* ``DIR/results.csv``: one row per point: the grid keys (columns named exactly as the
  keys), ``status`` (completed | diverged | error), ``t_end``, ``message``, the paper's
  sufficient condition (12) at that point (``cond12_satisfied``; ``cond12_margin`` =
  K_p / required K_p, the smallest over the force axes; ``cond12_required``), then the
  summary metrics (``force_rms_error``, ``estimate_rms_error``, ...).  Rows are written
  as they finish (flushed), and the file is rewritten in grid order at the end;
* ``DIR/map.html``: a standalone plotly heatmap of one metric (``--metric``) over the
  first two grid keys (a slider walks the other keys), diverged points marked, the
  simulated stability boundary and the boundary of condition (12) drawn;
* ``DIR/sweep.json``: what was swept (scenario, overrides, grid), for ``--resume``.

A grid axis is ``KEY=START:STOP:N`` (linear), ``KEY=START:STOP:N:log`` (geometric) or
``KEY=A,B,C`` (a list of values, any type, e.g. ``controller.force_update=derived,printed``).

Executors: ``local`` (default) is a process pool (``concurrent.futures`` with the
forkserver start method; spawn where there is no forkserver): each worker loads the
compiled kernel from numba's cache once, at start-up; the parent compiles it first, so
the workers never compile.  ``dask`` runs the points on a Dask cluster:
``--scheduler tcp://host:8786`` names a running scheduler (every worker needs afe-lab
installed), and without it a ``LocalCluster`` of ``--workers`` single-threaded worker
processes starts.  Each point is one deterministic run, so the rows are identical
whichever executor and however many workers.

A diverged run is a result (status ``diverged``), and a point whose run raises is
recorded as ``error`` with the message: neither stops the sweep.  Ctrl-C (or SIGTERM)
stops the sweep, keeps every finished row and writes the map of what is done; ``--resume``
completes it without redoing finished points (completed and diverged rows are kept,
keyed by their grid values; error rows are run again).

Python API::

    import afe_lab.sweep
    rows = afe_lab.sweep.sweep("paper-sim1", {"gains.K_F": [2e-3, 4e-3, 8e-3]},
                               overrides={"sim.duration": 5}, workers=2)
    rows = afe_lab.sweep.sweep("paper-sim1", ["gains.K_F=1e-3:1e-1:10:log"], out="maps/kf")
    afe_lab.sweep.bench(points=24, workers=(1, 2))   # points per minute and the speed-up
    rows = afe_lab.sweep.read_results("maps/kf/results.csv")

As with any process pool, a script that calls :func:`sweep` must do it under
``if __name__ == "__main__":`` (the workers import the script's main module).

The modules, in the order a sweep uses them: :mod:`.grid` (axes and their product),
:mod:`.run` (:func:`sweep`), :mod:`.point` (one point's run and row), :mod:`.executors`
(process pool, Dask), :mod:`.results` (results.csv and sweep.json), :mod:`.progress`
(the terminal line), :mod:`.throughput` (``--bench``); the map is
:mod:`afe_lab.report.sweep_map`.
"""

from .grid import Axis, parse_grid
from .results import read_results
from .run import sweep
from .throughput import bench

__all__ = ["Axis", "bench", "parse_grid", "read_results", "sweep"]
