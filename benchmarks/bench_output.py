"""The cost of a run's output, per frame: the frame file and the rewrites of the index.

    python benchmarks/bench_output.py [--quick] [--frames 1000] [--particles 600] [--repeats 2]

Writes ``--frames`` frames of ``--particles`` 2D particles with
:class:`sphsim.io.ResultWriter` (fsync on, into a temporary directory) twice a repeat,
alternating: with the index rewritten after every frame (``list_every = 0``) and at most
once a second (``list_every = 1``, what ``sphsim run`` uses). A rewrite lists every frame so
far, so the first way costs O(frames²) over a run; the frame files themselves are the
same either way. Prints the seconds of each run and their medians; ``main`` returns them
(what ``make bench`` records). ``--quick``: 100 frames.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from sphsim.io import ResultWriter  # noqa: E402
from sphsim.state import ParticleState  # noqa: E402


def run(frames: int, n: int, list_every: float) -> float:
    rng = np.random.default_rng(0)
    s = ParticleState(x=rng.random((n, 2)), u=np.zeros((n, 2)), m=np.ones(n),
                      rho=np.ones(n), p=np.zeros(n), kind=np.zeros(n, np.int8))
    with tempfile.TemporaryDirectory(prefix="bench_output_") as d:
        w = ResultWriter(Path(d) / "out", case="bench", dim=2, dx=0.1, h=0.15, config={},
                         list_every=list_every)
        t0 = time.perf_counter()
        for i in range(frames):
            s.time, s.step = 0.01 * i, i
            w.write_frame(s)
        w.close()
        return time.perf_counter() - t0


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100 frames")
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--particles", type=int, default=600)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args(argv)
    if a.quick:
        a.frames = 100
    secs = {0.0: [], 1.0: []}
    for r in range(a.repeats):
        for every in secs:
            secs[every].append(run(a.frames, a.particles, every))
            print(f"  repeat {r + 1}  list_every {every:g} s: {secs[every][-1]:.2f} s",
                  flush=True)
    rows = []
    for every, v in secs.items():
        med = statistics.median(v)
        print(f"list_every {every:g} s: {med:.2f} s for {a.frames} frames of {a.particles} "
              f"particles, {1e3 * med / a.frames:.2f} ms a frame")
        rows.append({"list_every_s": every, "frames": a.frames, "particles": a.particles,
                     "seconds": v, "median_s": med, "ms_a_frame": 1e3 * med / a.frames})
    return rows


if __name__ == "__main__":
    main()
