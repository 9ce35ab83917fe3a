"""Runs the device path under numba-cuda's simulator for tests/test_gpu.py, in a process of
its own (NUMBA_ENABLE_CUDASIM must be set before numba.cuda is imported, and the rest of the
suite must not see the simulator). Prints one JSON object on its last line.

    NUMBA_ENABLE_CUDASIM=1 python tests/_gpu_worker.py compare CASE NX STEPS [key=value ...]
    NUMBA_ENABLE_CUDASIM=1 python tests/_gpu_worker.py momentum
    NUMBA_ENABLE_CUDASIM=1 python tests/_gpu_worker.py health
    NUMBA_ENABLE_CUDASIM=1 python tests/_gpu_worker.py batch '[["name", "compare", ...], ...]'
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np


def _setup(case, nx, over):
    from sphsim.runner import configure
    mod, cfg = configure(case, overrides={"nx": nx, **over})
    return mod.build(cfg), cfg


def _shifting(cfg):
    from sphsim.shifting import Shifting
    a = cfg.get("shifting", 0.0)
    return Shifting(A=a) if a else None


def agreement(a, b, eos) -> dict:
    """max |device − CPU| over the fluid, per field: x over max|x|, u over max|u|, ρ over
    ρ0, p over ρ0 c0² (dp/dρ ≈ c0²: the pressure's error is the density's, times c0²)."""
    nf = a.n_fluid
    out = {}
    for f, scale in (("x", np.abs(a.x[:nf]).max()), ("u", np.abs(a.u[:nf]).max()),
                     ("rho", eos.rho0), ("p", eos.rho0 * eos.c0 ** 2)):
        d = np.abs(getattr(a, f)[:nf] - getattr(b, f)[:nf]).max()
        out[f] = float(d / scale) if scale > 0 else float(d)
    return out


def compare(case, nx, steps, over, precision="float64") -> dict:
    from sphsim.gpu.stepper import DeviceStepper
    from sphsim.integrators import StormerVerlet
    s1, cfg = _setup(case, nx, over)
    s2, _ = _setup(case, nx, over)
    # the CPU's gather: the device's sweeps gather too, so the two sum each row's terms in
    # the same order but for the CPU's reassociation (the pair-once sweep against the
    # gather: tests/test_pair_once.py)
    s1.model.sweep = "gather"
    cpu = StormerVerlet(s1.model, _shifting(cfg))
    dev = DeviceStepper(s2.model, _shifting(cfg), precision=precision)
    for integ, s in ((cpu, s1), (dev, s2)):
        integ.initialize(s.state)
        for _ in range(steps):
            integ.step(s.state, s.dt)
        integ.sync(s.state)
    return {"agreement": agreement(s1.state, s2.state, s1.model.eos), "n": s1.state.n,
            "n_fluid": s1.state.n_fluid, "builds": [s1.model.n_builds, dev.n_builds],
            "steps": s2.state.step}


def momentum() -> dict:
    """Σ m u of a periodic box (Taylor–Green plus a uniform drift and random noise, so that
    nothing vanishes by symmetry) before and after 20 device steps."""
    from sphsim.gpu.stepper import DeviceStepper
    s, cfg = _setup("taylor_green", 6, {"h_over_dx": 1.0})
    st = s.state
    rng = np.random.default_rng(7)
    st.u[:] += np.array([0.3, -0.2]) + 0.05 * rng.standard_normal(st.u.shape)
    p0 = (st.m[:, None] * st.u).sum(0)
    dev = DeviceStepper(s.model, None)
    dev.initialize(st)
    for _ in range(20):
        dev.step(st, s.dt)
    dev.sync(st)
    p1 = (st.m[:, None] * st.u).sum(0)
    return {"p0": p0.tolist(), "p1": p1.tolist(),
            "scale": float((st.m * np.linalg.norm(st.u, axis=1)).sum())}


def health() -> dict:
    """The device check's message and the CPU check's on the same broken states."""
    from types import SimpleNamespace
    from sphsim.gpu.health import DeviceHealthCheck
    from sphsim.gpu.stepper import DeviceStepper
    from sphsim.monitors import HealthCheck
    s, cfg = _setup("cavity", 6, {})
    st = s.state
    dev = DeviceStepper(s.model, None)
    dev.initialize(st)
    out = {}
    for what, row, value in (("nan", 7, np.nan), ("density", 11, 1.5), ("outside", 5, 9.0)):
        bad = st.copy()
        if what == "nan":
            bad.u[row, 1] = value
        elif what == "density":
            bad.rho[row] = value * s.model.eos.rho0
        else:
            bad.x[row, 0] = value
        dev.upload(bad)
        kw = dict(rho0=s.model.eos.rho0, domain=(np.zeros(2), np.ones(2)), stream=sys.stderr)
        sim = SimpleNamespace(state=bad)
        chk = DeviceHealthCheck(dev, **kw)
        chk.start(st)
        out[what] = [chk(sim), HealthCheck(**kw)(sim),
                     bool(np.array_equal(dev.u.copy_to_host(), st.u))]  # (restored)
    return out


def cli(root) -> dict:
    """``sphsim run`` / ``resume`` with --device cuda (the fluid re-sorted on the device every
    2 steps): a run stopped at step 4 and resumed to 8 against one run to 8, and against the
    CPU run to 8. Returns the exit codes and the final frames' differences."""
    from pathlib import Path

    from sphsim.cli import main as sphsim
    from sphsim.io import open_result
    args = ["taylor_green", "--nx", "6", "--set", "h_over_dx=1.0", "--set", "reorder_every=2",
            "--quiet"]
    root = Path(root)
    rc = [sphsim(["run", *args, "--steps", "4", "--out", str(root / "a"), "--device", "cuda"]),
          sphsim(["resume", str(root / "a"), "--steps", "8", "--device", "cuda", "--quiet"]),
          sphsim(["run", *args, "--steps", "8", "--out", str(root / "b"), "--device", "cuda"]),
          sphsim(["run", *args, "--steps", "8", "--out", str(root / "c")])]
    f = {k: open_result(root / k).frame(-1) for k in "abc"}
    same = all(np.array_equal(f["a"][q], f["b"][q])
               for q in ("position", "velocity", "density", "pressure"))
    dcpu = max(float(np.abs(f["b"][q] - f["c"][q]).max() / max(np.abs(f["c"][q]).max(), 1e-300))
               for q in ("position", "velocity", "density"))
    steps = [int(open_result(root / k).steps[-1]) for k in "abc"]
    return {"rc": rc, "resume_identical": bool(same), "vs_cpu": dcpu, "steps": steps}


def batch(jobs) -> dict:
    import tempfile
    out = {}
    for name, cmd, *a in jobs:
        t0 = time.process_time()
        if cmd == "compare":
            over = dict(x.split("=", 1) for x in a[3:])
            prec = over.pop("precision", "float64")
            r = compare(a[0], int(a[1]), int(a[2]), over, prec)
        elif cmd == "cli":
            with tempfile.TemporaryDirectory() as d:
                r = cli(d)
        else:
            r = {"momentum": momentum, "health": health}[cmd]()
        r["cpu_s"] = time.process_time() - t0
        out[name] = r
    return out


def main(argv):
    t0 = time.process_time()
    cmd = argv[0]
    if cmd == "compare":
        over = dict(a.split("=", 1) for a in argv[4:])
        prec = over.pop("precision", "float64")
        res = compare(argv[1], int(argv[2]), int(argv[3]), over, prec)
    elif cmd == "momentum":
        res = momentum()
    elif cmd == "health":
        res = health()
    elif cmd == "batch":
        res = batch(json.loads(argv[1]))
    else:
        raise SystemExit(f"unknown command {cmd}")
    res["cpu_s"] = time.process_time() - t0
    print(json.dumps(res))


if __name__ == "__main__":
    main(sys.argv[1:])
