"""sphsim against PySPH 1.0b2 on the lid-driven cavity, side by side: particle-steps per second.

    python benchmarks/vs_pysph.py [--nx 50,100] [--steps 1000] [--reps 3] [--threads 1,2]
                                  [--pysph-ghost-layers 3] [--install-only]

PySPH is installed on first use into its own environment, ``benchmarks/pysph-env/``
(git-ignored, never part of ``make test``); ``--install-only`` (re)installs it and stops. There
are no wheels of PySPH 1.0b2, cyarray or compyle, so all three are built from source, without
build isolation, against numpy 1.26 and Cython 3.0 installed first. No patch is needed: the
earlier failure (``PyArrayObject has no member named data`` in gpu_nnps_base.cpp) came from
Cython 0.29, whose numpy declarations read ``ndarray.data`` as a struct field; Cython 3 reads
it through ``PyArray_BYTES``. The build takes several minutes on 2 cores (it runs under
``nice``); its log is ``benchmarks/pysph-env/install.log``.

Both programs run the lid-driven cavity at Re = 100 with nx × nx fluid particles:

- PySPH: its own example, ``pysph.examples.cavity`` (transport-velocity formulation, quintic
  spline, h = dx, support 3 dx, PEC integrator, δt = 0.25 h / (c0 + U)), driven by
  ``benchmarks/vs_pysph/pysph_cavity.py``; serial without ``--openmp``, with n > 1 threads as
  ``--openmp`` and ``OMP_NUM_THREADS=n``. Its solid particles are cut to the 3 layers within
  the support (``--pysph-ghost-layers 3``, the default), so that both programs step the same
  lattice of particles; 0 keeps all the example makes: 5 layers (6 on two sides at nx = 50),
  none of them beyond the third reached by any fluid particle.
- sphsim: its cavity with the same support radius 3 dx, so the same neighbours per particle:
  Wendland C2 at h = 1.5 dx with Adami walls alone (``--sphsim-kernel wendland``, the
  default here; the case's own default, h = 2 dx with the wall backstop, has support 4 dx,
  1.8 × the pairs and a fourth wall layer); or (``--sphsim-kernel quintic``) with PySPH's
  kernel and h as well, ``kernel = quintic_spline`` and ``h_over_dx = 1`` (δt then the same
  as PySPH's). Both are compared per step (the same number of steps, the same particles);
  stepped by the integrator ``sphsim run`` uses (Störmer–Verlet with the case's particle
  shifting), without the per-step health check and output; ``NUMBA_NUM_THREADS=n``.

Timing, the same for both: set-up and compilation are excluded, then one warm-up step, then
``--steps`` steps timed with ``time.perf_counter`` (PySPH: a post-step callback stamps the
time after every step; stepping time = last stamp − first stamp). Particle-steps per second =
(fluid + wall particles) × steps / stepping seconds. Each configuration runs in a fresh
process; the two programs alternate run by run (which one goes first alternates by
repetition). Printed: per program the median over the repetitions and the spread (min–max),
and the ratio of the medians, sphsim / PySPH.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ENV = HERE / "pysph-env"
ENV_PY = ENV / "bin" / "python"
STAMP = ENV / ".installed"
LOG = ENV / "install.log"
DRIVER = HERE / "vs_pysph" / "pysph_cavity.py"

# The versions this benchmark was set up with (Cython 3: see the module docstring).
BUILD_REQS = ["numpy==1.26.4", "Cython==3.0.12", "setuptools<81", "wheel", "mako", "Beaker",
              "pytools"]
DEPS = ["cyarray==1.2", "compyle==0.9.1"]
PYSPH = "pysph==1.0b2"

SPHSIM_CHILD = r"""
import json, sys, time
import numba
import numpy as np
from sphsim.integrators import StormerVerlet
from sphsim.runner import configure
from sphsim.shifting import Shifting
nx, steps, kernel = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
t0 = time.perf_counter()
over = {"nx": nx}
if kernel == "quintic":
    over.update(kernel="quintic_spline", h_over_dx=1.0, wall_backstop=False)
else:  # Wendland C2 with PySPH's support radius, 3 dx
    over.update(h_over_dx=1.5, wall_backstop=False)
mod, cfg = configure("cavity", overrides=over)
s = mod.build(cfg)
st = s.state
shift = cfg.get("shifting", 0.0)
integ = StormerVerlet(s.model, Shifting(A=shift) if shift else None,
                      density_filter_every=cfg.get("density_filter", 0))
integ.initialize(st)
integ.step(st, s.dt)  # warm-up: compiles (or loads) every kernel
setup = time.perf_counter() - t0
t1 = time.perf_counter()
for _ in range(steps):
    integ.step(st, s.dt)
secs = time.perf_counter() - t1
integ.sync(st)
fl = st.kind == 0
print(json.dumps(dict(program="sphsim", n=int(st.n), n_fluid=int(st.n_fluid), steps=steps,
                      secs=secs, setup=setup, dt=float(s.dt),
                      umax=float(np.abs(st.u[fl]).max()),
                      threads=numba.get_num_threads())))
