"""Runs a SPlisHSPlasH scene headless through its Python API and reports as JSON.

Run by ``benchmarks/vs_splishsplash.py`` in SPlisHSPlasH's own environment
(``benchmarks/splash-env``, with the system GL libraries preloaded), never imported:

    python splash_dam_break.py SCENE.json OUT.json --warmup T0 --measure T1
                               [--frames DT --frames-file F.npz] [--lo X,Y,Z --hi X,Y,Z]

The scene's ``stopAt`` is ignored: the run stops at T0 + T1 simulated seconds (or at the first
unhealthy step). A post-step callback stamps the wall time after every step; the stepping
time is the span between the last stamp at or before T0 and the last stamp, so the first
steps (the boundary volumes, the first neighbour search) are the warm-up. After the last
step the callback counts each fluid particle's neighbours from SPlisHSPlasH's own lists
(fluid and boundary point sets, ``Simulation.numberOfNeighbors``): the pairs its sweeps
evaluate. Health, checked every step: no NaN and every fluid particle inside [lo, hi] (the
tank); the run stops at the first failure and says so. With ``--frames DT`` the fluid
positions every DT simulated seconds go to ``--frames-file`` (for the surge front).
"""
import argparse
import json
import math
import time

import numpy as np
import pysplishsplash as sph


def field(fm, name, n):
    """The first n rows of a fluid field (float32, n × 3), copied out of its buffer."""
    return np.array(np.asarray(fm.getFieldBuffer(name))[:n], dtype=float)


def positions(fm, n):
    return field(fm, "position", n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--warmup", type=float, required=True)
    ap.add_argument("--measure", type=float, required=True)
    ap.add_argument("--frames", type=float, default=0.0)
    ap.add_argument("--frames-file", default="")
    ap.add_argument("--lo", default="")
    ap.add_argument("--hi", default="")
    ap.add_argument("--check-every", type=int, default=1)
    a = ap.parse_args()
    lo = np.array([float(v) for v in a.lo.split(",")]) if a.lo else None
    hi = np.array([float(v) for v in a.hi.split(",")]) if a.hi else None
    t_end = a.warmup + a.measure
    base = sph.Exec.SimulatorBase()
    base.init(sceneFile=a.scene, useCache=False, outputDir=str(a.out) + ".d",
              initialPause=False, useGui=False, stopAt=t_end)
    t_setup = time.perf_counter()
    base.initSimulation()
    rec = {"stamps": [], "cpu": [], "times": [], "frames_t": [], "frames_x": [], "bad": None,
           "next_frame": 0.0}

    def after_step():
        now = time.perf_counter()
        sim = sph.Simulation.getCurrent()
        t = sph.TimeManager.getCurrent().getTime()
        rec["stamps"].append(now)
        rec["cpu"].append(time.process_time())
        rec["times"].append(t)
        fm = sim.getFluidModel(0)
        n = fm.numActiveParticles()
        step = len(rec["stamps"])
        want_frame = a.frames > 0 and t >= rec["next_frame"] - 1e-9
        if rec["bad"] is None and (step % a.check_every == 0 or want_frame or t >= t_end):
            x = positions(fm, n)
            if not np.isfinite(x).all():
                rec["bad"] = f"NaN at t = {t:.6g} s (step {step})"
            elif lo is not None and ((x < lo) | (x > hi)).any():
                k = int(np.nonzero(((x < lo) | (x > hi)).any(axis=1))[0].size)
                rec["bad"] = f"{k} fluid particles left the tank at t = {t:.6g} s (step {step})"
            if want_frame:
                rec["frames_t"].append(t)
                rec["frames_x"].append(x.astype(np.float32))
                rec["next_frame"] += a.frames
            if rec["bad"] is not None:   # stop: stopAt below the current time ends the run
                base.setValueFloat(base.STOP_AT, t * 0.5)
        rec["t"] = t

    base.setTimeStepCB(after_step)
    base.runSimulation()
    sim = sph.Simulation.getCurrent()
    fm = sim.getFluidModel(0)
    n = fm.numActiveParticles()
    nb = [sim.numberOfNeighbors(0, ps, i) for i in range(n)
          for ps in range(sim.numberOfPointSets())]
    n_bnd = sum(sim.getBoundaryModel(b).numberOfParticles()
                for b in range(sim.numberOfBoundaryModels()))
    x = positions(fm, n)
    v = field(fm, "velocity", n)
    stamps, times = np.array(rec["stamps"]), np.array(rec["times"])
    i0 = int(np.searchsorted(times, a.warmup + 1e-12)) - 1   # last step at or before T0
    i0 = max(i0, 0)
    ts = sim.getTimeStep()
    out = {
        "program": "SPlisHSPlasH", "version": "2.19.0", "n_fluid": n, "n_boundary": n_bnd,
        "steps_total": len(stamps), "steps": len(stamps) - 1 - i0,
        "secs": float(stamps[-1] - stamps[i0]) if len(stamps) > 1 else math.nan,
        "cpu_secs": float(rec["cpu"][-1] - rec["cpu"][i0]) if len(stamps) > 1 else math.nan,
        "sim_secs": float(times[-1] - times[i0]) if len(times) > 1 else 0.0,
        "t_end": float(times[-1]) if len(times) else 0.0,
        "setup": float(stamps[0] - t_setup) if len(stamps) else math.nan,
        "dt": float(sph.TimeManager.getCurrent().getTimeStepSize()),
        "neighbours": float(np.sum(nb)) / max(n, 1),
        "neighbours_fluid": float(np.sum(nb[0::max(sim.numberOfPointSets(), 1)])) / max(n, 1),
        "umax": float(np.sqrt((v ** 2).sum(axis=1)).max()) if n else math.nan,
        "bad": rec["bad"],
        "support_radius": float(sim.getSupportRadius()),
        "particle_radius": float(sim.getParticleRadius()),
        "kernel": int(sim.getValueInt(sim.KERNEL_METHOD)),
        "grad_kernel": int(sim.getValueInt(sim.GRAD_KERNEL_METHOD)),
        "boundary_method": int(sim.getValueInt(sim.BOUNDARY_HANDLING_METHOD)),
        "method": int(sim.getValueInt(sim.SIMULATION_METHOD)),
        "stiffness": float(ts.getValueFloat(sph.TimeStepWCSPH.STIFFNESS)),
        "exponent": float(ts.getValueFloat(sph.TimeStepWCSPH.EXPONENT)),
        "mass": float(fm.getMass(0)), "x_lo": x.min(axis=0).tolist(),
        "x_hi": x.max(axis=0).tolist(),
    }
    if a.frames_file:
        np.savez_compressed(a.frames_file, t=np.array(rec["frames_t"]),
                            x=np.array(rec["frames_x"]))
    with open(a.out, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
