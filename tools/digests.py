"""Digests of a short run of every case: the check that a refactor changes no bit.

    python tools/digests.py [--steps 300] [--threads 1] [--only a,b] [--set k=v ...]
    diff digests_before.txt digests_after.txt

Each case runs ``--steps`` steps at a small resolution (its ``SMALL`` size below) through
:func:`sphsim.runner.run_case`, one thread by default; the digest is the SHA-256 of the final
fluid and wall arrays (x, u, rho, p) in the particles' original order. The digest depends
on the machine's vector width (:mod:`sphsim.compilation`): compare runs on one machine.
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


def digest(case: str, steps: int, threads: int, nx: int | None = None,
           settings: dict | None = None) -> str:
    from sphsim.runner import run_case
    with tempfile.TemporaryDirectory() as d:
        over = ({} if nx is None else {"nx": nx}) | (settings or {})
        sim = run_case(case, d, overrides=over, steps=steps, progress=False,
                       threads=threads, checkpoint_seconds=None)
        st = sim.state
        order = np.argsort(st.extra["id"]) if "id" in st.extra else np.arange(st.n)
        h = hashlib.sha256()
        for a in (st.x, st.u, st.rho, st.p):
            h.update(np.ascontiguousarray(a[order]).tobytes())
        return h.hexdigest()[:16]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--only", default="")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a case parameter for every case (e.g. wall=lj), as sphsim run --set")
    a = p.parse_args(argv)
    from sphsim.config import parse_assignments
    settings = parse_assignments(a.set)
    from sphsim import cases
    names = a.only.split(",") if a.only else cases.names()
    for name in names:
        print(f"{name} {digest(name, a.steps, a.threads, SMALL.get(name), settings)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
