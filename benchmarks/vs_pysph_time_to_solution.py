"""Time to an answer: the wall time sphsim and PySPH 1.0b2 need to bring the lid-driven cavity
at Re = 100 to a given error, each at the resolutions it needs for it.

    python benchmarks/vs_pysph_time_to_solution.py [--sphsim-nx 12,16,20,30,40,50]
        [--pysph-nx 20,30,40,50] [--threads 1,2] [--tf 10] [--json PATH]

The error is sphsim's primary cavity score (:func:`sphsim.cases.cavity_reference.
fluid_score`): the fluid particles alone within 0.75 dx of each centreline, against the
converged solution, over the frames of the last second; the figure is the larger of the
u and v RMS errors, in units of U. Both programs run their own cavity to ``--tf`` (10 s)
with a frame every 0.1 s — sphsim ``sphsim run cavity`` with its defaults (it may stop
earlier, when its kinetic energy is steady: part of its time to the answer), PySPH its
example ``pysph.examples.cavity`` unchanged (transport-velocity scheme, quintic spline,
h = dx, through ``benchmarks/vs_pysph_cavity_accuracy.py``) — and both are scored by the
same function. The time is the run's wall time, from the start of its process to its
end: set-up, stepping and output, compilation excluded (each program's compiled code is
warmed by a first small run: Numba's cache, PySPH's extension cache).

For every thread count the runs alternate between the programs (the smallest nx of each
first). Printed: each run's error and seconds; then, at each error a PySPH run reaches,
the seconds sphsim needs for it — interpolated in log error against log time between
sphsim's two runs that bracket it (runs whose error is not below every coarser run's are
left out of the curve) — and the ratio PySPH / sphsim. An error below sphsim's best is
"not reached".
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import vs_pysph  # noqa: E402  (the PySPH environment and its installer)
import vs_pysph_cavity_accuracy as pysph_cavity  # noqa: E402

RE = 100.0


def _ints(text):
    return vs_pysph._ints(text)


def run_sphsim(nx: int, tf: float, threads: int) -> dict:
    """``sphsim run cavity`` in a fresh process; its primary score and wall seconds."""
    from sphsim.cases import cavity
    from sphsim.cases.cavity_reference import fluid_score
    from sphsim.io import open_result
    with tempfile.TemporaryDirectory(prefix="tts_sphsim_") as tmp:
        env = vs_pysph.child_env(NUMBA_NUM_THREADS=str(threads))
        cmd = [sys.executable, "-m", "sphsim.cli", "run", "cavity", "--nx", str(nx),
               "--t-end", f"{tf:g}", "--threads", str(threads), "--out", tmp, "--overwrite",
               "--set", f"re={RE:g}"]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        secs = time.perf_counter() - t0
        if p.returncode != 0:
            last = (p.stderr.strip() or p.stdout.strip() or "no output").splitlines()[-1]
            raise vs_pysph.Failure(f"sphsim cavity --nx {nx} failed: {last}")
        res = open_result(tmp)
        window = float(res.attrs["config"].get("average_window", 1.0))
        frames = [res.frame(i) for i in cavity.window_frames(res, window)]
        sc = fluid_score(frames, RE, float(res.attrs["dx"]))
        run = res.attrs.get("run") or {}
        t_end = float(res.times[-1])
    return {"program": "sphsim", "nx": nx, "threads": threads, "secs": secs,
            "stepping_s": run.get("stepping_s"), "t_end": t_end,
            "rms_u": sc["rms_u"], "rms_v": sc["rms_v"]}


def run_pysph(nx: int, tf: float, threads: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="tts_pysph_") as tmp:
        t0 = time.perf_counter()
        r = pysph_cavity.run(nx, RE, tf, threads, Path(tmp))
        secs = time.perf_counter() - t0
    p = r["primary"]
    return {"program": "pysph", "nx": nx, "threads": threads, "secs": secs,
            "stepping_s": r["secs"], "t_end": r["t"][1], "rms_u": p["rms_u"],
            "rms_v": p["rms_v"]}


def error(r: dict) -> float:
    return max(r["rms_u"], r["rms_v"])


def time_to(curve: list[dict], e: float) -> float | None:
    """sphsim's seconds to error ``e`` on its curve (runs by increasing nx, each kept only
    if its error is below every coarser run's): log-log interpolation between the two runs
    that bracket e; the first run's time if e is above its error; None below the last."""
    pts = []
    for r in sorted(curve, key=lambda r: r["nx"]):
        if not pts or error(r) < error(pts[-1]):
            pts.append(r)
    if not pts or e < error(pts[-1]):
        return None
    if e >= error(pts[0]):
        return pts[0]["secs"]
    for a, b in zip(pts, pts[1:]):
        if error(b) <= e <= error(a):
            f = math.log(e / error(a)) / math.log(error(b) / error(a))
            return math.exp(math.log(a["secs"]) + f * math.log(b["secs"] / a["secs"]))
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sphsim-nx", type=_ints, default=[12, 16, 20, 30, 40, 50])
    ap.add_argument("--pysph-nx", type=_ints, default=[20, 30, 40, 50])
    ap.add_argument("--threads", type=_ints, default=[1, 2])
    ap.add_argument("--tf", type=float, default=10.0)
    ap.add_argument("--json", default=None, metavar="PATH",
                    help="write the record here (default benchmarks/results/"
                         "vs_pysph_time_to_solution.json)")
    a = ap.parse_args(argv)
    if not a.tf >= 2.0:
        ap.error("--tf must be at least 2 (the last second is scored)")
    started, load_before = vs_pysph._now(), list(os.getloadavg())

    def body():
        run_sphsim(min(a.sphsim_nx), 1.5, 1)     # warm the compiled code of each program
        run_pysph(min(a.pysph_nx), 1.5, 1)
        rows = []
        for t in a.threads:
            s_nx, p_nx = sorted(a.sphsim_nx), sorted(a.pysph_nx)
            for i in range(max(len(s_nx), len(p_nx))):
                for prog, nxs, fn in (("sphsim", s_nx, run_sphsim), ("pysph", p_nx, run_pysph)):
                    if i < len(nxs):
                        r = fn(nxs[i], a.tf, t)
                        rows.append(r)
                        print(f"  {prog:<7} nx {r['nx']:>4}  threads {t}  t {r['t_end']:5.2f}  "
                              f"error u {r['rms_u']:.4f} v {r['rms_v']:.4f}  "
                              f"{r['secs']:8.1f} s", flush=True)
        return rows

    status, rows = vs_pysph.guarded("vs_pysph_time_to_solution", body)
    if status:
        return status
    print(f"\nTime to the same error (max of the u, v RMS of the fluid particles against the "
          f"converged solution, Re = {RE:g}, t ≤ {a.tf:g}):")
    print(f"{'threads':>8}{'PySPH nx':>10}{'error':>9}{'PySPH s':>10}{'sphsim s':>10}"
          f"{'PySPH / sphsim':>16}")
    summary = []
    for t in a.threads:
        curve = [r for r in rows if r["program"] == "sphsim" and r["threads"] == t]
        for r in (r for r in rows if r["program"] == "pysph" and r["threads"] == t):
            ts = time_to(curve, error(r))
            ratio = None if ts is None else r["secs"] / ts
            summary.append({"threads": t, "pysph_nx": r["nx"], "error": error(r),
                            "pysph_s": r["secs"], "sphsim_s": ts, "ratio": ratio})
            print(f"{t:>8}{r['nx']:>10}{error(r):>9.4f}{r['secs']:>10.1f}"
                  + (f"{ts:>10.1f}{ratio:>16.1f}" if ts else f"{'not reached':>26}"))
    path = Path(a.json) if a.json else HERE / "results" / "vs_pysph_time_to_solution.json"
    from run import peer_record, write_record
    write_record(path, peer_record("vs_pysph_time_to_solution",
                                   list(argv if argv is not None else sys.argv[1:]), started,
                                   load_before, {"runs": rows, "summary": summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
