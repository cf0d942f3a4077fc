"""The browser lab (``afe-lab serve``): viser app, per-student sessions, live plots.

Modules, one job each:

* :mod:`.app` — server life cycle, share-tunnel refusal, banner (``serve``, ``start_server``);
* :mod:`.session` — one student's live simulation and its state (no viser: tested headless);
* :mod:`.stepper` — the loop that steps every session in real time;
* :mod:`.view` — one session drawn on one target, and the publisher thread;
* :mod:`.gui` — the control panel; :mod:`.controls` — what the controls are (pure);
* :mod:`.scene` — robot, wall, arrows, trails, camera; :mod:`.plots` — uPlot charts;
* :mod:`.condition` — the gain condition (12) indicator; :mod:`.export` — downloads/uploads;
* :mod:`.bench` — ``afe-lab bench --clients N``.
"""

from .app import LabServer, serve, start_server
from .session import LabSession
from .stepper import Stepper

__all__ = ["LabServer", "LabSession", "Stepper", "serve", "start_server"]
