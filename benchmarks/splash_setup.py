"""SPlisHSPlasH's side of ``vs_splishsplash.py``: its environment, the scene, a run.

- :func:`install` / :func:`check_env`: ``benchmarks/splash-env``, a venv holding the
  ``pysplishsplash`` 2.19.0 wheel (cp311 manylinux), made on first use;
- :func:`gl_preload`: the system GL libraries the wheel's module needs loaded before it
  (without them its import segfaults);
- :func:`scene`: the scene JSON and the tank's OBJ, written from sphsim's ``dam_break3d``
  parameters (see ``vs_splishsplash.py``'s docstring for each choice);
- :func:`run_splash`: one run in a fresh process through the driver
  ``vs_splishsplash/splash_dam_break.py``, its JSON record back.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from vs_pysph import Failure as PeerFailure, pip_install  # noqa: E402

HERE = Path(__file__).resolve().parent
ENV = HERE / "splash-env"
ENV_PY = ENV / "bin" / "python"
STAMP = ENV / ".installed"
LOG = ENV / "install.log"
DRIVER = HERE / "vs_splishsplash" / "splash_dam_break.py"
SPLASH = "pysplishsplash==2.19.0"
GL_LIBS = ("libGLdispatch.so.0", "libGLX.so.0", "libOpenGL.so.0", "libGL.so.1")
# SPlisHSPlasH's fixed step as a Courant number δt c0 / (2 dx) (2 dx: its support radius):
# the largest stable step --bisect finds at nx = 30, 5.0e-5 s (5.3e-5 s is unstable), in
# these units, rounded down (vs_splishsplash.py's docstring)
SPLASH_COURANT = 0.1389


class Failure(Exception):
    """A one-line reason; main prints it and exits 1."""


# ---------------------------------------------------------------------------- environment

def gl_preload() -> str:
    """The LD_PRELOAD value that lets the wheel's module load: the system's GL libraries
    (:data:`GL_LIBS`), from the first system library folder that holds all four."""
    multiarch = sysconfig.get_config_var("MULTIARCH") or "x86_64-linux-gnu"
    dirs = [f"/usr/lib/{multiarch}", f"/lib/{multiarch}", "/usr/lib64", "/usr/lib"]
    for d in dirs:
        paths = [Path(d) / name for name in GL_LIBS]
        if all(p.exists() for p in paths):
            return ":".join(str(p) for p in paths)
    raise Failure(f"the system GL libraries {', '.join(GL_LIBS)} (which SPlisHSPlasH's wheel "
                  f"needs preloaded) are not in {', '.join(dirs)}; install libgl1 and "
                  "libopengl0")


def _splash_env(threads: int) -> dict:
    env = dict(os.environ)
    env.update(LD_PRELOAD=gl_preload(), OMP_NUM_THREADS=str(threads))
    return env


def _pip(*args: str) -> None:
    try:
        pip_install(ENV_PY, LOG, "SPlisHSPlasH", *args)
    except PeerFailure as e:      # this module's Failure, which its callers catch
        raise Failure(str(e)) from None


def _python311() -> str:
    """A Python 3.11 to build the environment on (the wheel is cp311)."""
    cands = [getattr(sys, "_base_executable", sys.executable), sys.executable,
             shutil.which("python3.11") or ""]
    for c in cands:
        if not c:
            continue
        p = subprocess.run([c, "-c", "import sys; print(sys.version_info[:2] == (3, 11))"],
                           capture_output=True, text=True)
        if p.stdout.strip() == "True":
            return c
    raise Failure("SPlisHSPlasH's 2.19.0 wheel is for CPython 3.11; no python3.11 found")


def install() -> float:
    """Create benchmarks/splash-env with the pysplishsplash wheel; returns the seconds."""
    t0 = time.perf_counter()
    if ENV.exists():
        shutil.rmtree(ENV)
    p = subprocess.run([_python311(), "-m", "venv", str(ENV)], capture_output=True, text=True)
    if p.returncode != 0:
        raise Failure(f"cannot create {ENV}: {(p.stderr or p.stdout).strip()[-200:]}")
    print(f"vs_splishsplash: installing {SPLASH} into {ENV} (log {LOG})", flush=True)
    _pip("--only-binary", ":all:", SPLASH)
    check_env()
    secs = time.perf_counter() - t0
    STAMP.write_text(f"{SPLASH} installed in {secs:.0f} s\n")
    print(f"vs_splishsplash: {SPLASH} installed in {secs:.0f} s", flush=True)
    return secs


def check_env() -> None:
    if not ENV_PY.exists():
        raise Failure(f"no SPlisHSPlasH environment at {ENV} "
                      f"(run: python benchmarks/vs_splishsplash.py --install-only)")
    p = subprocess.run([str(ENV_PY), "-c", "import pysplishsplash"], capture_output=True,
                       text=True, env=_splash_env(1))
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
        raise Failure(f"SPlisHSPlasH environment at {ENV} does not import ({last}); "
                      f"reinstall: python benchmarks/vs_splishsplash.py --install-only")


# ---------------------------------------------------------------------------- the scene

def case_setup(nx: int, h_over_dx: float = 1.5):
    """sphsim's dam_break3d at ``nx``: (cfg, Setup)."""
    from sphsim.runner import configure
    mod, cfg = configure("dam_break3d", overrides={"nx": nx, "h_over_dx": h_over_dx})
    return cfg, mod.build(cfg)


