"""The browser lab (``afe-lab serve``): viser app, per-student sessions, live plots.

Modules, one job each, from the top:

* :mod:`.launch` — ``serve``: one lab process, or several behind one URL;
* :mod:`.multi` — several lab processes behind one URL, supervised (restarted when they
  die, skipped when they hang); :mod:`.front` — the redirecting front on the lab's port;
* :mod:`.lab` — one lab server: life cycle, clients, share-tunnel refusal (``LabServer``,
  ``start_server``); :mod:`.warmup` — what is ready before the first client;
* :mod:`.access` — who may connect (origin, host, the launch's keys, roles; pure);
  :mod:`.gate` — the lab's door (the policy, "the lab is full", the message guard);
  :mod:`.limits` — what one student may cost (step, steps/s, CPU budget, trace, uploads);
* :mod:`.lessons` — the lesson and robot menus (client values are names, never paths);
* :mod:`.view` — one session drawn on one target, and the publisher thread;
* :mod:`.gui` — the control panel; :mod:`.controls` — what the controls are (pure);
* :mod:`.scene` — robot, wall, arrows, trails, camera; :mod:`.plots` — uPlot charts;
* :mod:`.condition` — the gain condition (12) indicator; :mod:`.export` — downloads/uploads;
* :mod:`.stepper` — the loop that steps every session in real time;
* :mod:`.session` — one student's live simulation and its state (no viser: tested headless);
  :mod:`.frame` — what the publisher draws from it;
* :mod:`.console` — the banner and the log lines; :mod:`._viser_compat` — the one seam to
  viser's private internals (the fast paths, pinned and logged, and the gate at every
  handshake); :mod:`.fast_paths` — their report;
* :mod:`.bench` — ``afe-lab bench --clients N``;
* :mod:`.app` — the old import path of ``serve``, ``start_server``, ``LabServer``.
"""

from .lab import LabServer, start_server
from .launch import serve
from .session import LabSession
from .stepper import Stepper

__all__ = ["LabServer", "LabSession", "Stepper", "serve", "start_server"]