"""


class Failure(Exception):
    """A one-line reason; main prints it and exits 1."""


def pip_install(python: Path, log_path: Path, what: str, *args: str) -> None:
    """``python -m pip install --prefer-binary ARGS`` under ``nice``, its output appended to
    ``log_path``; a failure is one line naming ``what`` was being installed. (The peers'
    environments, PySPH's here and SPlisHSPlasH's in splash_setup.py, are made with it.)"""
    cmd = ["nice", "-n", "10", str(python), "-m", "pip", "install", "--prefer-binary", *args]
    with open(log_path, "a") as log:
        log.write("$ " + " ".join(cmd) + "\n")
        log.flush()
        p = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT)
    if p.returncode != 0:
        raise Failure(f"{what} install failed at `pip install {' '.join(args)}` "
                      f"(log: {log_path})")


def _pip(*args: str) -> None:
    pip_install(ENV_PY, LOG, "PySPH", *args)


def install() -> float:
    """Create benchmarks/pysph-env with PySPH 1.0b2; returns the seconds it took."""
    t0 = time.perf_counter()
    if ENV.exists():
        shutil.rmtree(ENV)
    base = getattr(sys, "_base_executable", sys.executable)
    p = subprocess.run([base, "-m", "venv", str(ENV)], capture_output=True, text=True)
    if p.returncode != 0:
        raise Failure(f"cannot create {ENV}: {(p.stderr or p.stdout).strip()[-200:]}")
    print(f"vs_pysph: installing {PYSPH} into {ENV} (several minutes; log {LOG})", flush=True)
    _pip("--upgrade", "pip")
    _pip(*BUILD_REQS)
    _pip("--no-build-isolation", *DEPS)
    _pip("--no-build-isolation", "--no-binary", "pysph", PYSPH)
    check_env()
    secs = time.perf_counter() - t0
    STAMP.write_text(f"{PYSPH} installed in {secs:.0f} s\n")
    print(f"vs_pysph: {PYSPH} installed in {secs:.0f} s", flush=True)
    return secs


def check_env() -> None:
    if not ENV_PY.exists():
        raise Failure(f"no PySPH environment at {ENV} "
                      f"(run: python benchmarks/vs_pysph.py --install-only)")
    p = subprocess.run([str(ENV_PY), "-c", "import pysph, pysph.examples.cavity; "
                        "print(pysph.__version__)"], capture_output=True, text=True)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["?"])[-1]
        raise Failure(f"PySPH environment at {ENV} is broken ({last}); "
                      f"reinstall: python benchmarks/vs_pysph.py --install-only")


def guarded(prog: str, body):
    """Install PySPH's environment if it is missing, check it, and return (0, body()); a
    Failure or an interrupt ends in one line on stderr instead, (1, None) or (130, None) —
    the frame of the scripts that run PySPH's examples (vs_pysph_dam_break.py,
    vs_pysph_cavity_accuracy.py)."""
    try:
        if not STAMP.exists():
            install()
        check_env()
        return 0, body()
    except Failure as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 1, None
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130, None


def _child(cmd, env, cwd=None) -> dict:
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=cwd)
    if p.returncode != 0:
        lines = (p.stderr.strip() or p.stdout.strip() or "no output").splitlines()
        raise Failure(f"{Path(cmd[1]).name if len(cmd) > 1 else cmd[0]} failed "
                      f"(exit {p.returncode}): {lines[-1]}")
    r = json.loads(p.stdout.strip().splitlines()[-1])
    if not r["umax"] < 10.0:  # NaN or a blow-up: a timing of a broken run means nothing
        raise Failure(f"{r['program']} blew up (max |u| = {r['umax']:g})")
    return r


def child_env(**extra: str) -> dict:
    """The environment of a timed child process, either program's: this one's, with
    ``extra``, less ``PYTHONDONTWRITEBYTECODE``. With it set (as some sandboxes do), every
    start recompiles each imported module's source, about 1.5 s of a short run's start-up
    here, for both programs; a Python install as users have it caches the bytecode."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra)
    return env


def _env(threads: int) -> dict:
    return child_env(NUMBA_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))


SPHSIM_KERNEL = "wendland"


def run_sphsim(nx: int, steps: int, threads: int) -> dict:
    return _child([sys.executable, "-c", SPHSIM_CHILD, str(nx), str(steps), SPHSIM_KERNEL],
                  _env(threads))


def run_pysph(nx: int, steps: int, threads: int, ghost_layers: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="vs_pysph_") as tmp:
        cmd = [str(ENV_PY), str(DRIVER), "--steps", str(steps), "--ghost-layers",
               str(ghost_layers), "--nx", str(nx), "-d", tmp]
        if threads > 1:
            cmd.append("--openmp")
        r = _child(cmd, _env(threads), cwd=tmp)
    r["threads"] = threads
    return r


def _ints(text: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}")
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"expected positive integers, got {text!r}")
    return out


