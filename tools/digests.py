"""Digests of a short run of every case: the check that a refactor changes no bit.

    python tools/digests.py [--steps 300] [--threads 1] [--only a,b] [--set k=v ...] [--sweep S]
    diff digests_before.txt digests_after.txt
    python tools/digests.py --compare-sweeps     # gather against pair-once, per case

Each case runs ``--steps`` steps at a small resolution (its ``SMALL`` size below) through
:func:`sphsim.runner.run_case`, one thread by default; the digest is the SHA-256 of the final
fluid and wall arrays (x, u, rho, p) in the particles' original order. The digest depends
on the machine's vector width (:mod:`sphsim.compilation`): compare runs on one machine.

``--sweep`` picks the sweeps' pair traversal (``sphsim run --sweep``; default ``auto``).
``--compare-sweeps`` runs every case with the gather sweep on one thread and the pair-once
sweep on one and on two threads instead, and prints the three digests (the pair-once ones
equal) and the largest difference between the two sweeps' final arrays, relative to each
array's largest entry (positions: to the largest coordinate); the two differ at round-off.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile

import numpy as np

# small sizes: every case in seconds, with walls, free surfaces and periodic axes all seen
SMALL = {"cavity": 20, "poiseuille": 10, "couette": 10, "hydrostatic": 12,
         "taylor_green": 16, "dam_break": 12, "hydrostatic3d": 6, "dam_break3d": 6,
         "cavity3d": 8, "taylor_green3d": 8, "elliptical_drop": 10, "standing_wave": 10}


def final_state(case: str, steps: int, threads: int, nx: int | None = None,
                settings: dict | None = None, sweep: str = "auto") -> list:
    """The arrays (x, u, rho, p) after ``steps`` steps, in the particles' original order."""
    from sphsim.runner import run_case
    with tempfile.TemporaryDirectory() as d:
        over = ({} if nx is None else {"nx": nx}) | (settings or {})
        sim = run_case(case, d, overrides=over, steps=steps, progress=False,
                       threads=threads, checkpoint_seconds=None, sweep=sweep)
        st = sim.state
        order = np.argsort(st.extra["id"]) if "id" in st.extra else np.arange(st.n)
        return [np.ascontiguousarray(a[order]) for a in (st.x, st.u, st.rho, st.p)]


def digest(case: str, steps: int, threads: int, nx: int | None = None,
           settings: dict | None = None, sweep: str = "auto") -> str:
    return _digest(final_state(case, steps, threads, nx, settings, sweep))


def _digest(arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def sweep_differences(case: str, steps: int, nx: int | None = None,
                      settings: dict | None = None) -> dict:
    """The gather run on one thread, the pair-once run on one and on two: their digests,
    and max |pair-once − gather| / max |gather| of x, u, rho, p after ``steps`` steps."""
    ref = final_state(case, steps, 1, nx, settings, "gather")
    one = final_state(case, steps, 1, nx, settings, "pair_once")
    two = final_state(case, steps, 2, nx, settings, "pair_once")
    return {"gather": _digest(ref), "pair_once_1": _digest(one), "pair_once_2": _digest(two),
            "diff": [float(np.abs(b - a).max() / np.abs(a).max()) for a, b in zip(ref, one)]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--only", default="")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a case parameter for every case (e.g. wall=lj), as sphsim run --set")
    p.add_argument("--sweep", default="auto", choices=("auto", "gather", "pair_once"))
    p.add_argument("--compare-sweeps", action="store_true")
    a = p.parse_args(argv)
    from sphsim.config import parse_assignments
    settings = parse_assignments(a.set)
    from sphsim import cases
    names = a.only.split(",") if a.only else cases.names()
    if a.compare_sweeps:
        print(f"{'case':<16}{'gather, 1 thread':>18}{'pair-once, 1':>18}{'pair-once, 2':>18}"
              f"{'x':>9}{'u':>9}{'rho':>9}{'p':>9}  (digests; pair-once − gather relative "
              f"after {a.steps} steps)")
    for name in names:
        if a.compare_sweeps:
            r = sweep_differences(name, a.steps, SMALL.get(name), settings)
            print(f"{name:<16}{r['gather']:>18}{r['pair_once_1']:>18}{r['pair_once_2']:>18}"
                  + "".join(f"{v:>9.1e}" for v in r["diff"]), flush=True)
        else:
            print(f"{name} {digest(name, a.steps, a.threads, SMALL.get(name), settings, a.sweep)}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
