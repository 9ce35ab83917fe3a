"""Two threads against one — or the pair-once sweep against the gather — measured in
alternation inside one process (``main`` returns the rows, which ``make bench`` records).

    python benchmarks/bench_threads.py [--quick] [--pairs 15] [--block-seconds 0.25] [--cases ...]
    python benchmarks/bench_threads.py --sweeps --threads 1 [...]

The question is what two threads give "when the machine gives two cores". On a host whose
speed moves by 10–40 % from one second to the next, and which lends its second core away
now and then, two runs made minutes apart (``bench_solver.py``'s separate processes) compare
different machines. Here one process steps the workload in blocks of about
``--block-seconds`` of one-thread time, alternating one thread and two (which comes first
alternates too), ``--pairs`` times; each adjacent (one, two) pair gives a ratio of their
seconds per step, the slow drift of the host cancelling within the pair. Printed per
workload: the median ratio with its quartiles and range, and each count's median M
particle-steps per second. A pair in which the second core was busy shows as a low ratio;
the median says what two cores give when both are there.

``--sweeps``: the same alternation between the two traversals of
:attr:`sphsim.model.WCSPH.sweep` at one thread count (``--threads``): each pair's ratio is
gather seconds per step over pair-once seconds (the pair-once list's builds included).

Workloads (``benchmarks/workloads.py``): taylor_green 2D at 10^4 and 10^5 particles, the
cavity (default configuration) at nx = 50 and 100, the 3D periodic box at 10^5, the 3D dam
break at nx = 30 (27,000 fluid and 86,778 wall particles). Each is
warmed up on both counts first (compilation and the first neighbour lists excluded).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numba

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from workloads import build  # noqa: E402

from sphsim.integrators import StormerVerlet  # noqa: E402
from sphsim.threads import max_threads, set_threads  # noqa: E402

DEFAULT = ("taylor_green:10000,taylor_green:100000,cavity:50,cavity:100,box3d:100000,"
           "dam_break3d:30")


def _steal_seconds() -> float | None:
    """CPU time the hypervisor took from this guest so far (/proc/stat "steal"), or None."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _block(integ, st, dt, steps: int) -> float:
    t0 = time.perf_counter()
    for _ in range(steps):
        integ.step(st, dt)
    return (time.perf_counter() - t0) / steps


def _threads(model, t):
    set_threads(t)


def _sweep_setter(threads: int):
    def use(model, which):
        set_threads(threads)
        model.sweep = ("gather", "pair_once")[which - 1]
    return use


