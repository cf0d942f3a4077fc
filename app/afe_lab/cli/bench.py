"""``afe-lab bench``: the simulator's speed on one scenario (time per step, real-time
factor), or with ``--clients`` the lab server's under N simulated browsers."""

from __future__ import annotations

import argparse
import time


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``bench`` sub-command and its options."""
    p = commands.add_parser("bench", help="measure the simulator's speed")
    p.add_argument("scenario", nargs="?", default="paper-sim1")
    p.add_argument("--set", action="append", metavar="KEY=VALUE")
    p.add_argument("--clients", type=int, nargs="*", default=None,
                   help="benchmark the lab server with N simulated clients (e.g. 1 10 30)")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of a server bench")
    p.add_argument("--processes", type=int, default=None,
                   help="lab processes of a server bench (default: as afe-lab serve)")
    p.add_argument("--controller", metavar="FILE.py[:CLASS]",
                   help="time a Python controller (or observer) instead of the built-in law")
    p.add_argument("--heavy", type=int, default=0, metavar="K",
                   help="of the --clients, K run the heaviest setting the lab allows; the "
                        "table reports the others")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """Print the figures of one timed run (compilation and start-up not timed)."""
    if args.clients:
        from ..server.bench import run_bench

        run_bench(args.clients, args.seconds, args.processes, args.heavy)
        return 0
    from ..config.values import parse_override
    from ..simulation import Simulation

    if args.controller:
        from ..exercises.bench import bench_controller

        bench_controller(args.scenario, args.controller,
                         dict(parse_override(text) for text in args.set or []))
        return 0
    sim = Simulation(args.scenario, dict(parse_override(text) for text in args.set or []))
    sim.step(10)  # compilation and start-up are not timed
    sim.reset()
    steps = int(round(sim.duration / sim.dt))
    start = time.perf_counter()
    cpu0 = time.process_time()
    sim.run()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu0
    print(f"scenario          {sim.scenario.name} ({sim.definition.name}), "
          f"control = {sim.scenario.get('sim.control')}")
    print(f"simulated         {sim.t:.3f} s in {steps} steps of {sim.dt * 1e3:g} ms "
          f"({sim.state.status})")
    print(f"wall time         {wall:.3f} s  (CPU {cpu:.3f} s)")
    print(f"time per step     {wall / steps * 1e6:.1f} µs")
    print(f"real-time factor  {sim.t / wall:.1f}x   (target >= 20x)")
    return 0
