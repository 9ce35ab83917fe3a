"""Full-step speed of the solver, one table.

Columns: case, dimension, particles, neighbours per particle (listed in the Verlet list /
inside the kernel support), steps, wall seconds of the stepping alone, set-up + JIT seconds
(reported apart), particle-steps per second (particles × steps / stepping seconds), pair
evaluations per second (pairs inside the support × 2 sweeps per step × steps / stepping
seconds: the force sweep and the density-rate sweep), peak resident memory (and per
particle, above what the interpreter and libraries hold before the case is built), threads,
spread. The steps (at most 600) run in nine blocks (five below 360 steps, one below 200);
the two rates are those of the median block, and the spread is the slowest block's time over
the fastest's, minus one (this host's speed moves by 10–40 % from one second to the next).

Threads: 1, 2, and ``auto`` — the :class:`~sphsim.threads.ThreadTuner` that ``sphsim run``
uses by default, which measures both counts as it goes and keeps the faster (the column
shows the count it ended on).

Each configuration runs in its own process (so that the peak memory is its own, and the
thread count is set before Numba starts), after a warm-up step that compiles everything.

Cases: taylor_green 2D (h = 1.5 dx, Wendland C2: support radius 3 dx) at 10^4, 10^5, 10^6
particles (10^7 with --big), a 3D periodic box at 10^5 (10^6 with --big), and the lid-driven
cavity in its default (most accurate) configuration at nx = 50, 100, 200.

    python benchmarks/bench_solver.py [--quick] [--big] [--threads 1,2] [--cases cavity:50,...]
                                      [--targets host,x86-64-v3,x86-64-v2] [--reps 3]

``--targets``: the same runs compiled for other instruction sets (``NUMBA_CPU_NAME`` in the
child; ``host`` is what sphsim uses: the host's own, with 512-bit vectors on AVX-512,
:mod:`sphsim.compilation`), ``--reps`` rounds of them alternating, the medians printed at
the end — to see what a step depends on: ``x86-64-v3`` is AVX2 (256-bit, vector gathers, no
AVX-512), ``x86-64-v2`` SSE 4.2 (128-bit, no gather instruction), ``x86-64`` SSE2. Each
target compiles its own variants the first time (Numba caches by target).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, resource, sys, time


def peak_rss():
    # this process's peak resident memory: VmHWM (Linux; its own, new at exec) — not
    # ru_maxrss, which Linux carries over an exec from the parent that started it
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
import numba
from sphsim.threads import ThreadTuner
auto = sys.argv[3] == "auto"
tuner = ThreadTuner() if auto else None
if not auto:
    numba.set_num_threads(int(sys.argv[3]))
sys.path.insert(0, sys.argv[4])
import numpy as np
from sphsim.integrators import StormerVerlet
from sphsim.neighbors import find_neighbors
kind, n = sys.argv[1], int(sys.argv[2])
base = peak_rss()  # interpreter + libraries
t0 = time.perf_counter()
sys.path.insert(0, sys.argv[6])
from workloads import build
st, model, dt, shift = build(kind, n)
integ = StormerVerlet(model, shift)
integ.initialize(st)
integ.step(st, dt)
setup = time.perf_counter() - t0
steps = max(5, min(600, int(float(sys.argv[5]) / st.n)))
# blocks of steps: the rate is that of the median block (a host that lends a core away for
# a moment moves a block or two, not the figure); the spread is max/min − 1. Nine blocks
# where there are 360 steps or more (the small cases, whose blocks are shortest and most
# exposed), five from 200 (blocks of at least 40 steps, so that each holds several
# neighbour rebuilds); fewer steps are timed as one block
nblock = 9 if steps >= 360 else 5 if steps >= 200 else 1
per = steps // nblock
steps = per * nblock
block = []
for _ in range(nblock):
    tb = 0.0
    for _ in range(per):
        if tuner is not None:
            tuner.before_step()
        t1 = time.perf_counter()
        integ.step(st, dt)
        dts = time.perf_counter() - t1
        tb += dts
        if tuner is not None:
            tuner.after_step(dts)
    block.append(tb)
secs = sum(block)
med = sorted(block)[nblock // 2]
# the solver's peak, read before the list of pairs inside the support below (a second
# neighbour list, the benchmark's own, not the solver's)
rss = peak_rss()
inside = find_neighbors(st.x, model.kernel.radius(model.h), model.box)
pairs = (inside.n_pairs - st.n) * st.n_fluid / st.n
print(json.dumps(dict(case=kind, dim=st.dim, n=st.n, n_fluid=st.n_fluid, listed=model.neighbors.n_pairs / st.n,
                      inside=inside.n_pairs / st.n - 1, steps=steps, secs=secs, setup=setup,
                      pss=st.n * per / med, pairs=2 * pairs * per / med,
                      spread=max(block) / min(block) - 1 if nblock > 1 else None,
                      rss=rss,
                      base=base,
                      threads=("auto:" + str(tuner.chosen)) if auto else
                      numba.get_num_threads())))
"""


