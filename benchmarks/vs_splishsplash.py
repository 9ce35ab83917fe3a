"""sphsim against SPlisHSPlasH 2.19 (C++) on the 3D dam break, side by side.

    python benchmarks/vs_splishsplash.py [--nx 30] [--threads 1,2] [--reps 3]
                                         [--warmup 0.001] [--measure 0.005] [--splash-dt S]
                                         [--sphsim-h 1.5,...] [--json PATH] [--install-only]
    python benchmarks/vs_splishsplash.py --bisect [--nx 30] [--bisect-T 3]
    python benchmarks/vs_splishsplash.py --front [--nx 30]
    python benchmarks/vs_splishsplash.py --accuracy [--accuracy-nx 16] [--accuracy-h 1.5,1.3,1.2]

SPlisHSPlasH is installed on first use into its own environment, ``benchmarks/splash-env/``
(a venv, git-ignored, never part of ``make test``): the ``pysplishsplash`` 2.19.0 wheel
(cp311 manylinux: compiled C++, OpenMP, AVX, single precision), so it needs a Python 3.11.
``--install-only`` (re)installs it and stops. The wheel's module segfaults on import unless
the system GL libraries are loaded first: every run of it preloads (``LD_PRELOAD``)
libGLdispatch, libGLX, libOpenGL and libGL from the system library folder, found at run time
(:func:`gl_preload`). Its ``splash`` command needs tkinter even with ``--no-gui``; the runs
go through its ``SimulatorBase`` Python API instead (``benchmarks/vs_splishsplash/
splash_dam_break.py``): ``init`` headless, ``initSimulation``, ``runSimulation`` to a stop
time, a post-step callback for the time stamps, the health check and the particle
positions.

The scene (:func:`scene`) is written from sphsim's own ``dam_break3d`` parameters at the
same ``nx`` (the column a × 2a × depth on sphsim's lattice, the tank, gravity −y, ρ0, ν):

- ``simulationMethod`` 0 (WCSPH: its step is one symplectic Euler step, v += a δt then
  x += v δt; sphsim's is Störmer–Verlet, §3), ``cflMethod`` 0 and a fixed ``timeStepSize``;
- particle radius dx/2; the fluid block is placed so that its regular sampling puts the
  particles on sphsim's lattice, (i + ½) dx;
- the equation of state p = k ((ρ/ρ0)^γ − 1) with γ = ξ = 7 and k = ρ0 c0² / ξ, c0 =
  sphsim's (10 √(2 g a)): sphsim's Tait equation with C = −1, term for term (§5), except
  that SPlisHSPlasH clamps ρ ≥ ρ0 in it (no negative pressure; sphsim keeps it);
- viscosity: its standard (Morris-type) viscosity with coefficient ν (10⁻⁶ m²/s), none at
  the boundary;
- kernel: the scene leaves SPlisHSPlasH's default, the cubic spline with support radius
  4 × particle radius = 2 dx (the run reports what the API says); sphsim: Wendland C2 at
  h = 1.5 dx, support 3 dx (§1);
- the tank: a ``RigidBodies`` open-top box (an OBJ the script writes, 5 faces, its walls
  on the centres of sphsim's first wall layer, half a spacing outside the fluid) with
  ``isWall``, static, particle-sampled (``boundaryHandlingMethod`` 0, Akinci et al. 2012,
  ``samplingMode`` 1: regular triangle sampling): one layer of boundary particles, which
  mirror the fluid particle's pressure;
  sphsim: its Adami walls, layers to fill the support (§2);
- no output: the exporters stay off;
- the start: both columns at rest; SPlisHSPlasH's density is a kernel sum, so its column
  starts at the lattice's uniform density, without the hydrostatic pressure sphsim starts
  with (its column first falls into its own compression).

SPlisHSPlasH's time step is fixed; ``--bisect`` finds the largest stable one: runs from rest
to T = t √(2g/a) = ``--bisect-T`` (0.5), a run with a NaN or a fluid particle past the
tank's boundary layer being unstable. Its instability is acoustic and shows within tens to
a couple of hundred steps (at nx = 30: 5.0e-5 s stable, 5.3e-5 s unstable, a particle
outside the tank at T = 0.17), so the bisection's runs stop at T = 0.5 and ``--front``
runs the step chosen to T = 3 (stable there too). The timing runs take it as a Courant
number δt c0 / (2 dx) (2 dx: SPlisHSPlasH's support radius), ``SPLASH_COURANT`` in
``splash_setup.py``, or ``--splash-dt``. sphsim takes its own automatic step (§3).

Timing (``main``): each configuration in a fresh process, the programs alternating, which
goes first alternating by repetition; one and two threads (sphsim: ``NUMBA_NUM_THREADS`` and
``numba.set_num_threads``, splash: ``OMP_NUM_THREADS``). Both run the same simulated time:
``--warmup`` seconds untimed (compilation, set-up, the first neighbour searches), then
``--measure`` seconds timed (sphsim: ``time.perf_counter`` around its steps; splash: a
post-step callback's stamps). Figures per program: (a) fluid particle-steps per second,
(b) pair evaluations per second = the mean neighbours of a fluid particle inside its kernel
support (fluid and wall, counted at the end of the run: sphsim from a neighbour search at
its support radius, splash from its own neighbour lists) × fluid particles × steps / s,
(c) wall seconds per simulated second. Median over the repetitions and min–max; the JSON
also holds each run's CPU seconds (on a shared machine they move less than the wall
seconds; with two threads, CPU ≈ wall says the threads shared one core) and, for sphsim,
``listed``, the mean neighbours in its own Verlet list (the support and its skin), the
pairs its sweeps visit.

``--front``: splash's surge front (sphsim's own :func:`sphsim.cases.dam_break.front` on the
positions read back through the API) against Martin & Moyce at T = 1, 2, 3 and scored as
sphsim's validation scores its own. ``--accuracy``: sphsim's ``validate dam_break3d`` at
``--accuracy-nx`` for each ``h_over_dx`` in ``--accuracy-h``, its front scores and wall time.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from vs_pysph import _ints  # noqa: E402  (comma-separated positive integers)
from splash_setup import (STAMP, Failure, t_unit, check_env, install, run_splash,  # noqa: E402
                          scene, splash_dt)

SPHSIM_CHILD = r"""
import json, math, sys, time
import numba
import numpy as np
from sphsim.neighbors import find_neighbors
from sphsim.runner import configure
nx, h, warm, meas, threads = (int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]),
                              float(sys.argv[4]), int(sys.argv[5]))
