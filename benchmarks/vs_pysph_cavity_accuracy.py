"""PySPH 1.0b2's own lid-driven cavity, measured as sphsim measures its own: against Ghia and
against the converged solution.

    python benchmarks/vs_pysph_cavity_accuracy.py [--nx 50] [--re 100] [--tf 10] [--threads 2]

PySPH's transport-velocity cavity (nx = 50, Re = 100, t = 10) scores RMS 0.0075 / 0.0063 U
against Ghia with PySPH's own post-processing. This runs
the example unchanged (``pysph.examples.cavity``, its own h = dx quintic spline, c0 = 10 U,
t = 10 or ``--tf``, output every 0.1 s: ``--pfreq`` = 0.1 s / its δt, and every 0.01 s
over the last second, as sphsim's cavity: ``--final-pfreq``) through
``benchmarks/vs_pysph/pysph_cavity_frames.py`` in PySPH's environment
(``benchmarks/pysph-env``, installed by ``benchmarks/vs_pysph.py`` on first use), and
scores the frames of its last second with sphsim's estimator
(:func:`sphsim.cases.cavity.centrelines`: J^γ over fluid and solid particles, each solid at
its velocity, PySPH's quintic spline at PySPH's h; the frames' mean) against Ghia's
points and against the converged finite-difference solution at the same points
(:func:`sphsim.cases.cavity.converged`), and with sphsim's primary score, the fluid
particles alone against the converged solution
(:func:`sphsim.cases.cavity_reference.fluid_score`).
"""
from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import vs_pysph  # noqa: E402  (the PySPH environment and its installer)

from sphsim.cases import cavity  # noqa: E402
from sphsim.cases.cavity_reference import fluid_score  # noqa: E402

DRIVER = HERE / "vs_pysph" / "pysph_cavity_frames.py"


def run(nx: int, re: float, tf: float, threads: int, tmp: Path) -> dict:
    dt = 0.25 * (1.0 / nx) / (10.0 + 1.0)          # the example's δt (acoustic, h = dx)
    pfreq = max(1, round(0.1 / dt))
    final_pfreq = max(1, round(0.01 / dt))         # the last second densely, as sphsim's
    out = tmp / "frames.npz"
    cmd = [str(vs_pysph.ENV_PY), str(DRIVER), str(out), "--window", "1.0", "--nx", str(nx),
           "--re", str(re), "--tf", str(tf), "--pfreq", str(pfreq),
           "--final-pfreq", str(final_pfreq), "-d", str(tmp / "run")]
    env = vs_pysph.child_env()
    if threads > 1:
        cmd.append("--openmp")
        env["OMP_NUM_THREADS"] = str(threads)
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp, env=env)
    if p.returncode != 0 or not out.exists():
        last = (p.stderr.strip() or p.stdout.strip() or "no output").splitlines()[-1]
        raise vs_pysph.Failure(f"PySPH cavity --nx {nx} failed (exit {p.returncode}): {last}")
    d = np.load(out)
    frames = []
    for i, t in enumerate(d["t"]):
        g = {c: d[f"frame{i}_{c}"] for c in ("x", "y", "u", "v", "m", "rho", "kind")}
        frames.append({"time": float(t), "kind": g["kind"],
                       "position": np.c_[g["x"], g["y"]], "mass": g["m"],
                       "density": g["rho"], "velocity": np.c_[g["u"], g["v"]]})
    c = cavity.centrelines(frames, h=float(d["h"]), kernel="quintic_spline", re=re,
                           walls=True)
    primary = fluid_score(frames, re, 1.0 / nx)
    return {"c": c, "primary": primary, "frames": len(frames),
            "t": (frames[0]["time"], frames[-1]["time"]), "secs": float(d["run_seconds"])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=50)
    ap.add_argument("--re", type=float, default=100.0, choices=(100.0, 400.0, 1000.0))
    ap.add_argument("--tf", type=float, default=10.0,
                    help="simulated time (10; Re = 400 and 1000 need 30–40 to be steady)")
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args(argv)
    if a.nx < 10 or a.threads < 1 or not a.tf >= 1.0:
        ap.error("--nx ≥ 10, --tf ≥ 1 (the last second is averaged) and --threads ≥ 1")
    def body():
        with tempfile.TemporaryDirectory(prefix="vs_pysph_cav_") as tmp:
            return run(a.nx, a.re, a.tf, a.threads, Path(tmp))

    status, r = vs_pysph.guarded("vs_pysph_cavity_accuracy", body)
    if status:
        return status
    c, cv = r["c"], r["c"]["vs_converged"]
    print(f"PySPH {vs_pysph.PYSPH.split('==')[1]} cavity, Re = {a.re:g}, nx = {a.nx}, t = {a.tf:g}, "
          f"{r['secs']:.0f} s on {a.threads} thread(s); mean of its {r['frames']} frames at "
          f"t = {r['t'][0]:.2f} … {r['t'][1]:.2f}, J^γ over fluid + solid (sphsim's estimator):")
    print(f"  against Ghia: RMS u {c['rms_u']:.4f}, v {c['rms_v']:.4f}, max "
          f"{max(c['max_u'], c['max_v']):.4f} U")
    if cv:
        print(f"  against the converged solution: RMS u {cv['rms_u']:.4f}, v {cv['rms_v']:.4f}, "
              f"max {max(cv['max_u'], cv['max_v']):.4f} U")
    p = r["primary"]
    print(f"  sphsim's primary score (the fluid particles alone against the converged "
          f"solution): RMS u {p['rms_u']:.4f}, v {p['rms_v']:.4f}, max "
          f"{max(p['max_u'], p['max_v']):.4f} U")
    return 0 if all(map(math.isfinite, (c["rms_u"], c["rms_v"]))) else 1


if __name__ == "__main__":
    sys.exit(main())