def run(kind, n, threads, work, target="host"):
    src = str(HERE.parent / "src")
    env = dict(os.environ)
    if target != "host":
        env["NUMBA_CPU_NAME"] = target
        env.pop("NUMBA_CPU_FEATURES", None)
    p = subprocess.run([sys.executable, "-c", CHILD, kind, str(n), str(threads), src,
                        str(work), str(HERE)], capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(p.stderr.strip().splitlines()[-1] if p.stderr else "failed")
    return json.loads(p.stdout.strip().splitlines()[-1]) | {"target": target}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--big", action="store_true", help="add 10^7 (2D) and 10^6 (3D)")
    ap.add_argument("--threads", default="1,2,auto",
                    help="comma-separated thread counts; auto = the run's ThreadTuner")
    ap.add_argument("--cases", default="",
                    help="comma-separated kind:n (taylor_green:100000, cavity:100, box3d:100000)")
    ap.add_argument("--targets", default="host",
                    help="comma-separated instruction sets (NUMBA_CPU_NAME), host = sphsim's")
    ap.add_argument("--reps", type=int, default=1, help="rounds over the targets")
    a = ap.parse_args(argv)
    threads = [t.strip() for t in a.threads.split(",")]
    targets = [t.strip() for t in a.targets.split(",")]
    if a.cases:
        plan = [(c.split(":")[0], int(float(c.split(":")[1]))) for c in a.cases.split(",")]
    elif a.quick:
        plan = [("taylor_green", 10_000), ("taylor_green", 100_000), ("box3d", 20_000),
                ("cavity", 50)]
    else:
        plan = [("taylor_green", 10_000), ("taylor_green", 100_000),
                ("taylor_green", 1_000_000), ("box3d", 100_000), ("cavity", 50),
                ("cavity", 100), ("cavity", 200)]
        if a.big:
            plan += [("taylor_green", 10_000_000), ("box3d", 1_000_000)]
    work = 2e7 if not a.quick else 5e6  # particle-steps per measurement
    print(f"{'case':<13}{'dim':>4}{'particles':>11}{'nbrs list/in':>14}{'steps':>7}"
          f"{'step s':>9}{'setup s':>9}{'M p-steps/s':>13}{'M pairs/s':>11}{'RSS MiB':>9}"
          f"{'B/part':>8}{'thr':>8}{'spread':>8}")
    print("(B/part: peak RSS above the interpreter and libraries, per particle)")
    rows = []
    for kind, n, t, target in [(k, n, t, g) for k, n in plan for t in threads
                               for rep in range(a.reps)
                               for g in (targets if rep % 2 == 0 else targets[::-1])]:
        try:
            r = run(kind, n, t, work, target)
        except RuntimeError as e:
            print(f"{kind:<13} n={n} {target}: {e}")
            continue
        r["spec"] = f"{kind}:{n}"
        rows.append(r)
        print(f"{r['case']:<13}{r['dim']:>4}{r['n']:>11,}{r['listed']:>8.1f}/{r['inside']:<5.1f}"
              f"{r['steps']:>7}{r['secs']:>9.2f}{r['setup']:>9.1f}{r['pss'] / 1e6:>13.3f}"
              f"{r['pairs'] / 1e6:>11.1f}{r['rss'] / 2**20:>9.0f}"
              f"{(r['rss'] - r['base']) / r['n']:>8.0f}"
              f"{r['threads']:>8}"
              + (f"{r['spread'] * 100:>7.0f}%" if r["spread"] is not None else f"{'—':>8}")
              + ("" if target == "host" else f"  {target}"), flush=True)
    if len(targets) > 1:
        print("medians over the rounds, M particle-steps/s (and over host):")
        for kind, n in plan:
            for t in threads:
                got = {g: [r["pss"] for r in rows if r["spec"] == f"{kind}:{n}"
                           and r["target"] == g and str(r["threads"]) == t] for g in targets}
                med = {g: statistics.median(v) for g, v in got.items() if v}
                print(f"  {kind} {n} threads {t}: " + ", ".join(
                    f"{g} {v / 1e6:.3f}" + ("" if "host" not in med or g == "host" else
                                            f" ({v / med['host']:.2f})")
                    for g, v in med.items()))
    return rows


if __name__ == "__main__":
    main()