numba.set_num_threads(threads)
t0 = time.perf_counter()
mod, cfg = configure("dam_break3d", overrides={"nx": nx, "h_over_dx": h})
s = mod.build(cfg)
st = s.state
integ = s.integrator()
integ.initialize(st)
n_warm = max(1, math.ceil(warm / s.dt - 1e-9))
n_meas = max(1, math.ceil(meas / s.dt - 1e-9))
integ.step(st, s.dt)  # compiles (or loads) every kernel
setup = time.perf_counter() - t0
for _ in range(n_warm - 1):
    integ.step(st, s.dt)
t1, c1 = time.perf_counter(), time.process_time()
for _ in range(n_meas):
    integ.step(st, s.dt)
secs, cpu = time.perf_counter() - t1, time.process_time() - c1
integ.sync(st)
fl = st.kind == 0
m = s.model
radius = m.kernel.radius(m.h)
nl = find_neighbors(st.x, radius, m.box)
counts = np.diff(nl.offsets)[fl] - 1   # self pairs excluded
vl = m.neighbors                       # the solver's own list: the support and its skin
listed = float((np.diff(vl.offsets)[fl] - 1).mean()) if vl is not None else None
lo, hi = s.domain
x = st.x[fl]
out = ~(((x >= np.where(np.isnan(lo), -np.inf, lo)) & (x <= np.where(np.isnan(hi), np.inf, hi)))
        .all(axis=1))
print(json.dumps(dict(program="sphsim", n_fluid=int(fl.sum()), n_boundary=int((~fl).sum()),
                      steps=n_meas, secs=secs, cpu_secs=cpu, sim_secs=n_meas * s.dt, setup=setup,
                      dt=float(s.dt), neighbours=float(counts.mean()), listed=listed,
                      support_radius=float(radius), h_over_dx=h,
                      umax=float(np.sqrt((st.u[fl] ** 2).sum(axis=1)).max()),
                      bad=(f"{int(out.sum())} fluid particles left the tank" if out.any()
                           else None) if np.isfinite(x).all() else "NaN",
                      threads=numba.get_num_threads())))
