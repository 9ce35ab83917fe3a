"""Where a step's time goes: neighbour search, the force and density sweeps, the wall
model, the rest of the integration (drifts, kick, shifting, pressure), and output.

The cavity in its default (most accurate) configuration (or ``--case``, any built-in case at
its defaults but ``--nx``), stepped through the same
:class:`~sphsim.simulation.Simulation` as ``sphsim run`` with a result writer on the case's
output interval. Each part is timed by wrapping the function that does it; "integration" is
the step's time minus the parts inside it. One thread by default (``--threads``); the
model's sweep by default (``--sweep gather`` or ``pair_once``: :attr:`WCSPH.sweep`), with
the pair-once list's builds shown apart (they happen inside the sweeps' time).

    python benchmarks/bench_profile.py [--quick] [--case cavity] [--nx 100] [--steps 2000]
                                       [--threads 1] [--sweep pair_once] [--after 0.05]

``--after T`` first runs the case to simulated time T, untimed, so that the profile is of
the flow in motion (a dam break's column at rest rebuilds its neighbour list rarely; once
it flows, about one step in five).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


class _Timer:
    def __init__(self):
        self.total = {}

    def wrap(self, obj, name, label):
        """Time obj.name under ``label`` (a string, or a function of the call's args)."""
        fn = getattr(obj, name)

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                key = label(a, k) if callable(label) else label
                self.total[key] = self.total.get(key, 0.0) + time.perf_counter() - t0
        setattr(obj, name, timed)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", default="cavity")
    ap.add_argument("--nx", type=int, default=100)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sweep", choices=("gather", "pair_once"), default=None)
    ap.add_argument("--after", type=float, default=0.0,
                    help="simulated time to run, untimed, before profiling (0)")
    a = ap.parse_args(argv)
    if a.quick:
        a.nx, a.steps = 40, 1500
    import numba
    numba.set_num_threads(a.threads)
    from sphsim import model as model_mod, walls
    from sphsim.io import ResultWriter
    from sphsim.runner import configure
    from sphsim.simulation import EveryTime, Simulation

    mod, cfg = configure(a.case, overrides={"nx": a.nx})
    s = mod.build(cfg)
    if a.sweep:
        s.model.sweep = a.sweep
    integ = s.integrator()
    integ.initialize(s.state)
    integ.step(s.state, s.dt)          # compile everything before timing
    if a.after > 0:                    # the flow in motion: run to t = after, untimed
        Simulation(s.model, s.state, dt=s.dt, t_end=a.after, integrator=integ,
                   threads=a.threads).run()
    builds0 = s.model.n_builds
    tm = _Timer()
    tm.wrap(s.model, "_build", "neighbour search")
    # WCSPH._sweep(state, acc=..., drho=..., ...): the sweep with its per-particle factors
    tm.wrap(s.model, "_sweep",
            lambda a, k: "force sweep" if k.get("acc") is not None else "density sweep")
    tm.wrap(walls.AdamiWalls, "update", "wall model")
    tm.wrap(model_mod, "pair_once_list", "pair-once list builds (inside the sweeps)")
    with tempfile.TemporaryDirectory() as tmp:
        writer = ResultWriter(Path(tmp) / "out", case=a.case, dim=s.model.dim, dx=s.model.dx,
                              h=s.model.h, config=cfg, overwrite=True)
        tm.wrap(writer, "write_frame", "output")
        # output at the case's own interval, as a full run writes it
        steps = a.steps
        interval = s.output_interval
        sim = Simulation(s.model, s.state, dt=s.dt, steps=s.state.step + steps,
                         integrator=integ, threads=a.threads)
        sim.add_writer(lambda q: writer.write_frame(q.state), EveryTime(interval))
        t0 = time.perf_counter()
        sim.run()
        total = time.perf_counter() - t0
        writer.close(complete=True)
    inside = sum(v for k, v in tm.total.items() if k != "output" and "inside" not in k)
    parts = dict(tm.total)
    parts["integration (drifts, kick, shifting, pressure)"] = sim.wall_time_stepping - inside
    parts["other (callbacks, sync)"] = total - sim.wall_time_stepping - parts.get("output", 0)
    n = s.state.n
    print(f"{a.case} nx = {a.nx}: {n} particles ({s.state.n_fluid} fluid), {steps} steps, "
          f"{a.threads} thread(s), {total:.2f} s, "
          f"{n * steps / sim.wall_time_stepping / 1e6:.2f} M particle-steps/s stepping, "
          f"{s.model.n_builds - builds0} neighbour builds, {s.model.traversal} sweep"
          + (f", from t = {a.after:g}" if a.after > 0 else ""))
    print(f"{'part':<50}{'seconds':>9}{'share':>8}")
    for k, v in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"{k:<50}{v:>9.3f}{100 * v / total:>7.1f}%")
    return parts


if __name__ == "__main__":
    main()
