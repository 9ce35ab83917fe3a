"""PySPH 1.0b2's own dam break against Martin & Moyce (1952), measured as sphsim measures its own.

    python benchmarks/vs_pysph_dam_break.py [--schemes wcsph,aha] [--tf 0.70]

The dam break's target (the surge front within 5 % of Martin & Moyce up to T = 3) needs a
peer figure beside it; this prints one. It runs PySPH's example ``dam_break_2d`` unchanged
(column width a = 1 m, height 2a, dx = a/33, its schemes: ``wcsph`` — Monaghan's WCSPH with
artificial viscosity α = 0.1, Wendland quintic kernel — and ``aha`` — Adami, Hu & Adams's
walls, quintic spline) to ``--tf`` seconds (0.70 s is T = 3.1), through
``benchmarks/vs_pysph/pysph_dam_break.py`` in PySPH's environment (``benchmarks/pysph-env``,
installed by ``benchmarks/vs_pysph.py`` on first use), and compares the front with the data
``sphsim validate dam_break`` uses, with sphsim's own functions
(:func:`sphsim.cases.dam_break.front_error`): T = t √(2g/a), Z/a interpolated to each
experimental point with T ≤ 3, RMS and max relative error. Two fronts are printed: PySPH's
own (its post-processing: the largest x of any fluid particle, over a) and sphsim's (the
largest x of the fluid connected to the column, links of 1.5 dx:
:func:`sphsim.cases.dam_break.front`). The example's column starts at x = dx … a + dx (its
fluid block is shifted by dx off the wall), so its front starts at Z/a = 1.03; nothing is
corrected for that on the raw clock.

On Martin & Moyce's own clock (:func:`sphsim.cases.dam_break.on_their_clock`, the score of
sphsim's dam-break validation): each front's time shifted so that it reaches Z = 1.44 at
T = 1.19 (their normalisation), then RMS and max relative error over Table 2's rows with
1.43 ≤ T ≤ 3.33, and the shift itself.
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

from sphsim.cases.dam_break import front, front_error, on_their_clock  # noqa: E402

DRIVER = HERE / "vs_pysph" / "pysph_dam_break.py"
G, A = 9.81, 1.0     # the example's gravity and column width (fluid_column_width)


def run(scheme: str, tf: float, tmp: Path) -> dict:
    out = tmp / f"{scheme}.npz"
    cmd = [str(vs_pysph.ENV_PY), str(DRIVER), str(out), "--scheme", scheme, "--tf", str(tf),
           "--pfreq", "40", "-d", str(tmp / scheme)]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
    if p.returncode != 0 or not out.exists():
        last = (p.stderr.strip() or p.stdout.strip() or "no output").splitlines()[-1]
        raise vs_pysph.Failure(f"PySPH dam_break_2d --scheme {scheme} failed "
                               f"(exit {p.returncode}): {last}")
    d = np.load(out)
    T = d["t"] * math.sqrt(2 * G / A)
    dx = float(d["dx"])
    z_max = d["x"].max(axis=1) / A
    z_conn = np.array([front(np.c_[x, y], dx) for x, y in zip(d["x"], d["y"])]) / A
    return {"scheme": scheme, "n": d["x"].shape[1], "frames": len(T), "T_end": float(T[-1]),
            "secs": float(d["run_seconds"]), "Z0": float(z_max[0]),
            "max": front_error(T, z_max), "connected": front_error(T, z_conn),
            "their_clock_max": on_their_clock(T, z_max),
            "their_clock_connected": on_their_clock(T, z_conn)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--schemes", default="wcsph,aha",
                    help="PySPH dam_break_2d schemes, comma-separated (wcsph,aha)")
    ap.add_argument("--tf", type=float, default=0.70, help="simulated seconds (0.70: T = 3.1)")
    a = ap.parse_args(argv)
    schemes = [s for s in a.schemes.split(",") if s]
    if not schemes or not a.tf > 0:
        ap.error("need at least one scheme and a positive --tf")
    if a.tf * math.sqrt(2 * G / A) < 3.0:
        print(f"vs_pysph_dam_break: note: --tf {a.tf:g} ends at T = "
              f"{a.tf * math.sqrt(2 * G / A):.2f} < 3; the errors cover fewer points",
              file=sys.stderr)
    def body():
        rows = []
        with tempfile.TemporaryDirectory(prefix="vs_pysph_db_") as tmp:
            for s in schemes:
                r = run(s, a.tf, Path(tmp))
                rows.append(r)
                print(f"  {s:<6} {r['n']} fluid particles, {r['frames']} frames to "
                      f"T = {r['T_end']:.2f}, {r['secs']:.1f} s", flush=True)
        return rows

    status, rows = vs_pysph.guarded("vs_pysph_dam_break", body)
    if status:
        return status
    print()
    print(f"PySPH {vs_pysph.PYSPH.split('==')[1]} dam_break_2d (a = 1 m, dx = a/33) against "
          "Martin & Moyce (1952), a = 2.25 in, T ≤ 3: RMS (max) relative front error")
    head = f"{'scheme':<8}{'points':>7}{'Z0/a':>7}{'largest x':>18}{'connected front':>20}"
    print(head)
    print("-" * len(head))
    for r in rows:
        m, c = r["max"], r["connected"]
        print(f"{r['scheme']:<8}{m['n_points']:>7}{r['Z0']:>7.3f}{_cell(m):>18}"
              f"{_cell(c):>20}")
    print()
    print("On their clock (shifted to Z = 1.44 at T = 1.19), Table 2, 1.43 ≤ T ≤ 3.33: "
          "RMS (max) relative front error [shift]")
    head = f"{'scheme':<8}{'points':>7}{'largest x':>26}{'connected front':>26}"
    print(head)
    print("-" * len(head))
    for r in rows:
        m, c = r["their_clock_max"], r["their_clock_connected"]
        print(f"{r['scheme']:<8}{m['n_points']:>7}{_shifted(m):>26}{_shifted(c):>26}")
    return 0


def _shifted(e: dict) -> str:
    return f"{_cell(e)} [{e['shift']:+.3f}]"


def _cell(e: dict) -> str:
    return f"{e['rms_rel']:.3f} ({e['max_rel']:.3f})"


if __name__ == "__main__":
    sys.exit(main())