"""


def run_sphsim(nx: int, h: float, warm: float, meas: float, threads: int) -> dict:
    env = dict(os.environ)
    env.update(NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    p = subprocess.run([sys.executable, "-c", SPHSIM_CHILD, str(nx), repr(h), repr(warm),
                        repr(meas), str(threads)], capture_output=True, text=True, env=env)
    if p.returncode != 0:
        lines = (p.stderr.strip() or p.stdout.strip() or "no output").splitlines()
        raise Failure(f"sphsim failed (exit {p.returncode}): {lines[-1]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def _healthy(r: dict) -> dict:
    if r.get("bad"):
        raise Failure(f"{r['program']} run unstable ({r['bad']}): its timing means nothing")
    return r


def rates(r: dict) -> dict:
    """(a) fluid particle-steps/s, (b) pair evaluations/s, (c) wall s per simulated s."""
    return {"psteps": r["n_fluid"] * r["steps"] / r["secs"],
            "pairs": r["neighbours"] * r["n_fluid"] * r["steps"] / r["secs"],
            "wall_per_sim": r["secs"] / r["sim_secs"]}



# ---------------------------------------------------------------------------- the modes

def bisect(nx: int, T_end: float, lo: float, hi: float, iters: int, tmp: Path) -> dict:
    """The largest fixed step at which SPlisHSPlasH's run stays healthy to T_end: ``lo``
    must be stable, ``hi`` unstable (both are run first); ``iters`` halvings between."""
    rows = []

    def stable(dt):
        sc = scene(nx, dt, tmp)
        t0 = time.perf_counter()
        r = run_splash(sc, 0.0, T_end / t_unit(sc), 1, tmp)
        ok = r["bad"] is None and r["t_end"] >= T_end / t_unit(sc) * (1 - 1e-6)
        rows.append({"dt": dt, "stable": ok, "why": r["bad"], "T_reached": r["t_end"] * t_unit(sc),
                     "secs": time.perf_counter() - t0, "c0": sc["c0"], "dx": sc["dx"]})
        print(f"  dt {dt:.4e} s (Courant δt c0/2dx = {dt * sc['c0'] / (2 * sc['dx']):.3f}): "
              f"{'stable' if ok else 'unstable: ' + str(r['bad'])}, T reached "
              f"{rows[-1]['T_reached']:.3f}, {rows[-1]['secs']:.0f} s", flush=True)
        return ok

    if not stable(lo):
        raise Failure(f"dt = {lo:g} s is already unstable; lower --bisect-range")
    if stable(hi):
        raise Failure(f"dt = {hi:g} s is still stable; raise --bisect-range")
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    c = rows[0]["c0"] / (2 * rows[0]["dx"])
    print(f"largest stable fixed step to T = {T_end:g}: {lo:.4e} s (Courant {lo * c:.3f}); "
          f"unstable at {hi:.4e} s (Courant {hi * c:.3f})")
    return {"nx": nx, "T_end": T_end, "stable": lo, "unstable": hi, "courant_stable": lo * c,
            "courant_unstable": hi * c, "runs": rows}


def splash_front(nx: int, dt: float, T_end: float, tmp: Path) -> dict:
    """SPlisHSPlasH's surge front to T_end, every ΔT = 0.1, against Martin & Moyce."""
    import numpy as np
    from sphsim.cases.dam_break import front, front_error, martin_moyce, on_their_clock
    sc = scene(nx, dt, tmp)
    t0 = time.perf_counter()
    r = run_splash(sc, 0.0, T_end / t_unit(sc), 1, tmp, frames=0.1 / t_unit(sc))
    secs = time.perf_counter() - t0
    d = np.load(r["frames_file"])
    T = d["t"] * t_unit(sc)
    Z = np.array([front(x.astype(float), sc["dx"]) for x in d["x"]]) / sc["a"]
    Z_max = np.array([x[:, 0].max() for x in d["x"]]) / sc["a"]   # any particle, spray too
    Tr, Zr = martin_moyce()
    at = {str(k): {"splash": float(np.interp(k, T, Z)),
                   "splash_max_x": float(np.interp(k, T, Z_max)),
                   "martin_moyce": float(np.interp(k, Tr, Zr))}
          for k in (1, 2, 3) if k <= T.max() + 1e-9}
    out = {"nx": nx, "dt": dt, "T_reached": float(T.max()), "bad": r["bad"], "secs": secs,
           "n_fluid": r["n_fluid"], "n_boundary": r["n_boundary"], "at": at,
           "raw": front_error(T, Z), "their_clock": on_their_clock(T, Z),
           "T": T.tolist(), "Z": Z.tolist(), "Z_max": Z_max.tolist()}
    print(f"SPlisHSPlasH surge front, nx = {nx}, dt = {dt:.4e} s ({r['n_fluid']} fluid, "
          f"{r['n_boundary']} boundary particles), to T = {T.max():.2f}"
          + (f" — unstable: {r['bad']}" if r["bad"] else "") + f"; {secs:.0f} s")
    for k, v in at.items():
        print(f"  T = {k}: Z/a = {v['splash']:.3f}  (Martin & Moyce {v['martin_moyce']:.3f}, "
              f"{v['splash'] / v['martin_moyce'] - 1:+.1%}); largest x of any particle "
              f"{v['splash_max_x']:.3f}")
    tc, raw = out["their_clock"], out["raw"]
    print(f"  raw clock, T ≤ 3 ({raw['n_points']} points): RMS {raw['rms_rel']:.2%}, max "
          f"{raw['max_rel']:.2%}; on their clock (shift {tc['shift']:+.3f}, {tc['n_points']} "
          f"rows): RMS {tc['rms_rel']:.2%}, max {tc['max_rel']:.2%}")
    return out