def _open_box_obj(lo, hi) -> str:
    """An OBJ of the open-top box [lo, hi] (y up): the floor and four sides, two
    triangles each."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
         (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    quads = [(1, 2, 6, 5), (1, 4, 3, 2), (5, 6, 7, 8), (1, 5, 8, 4), (2, 3, 7, 6)]
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v]
    for a, b, c, d in quads:
        lines += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    return "\n".join(lines) + "\n"


def scene(nx: int, dt: float, folder: Path) -> dict:
    """Write SPlisHSPlasH's scene of sphsim's dam_break3d at ``nx`` into ``folder``
    (scene.json, tank.obj); returns {path, lo, hi, dx, a, g, n_fluid} (lo/hi: the tank,
    where every fluid particle must stay)."""
    import numpy as np
    cfg, s = case_setup(nx)
    if cfg["z_sides"] != "walls" or cfg["wall"] != "adami":
        raise Failure("the scene is written for dam_break3d's default z walls and Adami walls")
    m = s.model
    dx, a, g = float(m.dx), float(cfg["a"]), float(cfg["g"])
    fl = s.state.kind == 0
    xf = s.state.x[fl]
    top = xf.max(axis=0) + 0.5 * dx          # the column's far corner: (a, 2a, depth)
    lo, hi = s.domain                        # the centres of sphsim's first wall layer
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float).copy()
    hi[1] = cfg["tank_height"] * a           # open top: the side walls' height
    r = 0.5 * dx
    obj = folder / "tank.obj"
    obj.write_text(_open_box_obj(lo, hi))
    eos = m.eos
    sc = {
        "Configuration": {
            "particleRadius": r, "sim2D": False, "simulationMethod": 0,
            "gravitation": [0.0, -g, 0.0], "timeStepSize": dt, "cflMethod": 0,
            "boundaryHandlingMethod": 0, "enableZSort": True,
            "enablePartioExport": False, "enableVTKExport": False,
            "enableRigidBodyExport": False, "enableStateExport": False,
            "WCSPH": {"stiffness": eos.rho0 * eos.c0 ** 2 / eos.xi, "exponent": eos.xi},
        },
        "Materials": [{"id": "Fluid", "density0": eos.rho0, "viscosityMethod": 1,
                       "viscosity": float(m.nu), "viscosityBoundary": 0.0}],
        "RigidBodies": [{"geometryFile": str(obj), "translation": [0, 0, 0],
                         "scale": [1, 1, 1], "isDynamic": False, "isWall": True,
                         "samplingMode": 1}],
        # regular sampling puts particles at start + (i + 1) 2r, i < round(size / 2r) − 1:
        # from −dx/2 to the column's far corner + dx/2 that is sphsim's (i + ½) dx
        "FluidBlocks": [{"denseMode": 0, "start": [-r, -r, -r],
                         "end": [float(v + r) for v in top]}],
    }
    path = folder / "scene.json"
    path.write_text(json.dumps(sc, indent=1))
    hi_chk = hi.copy()
    hi_chk[1] = np.inf                      # open top: only the floor and sides bound it
    return {"path": path, "lo": lo, "hi": hi_chk, "dx": dx, "a": a, "g": g,
            "n_fluid": int(fl.sum()), "c0": float(eos.c0), "stiffness":
            sc["Configuration"]["WCSPH"]["stiffness"]}


def splash_dt(nx: int) -> float:
    _, s = case_setup(nx)
    return SPLASH_COURANT * 2 * s.model.dx / s.model.eos.c0


# ---------------------------------------------------------------------------- the runs

def run_splash(sc: dict, warm: float, meas: float, threads: int, tmp: Path,
               frames: float = 0.0, check_every: int = 1) -> dict:
    out = tmp / f"splash_{time.monotonic_ns()}.json"
    cmd = [str(ENV_PY), str(DRIVER), str(sc["path"]), str(out), "--warmup", repr(warm),
           "--measure", repr(meas), "--check-every", str(check_every),
           "--lo=" + ",".join(repr(float(v)) for v in sc["lo"]),
           "--hi=" + ",".join(repr(float(v)) for v in sc["hi"])]
    if frames:
        cmd += ["--frames", repr(frames), "--frames-file", str(out.with_suffix(".npz"))]
    p = subprocess.run(cmd, capture_output=True, text=True, env=_splash_env(threads), cwd=tmp)
    if p.returncode != 0 or not out.exists():
        lines = (p.stderr.strip() or p.stdout.strip() or "no output").splitlines()
        raise Failure(f"SPlisHSPlasH failed (exit {p.returncode}): {lines[-1]}")
    r = json.loads(out.read_text())
    r["threads"] = threads
    if frames:
        r["frames_file"] = str(out.with_suffix(".npz"))
    return r


def t_unit(sc: dict) -> float:
    """Martin & Moyce's time unit: T = t × t_unit(sc)."""
    return math.sqrt(2 * sc["g"] / sc["a"])