def _now() -> str:
    import datetime
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _pss(r: dict) -> float:
    return r["n"] * r["steps"] / r["secs"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=_ints, default=[50, 100], help="fluid particles across (50,100)")
    ap.add_argument("--steps", type=int, default=1000, help="timed steps per run (1000)")
    ap.add_argument("--reps", type=int, default=3, help="runs of each program per row (3)")
    ap.add_argument("--threads", type=_ints, default=[1, 2], help="thread counts (1,2)")
    ap.add_argument("--pysph-ghost-layers", type=int, default=3,
                    help="PySPH solid layers kept (3: as sphsim; 0: all the example makes)")
    ap.add_argument("--sphsim-kernel", choices=("wendland", "quintic"), default="wendland",
                    help="sphsim's cavity: Wendland C2 at h = 1.5 dx, or PySPH's quintic "
                         "spline at h = dx; support 3 dx and Adami walls either way")
    ap.add_argument("--install-only", action="store_true", help="(re)install PySPH and stop")
    ap.add_argument("--json", default=None, metavar="PATH",
                    help="write the record here (a run without --quick writes "
                         "benchmarks/results/vs_pysph.json, which the performance page shows)")
    ap.add_argument("--quick", action="store_true", help="nx 50, 100 steps, 1 rep, 1 thread")
    a = ap.parse_args(argv)
    global SPHSIM_KERNEL
    SPHSIM_KERNEL = a.sphsim_kernel
    if a.quick:
        a.nx, a.steps, a.reps, a.threads = [50], 100, 1, [1]
    if a.steps < 1 or a.reps < 1:
        ap.error("--steps and --reps must be at least 1")
    started, load_before = _now(), list(os.getloadavg())
    try:
        if a.install_only or not STAMP.exists():
            install()
            if a.install_only:
                return 0
        check_env()
        rows = []
        for nx in a.nx:
            for t in a.threads:
                res = {"sphsim": [], "pysph": []}
                for rep in range(a.reps):
                    order = ("sphsim", "pysph") if rep % 2 == 0 else ("pysph", "sphsim")
                    for prog in order:
                        r = (run_sphsim(nx, a.steps, t) if prog == "sphsim"
                             else run_pysph(nx, a.steps, t, a.pysph_ghost_layers))
                        res[prog].append(r)
                        print(f"  nx {nx:>4}  threads {t}  rep {rep + 1}  {prog:<7}"
                              f"{r['n']:>7} particles  {r['steps']} steps  "
                              f"{r['secs']:8.2f} s stepping  {r['setup']:6.1f} s set-up  "
                              f"{_pss(r) / 1e6:7.3f} M particle-steps/s", flush=True)
                rows.append((nx, t, res))
    except Failure as e:
        print(f"vs_pysph: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("vs_pysph: interrupted", file=sys.stderr)
        return 130
    print()
    sk = ("Wendland C2 at h = 1.5 dx" if a.sphsim_kernel == "wendland"
          else "quintic spline at h = dx")
    print(f"sphsim vs PySPH {PYSPH.split('==')[1]}: lid-driven cavity, Re = 100; PySPH quintic "
          f"spline at h = dx, sphsim {sk} (support 3 dx for both); {a.steps} steps after 1 "
          f"warm-up step; {a.reps} runs each, alternating")
    print("particles = fluid + wall; M p-steps/s = particles × steps / stepping s; "
          "median [min–max]")
    head = (f"{'nx':>5}{'thr':>4}{'particles sphsim/PySPH':>24}{'steps':>7}"
            f"{'sphsim M p-steps/s':>26}{'PySPH M p-steps/s':>26}{'sphsim/PySPH':>14}")
    print(head)
    print("-" * len(head))
    out = []
    for nx, t, res in rows:
        cells = []
        for prog in ("sphsim", "pysph"):
            v = [_pss(r) / 1e6 for r in res[prog]]
            cells.append((statistics.median(v), min(v), max(v)))
        ns, npy = res["sphsim"][0]["n"], res["pysph"][0]["n"]
        fmt = [f"{m:.3f} [{lo:.3f}–{hi:.3f}]" for m, lo, hi in cells]
        print(f"{nx:>5}{t:>4}{f'{ns}/{npy}':>24}{a.steps:>7}{fmt[0]:>26}{fmt[1]:>26}"
              f"{cells[0][0] / cells[1][0]:>14.2f}")
        out.append({"nx": nx, "threads": t, "particles": [ns, npy], "steps": a.steps,
                    "reps": a.reps, "sphsim_kernel": a.sphsim_kernel,
                    "sphsim_mpss": list(cells[0]), "pysph_mpss": list(cells[1]),
                    "ratio": cells[0][0] / cells[1][0]})
    path = a.json or (None if a.quick else str(HERE / "results" / "vs_pysph.json"))
    if path:
        sys.path.insert(0, str(HERE))
        from run import peer_record, write_record
        write_record(Path(path), peer_record("vs_pysph", list(argv if argv is not None
                                                              else sys.argv[1:]),
                                             started, load_before, out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