def accuracy(nx: int, hs: list[float], tmp: Path) -> list[dict]:
    """sphsim's ``validate dam_break3d`` (its validation run's t_end) at ``nx`` for each
    h/dx: the front scores (:func:`sphsim.cases.dam_break.write_validation`) and wall time."""
    import io

    from sphsim.cases import dam_break3d
    t_end = dam_break3d.VALIDATIONS["dam_break3d_adami"]["t_end"]
    rows = []
    for h in hs:
        out = tmp / f"acc_h{h:g}"
        cmd = [sys.executable, "-m", "sphsim.cli", "validate", "dam_break3d", "--nx", str(nx),
               "--t-end", repr(t_end), "--set", f"h_over_dx={h!r}", "--threads", "1",
               "--out", str(out), "--overwrite", "--quiet"]
        env = dict(os.environ, NUMBA_NUM_THREADS="1")
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        secs = time.perf_counter() - t0
        if not (out / "result.h5").exists() and p.returncode != 0:
            raise Failure(f"sphsim validate dam_break3d h_over_dx={h:g} failed: "
                          f"{(p.stderr.strip().splitlines() or ['?'])[-1]}")
        st = dam_break3d.write_validation(out, stream=io.StringIO())
        tc = st["their_clock"]
        rows.append({"h_over_dx": h, "nx": nx, "secs": secs, "their_rms": tc["rms_rel"],
                     "their_max": tc["max_rel"], "shift": tc["shift"], "raw_rms": st["rms_rel"],
                     "raw_max": st["max_rel"], "height_rms": st["height"]["rms_rel"],
                     "pass": bool(tc["rms_rel"] <= 0.03 and tc["max_rel"] <= 0.05)})
        r = rows[-1]
        print(f"  h/dx {h:<4g} nx {nx}: their clock RMS {r['their_rms']:.2%} (max "
              f"{r['their_max']:.2%}, shift {r['shift']:+.3f}) {'pass' if r['pass'] else 'MISS'}; "
              f"raw clock RMS {r['raw_rms']:.2%} (max {r['raw_max']:.2%}); column height "
              f"{r['height_rms']:.2%}; {secs:.0f} s wall", flush=True)
    return rows