def measure(kind: str, n: int, pairs: int, block_seconds: float, use=_threads) -> dict:
    """Alternated blocks of the two settings ``use(model, 1)`` and ``use(model, 2)``
    (default: one thread and two); the ratios are setting 1's seconds over setting 2's."""
    st, model, dt, shift = build(kind, n)
    integ = StormerVerlet(model, shift)
    integ.initialize(st)
    for t in (1, 2):            # warm-up: compiles every variant, builds the lists
        use(model, t)
        _block(integ, st, dt, 3)
    use(model, 1)
    per = _block(integ, st, dt, 5)
    steps = max(5, int(block_seconds / per))
    ratios, rate = [], {1: [], 2: []}
    for k in range(pairs):
        secs = {}
        for t in ((1, 2) if k % 2 == 0 else (2, 1)):
            use(model, t)
            secs[t] = _block(integ, st, dt, steps)
            rate[t].append(st.n / secs[t])
        ratios.append(secs[1] / secs[2])
    q = (statistics.quantiles(ratios, n=4, method="inclusive") if len(ratios) > 1
         else ratios * 3)
    return {"kind": kind, "n": st.n, "steps": steps, "pairs": pairs,
            "median": statistics.median(ratios), "q1": q[0], "q3": q[2],
            "lo": min(ratios), "hi": max(ratios),
            "m1": statistics.median(rate[1]) / 1e6, "m2": statistics.median(rate[2]) / 1e6}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=15, help="alternated (1, 2) pairs (15)")
    ap.add_argument("--block-seconds", type=float, default=0.25,
                    help="one-thread seconds per block (0.25)")
    ap.add_argument("--cases", default=DEFAULT,
                    help=f"comma-separated kind:n ({DEFAULT})")
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: 3 pairs of 0.05 s blocks, Taylor–Green 10^4, cavity 50")
    ap.add_argument("--sweeps", action="store_true",
                    help="pair-once sweep against the gather, at --threads threads")
    ap.add_argument("--threads", type=int, default=1, help="with --sweeps (1)")
    a = ap.parse_args(argv)
    if a.quick:
        a.pairs, a.block_seconds, a.cases = 3, 0.05, "taylor_green:10000,cavity:50"
    if a.pairs < 1 or not a.block_seconds > 0:
        ap.error("--pairs must be ≥ 1 and --block-seconds > 0")
    if a.sweeps and not 1 <= a.threads <= max_threads():
        ap.error(f"--threads must lie in 1…{max_threads()}")
    if max_threads() < 2 and not a.sweeps:
        print("bench_threads: Numba sees one core here (NUMBA_NUM_THREADS); nothing to "
              "compare", file=sys.stderr)
        return 1
    try:
        plan = [(c.split(":")[0], int(c.split(":")[1])) for c in a.cases.split(",") if c]
    except (IndexError, ValueError):
        ap.error(f"--cases: expected kind:n,…, got {a.cases!r}")
    what = (f"gather against pair-once on {a.threads} thread(s)" if a.sweeps
            else "two threads against one")
    use = _sweep_setter(a.threads) if a.sweeps else _threads
    lab = ("gather", "pair-once", "gather/pair-once") if a.sweeps else ("1 thr", "2 thr",
                                                                          "2 thr / 1 thr")
    print(f"{what}, {a.pairs} alternated pairs of blocks of about "
          f"{a.block_seconds:g} s; Numba threading layer: ", end="", flush=True)
    rows = []
    steal0, wall0 = _steal_seconds(), time.perf_counter()
    for kind, n in plan:
        try:
            r = measure(kind, n, a.pairs, a.block_seconds, use)
        except ValueError as e:
            print(f"\nbench_threads: {e}", file=sys.stderr)
            return 2
        if not rows:
            print(numba.threading_layer(), flush=True)
        rows.append(r)
        print(f"  {kind:<13}{r['n']:>9,}  {lab[2]}: median {r['median']:.2f}×", flush=True)
    head = (f"{'case':<14}{'particles':>10}{'steps/block':>12}{'median':>11}"
            f"{'quartiles':>13}{'range':>13}{lab[0] + ' M':>13}{lab[1] + ' M':>13}")
    print()
    print(head)
    print("-" * len(head))
    for r in rows:
        quart = f"{r['q1']:.2f}–{r['q3']:.2f}"
        span = f"{r['lo']:.2f}–{r['hi']:.2f}"
        print(f"{r['kind']:<14}{r['n']:>10,}{r['steps']:>12}{r['median']:>10.2f}×"
              f"{quart:>13}{span:>13}{r['m1']:>13.3f}{r['m2']:>13.3f}")
    print("M = median million particle-steps per second over the blocks of that count")
    steal1 = _steal_seconds()
    stolen = None if steal0 is None or steal1 is None else steal1 - steal0
    if stolen is not None:
        print(f"CPU time stolen by the hypervisor meanwhile: {stolen:.2f} s of "
              f"{time.perf_counter() - wall0:.0f} s (/proc/stat)")
    return {"compare": what, "labels": list(lab), "rows": rows, "stolen_s": stolen,
            "seconds": time.perf_counter() - wall0}


if __name__ == "__main__":
    status = main()
    sys.exit(status if isinstance(status, int) else 0)