def timing(a, tmp: Path) -> list[dict]:
    """The alternating runs: per thread count, per program, ``a.reps`` fresh processes."""
    dt = a.splash_dt or splash_dt(a.nx)
    sc = scene(a.nx, dt, tmp)
    progs = ["splash"] + [f"sphsim:{h:g}" for h in a.sphsim_h]
    rows = []
    for t in a.threads:
        res = {p: [] for p in progs}
        for rep in range(a.reps):
            order = progs if rep % 2 == 0 else progs[::-1]
            for prog in order:
                if prog == "splash":
                    r = run_splash(sc, a.warmup, a.measure, t, tmp, check_every=10 ** 9)
                else:
                    r = run_sphsim(a.nx, float(prog.split(":")[1]), a.warmup, a.measure, t)
                _healthy(r)
                r["load"] = os.getloadavg()[0]
                res[prog].append(r)
                q = rates(r)
                print(f"  threads {t}  rep {rep + 1}  {prog:<12}{r['n_fluid']:>7} fluid "
                      f"{r['n_boundary']:>7} wall  {r['steps']:>5} steps of {r['dt']:.3e} s  "
                      f"{r['secs']:7.2f} s ({r['cpu_secs']:7.2f} s CPU)  "
                      f"{q['psteps'] / 1e6:6.3f} M fluid p-steps/s  {q['pairs'] / 1e6:6.2f} M "
                      f"pairs/s  load {r['load']:.2f}", flush=True)
        for prog in progs:
            rows.append({"threads": t, "program": prog, "runs": res[prog]})
    return rows


def _cell(vals, fmt):
    lo, mid, hi = (fmt.format(v) for v in (min(vals), statistics.median(vals), max(vals)))
    return f"{mid} [{lo}–{hi}]"


def table(a, rows: list[dict]) -> list[dict]:
    print()
    print(f"sphsim vs SPlisHSPlasH 2.19 (WCSPH, pysplishsplash wheel): 3D dam break, nx = "
          f"{a.nx}; {a.warmup:g} s simulated warm-up, then {a.measure:g} s timed; "
          f"{a.reps} fresh processes each, alternating; median [min–max]")
    print("fluid p-steps/s = fluid particles × steps / s; pairs/s = mean neighbours of a fluid "
          "particle inside its support × fluid particles × steps / s; wall s / sim s")
    head = (f"{'program':<14}{'thr':>4}{'fluid':>7}{'wall':>7}{'nbrs':>7}{'dt s':>10}"
            f"{'M fluid p-steps/s':>26}{'M pairs/s':>24}{'wall s / sim s':>26}")
    print(head)
    print("-" * len(head))
    summary = []
    for row in rows:
        rs = row["runs"]
        q = [rates(r) for r in rs]
        r0 = rs[0]
        name = ("SPlisHSPlasH" if row["program"] == "splash"
                else f"sphsim h={row['program'].split(':')[1]}dx")
        print(f"{name:<14}{row['threads']:>4}{r0['n_fluid']:>7}{r0['n_boundary']:>7}"
              f"{r0['neighbours']:>7.1f}{r0['dt']:>10.3e}"
              f"{_cell([v['psteps'] / 1e6 for v in q], '{:.3f}'):>26}"
              f"{_cell([v['pairs'] / 1e6 for v in q], '{:.2f}'):>24}"
              f"{_cell([v['wall_per_sim'] for v in q], '{:.0f}'):>26}")
        summary.append({"program": name, "threads": row["threads"], "n_fluid": r0["n_fluid"],
                        "n_boundary": r0["n_boundary"], "neighbours": r0["neighbours"],
                        "dt": r0["dt"], "support_radius": r0["support_radius"],
                        **{k: statistics.median([v[k] for v in q]) for k in q[0]}})
    by = {(s["program"], s["threads"]): s for s in summary}
    for t in a.threads:
        sp = by.get(("SPlisHSPlasH", t))
        for s in summary:
            if s["threads"] == t and s is not sp and sp:
                print(f"  {t} thread(s): {s['program']} / SPlisHSPlasH: fluid p-steps/s "
                      f"{s['psteps'] / sp['psteps']:.2f}, pairs/s {s['pairs'] / sp['pairs']:.2f}, "
                      f"wall s per sim s {s['wall_per_sim'] / sp['wall_per_sim']:.2f}")
    return summary


def _floats(text: str) -> list[float]:
    try:
        out = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}")
    if not out or min(out) <= 0:
        raise argparse.ArgumentTypeError(f"expected positive numbers, got {text!r}")
    return out


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=30, help="particles across the column (30)")
    ap.add_argument("--threads", type=_ints, default=[1, 2], help="thread counts (1,2)")
    ap.add_argument("--reps", type=int, default=3, help="runs of each program per row (3)")
    ap.add_argument("--warmup", type=float, default=0.001, help="untimed simulated s (0.001)")
    ap.add_argument("--measure", type=float, default=0.005, help="timed simulated s (0.005)")
    ap.add_argument("--splash-dt", type=float, default=None,
                    help="SPlisHSPlasH's fixed step (default: SPLASH_COURANT × 2 dx / c0)")
    ap.add_argument("--sphsim-h", type=_floats, default=[1.5],
                    help="sphsim rows, one per h/dx (1.5: the case's default)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    ap.add_argument("--install-only", action="store_true", help="(re)install and stop")
    ap.add_argument("--bisect", action="store_true", help="find SPlisHSPlasH's largest stable step")
    ap.add_argument("--bisect-T", type=float, default=0.5, help="bisection runs to this T (0.5)")
    ap.add_argument("--bisect-range", type=_floats, default=[5e-5, 1e-4],
                    help="stable,unstable steps in s (5e-5,1e-4)")
    ap.add_argument("--bisect-iters", type=int, default=4, help="halvings (4)")
    ap.add_argument("--front", action="store_true", help="SPlisHSPlasH's surge front to T = 3")
    ap.add_argument("--accuracy", action="store_true", help="sphsim's front score against h/dx")
    ap.add_argument("--accuracy-nx", type=int, default=16, help="(16: the validation's)")
    ap.add_argument("--accuracy-h", type=_floats, default=[1.5, 1.3, 1.2], help="(1.5,1.3,1.2)")
    a = ap.parse_args(argv)
    if a.reps < 1 or a.nx < 2 or not a.measure > 0 or a.warmup < 0:
        ap.error("--reps ≥ 1, --nx ≥ 2, --measure > 0 and --warmup ≥ 0 are needed")
    if a.bisect and len(a.bisect_range) != 2:
        ap.error("--bisect-range takes two steps: stable,unstable")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse(argv)
    started = time.strftime("%Y-%m-%dT%H:%M:%S+00:00", time.gmtime())
    record = {"when": started, "nx": a.nx,
              "load_before": os.getloadavg()[0]}
    try:
        if a.install_only or not STAMP.exists():
            install()
            if a.install_only:
                return 0
        check_env()
        with tempfile.TemporaryDirectory(prefix="vs_splash_") as tmp:
            tmp = Path(tmp)
            if a.accuracy:
                record["accuracy"] = accuracy(a.accuracy_nx, a.accuracy_h, tmp)
            if a.bisect:
                record["bisect"] = bisect(a.nx, a.bisect_T, *a.bisect_range, a.bisect_iters, tmp)
            if a.front:
                record["front"] = splash_front(a.nx, a.splash_dt or splash_dt(a.nx), 3.0, tmp)
            if not (a.accuracy or a.bisect or a.front):
                rows = timing(a, tmp)
                record["timing"] = table(a, rows)
                record["runs"] = rows
    except Failure as e:
        print(f"vs_splishsplash: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("vs_splishsplash: interrupted", file=sys.stderr)
        return 130
    record["load_after"] = os.getloadavg()[0]
    if a.json:
        a.json.write_text(json.dumps(record, indent=1, default=float))
    if "timing" in record:   # the record the performance page shows
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from run import peer_record, write_record
        write_record(Path(__file__).resolve().parent / "results" / "vs_splishsplash.json",
                     peer_record("vs_splishsplash", list(argv if argv is not None
                                                         else sys.argv[1:]), started,
                                 [record["load_before"]],
                                 {"nx": a.nx, "warmup": a.warmup, "measure": a.measure,
                                  "reps": a.reps, "timing": record["timing"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
