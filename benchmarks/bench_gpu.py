"""Full-step speed of the device path (sphsim.gpu) against the CPU path, one table.

Workloads (benchmarks/workloads.py, built as for bench_solver.py): 2D Taylor–Green at 10^6
and 10^7 particles, the lid-driven cavity (default configuration: Adami walls, shifting,
transport stress) at nx = 400, a 3D periodic box at 10^6 and 10^7 particles — each on the
device in float64 and in float32 storage, and on the CPU (numba, all cores) for the ratio.

Columns: workload, precision, particles, listed pairs per particle (fluid rows of the Verlet
list, self pair and skin included: what each sweep evaluates), steps timed, seconds,
particle-steps per second, pair evaluations per second (listed fluid pairs × 2 sweeps — force
and density rate — × steps / seconds), device memory per particle (what the stepper holds:
state, buffers, list; and the driver's count of used memory before and after), and the speed
over the CPU path's. The device figures time whole steps (cuda.synchronize() around them),
after a warm-up of 2 steps that compiles every kernel; the state stays on the device.
The CPU runs take fewer steps (--cpu-steps) and skip 10^7 unless --cpu-all.

    python benchmarks/bench_gpu.py [--tiny] [--only taylor_green,box3d] [--cpu-all]

``--tiny`` runs every row at a few hundred particles for 2 steps: a check, under
NUMBA_ENABLE_CUDASIM=1 on a machine without a GPU, that the script runs end to end.
Sized to run in under five minutes on one H100 (most of it: building 10^7-particle set-ups
on the host and the CPU reference runs).
"""
from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "src"))

FULL = [("taylor_green", 10 ** 6), ("taylor_green", 10 ** 7), ("cavity", 400),
        ("box3d", 10 ** 6), ("box3d", 10 ** 7)]
TINY = [("taylor_green", 400), ("cavity", 8), ("box3d", 343)]


def _steps(n: int, tiny: bool) -> int:
    """Timed steps: about 2·10^8 particle-steps a row (a few seconds on a GPU)."""
    return 2 if tiny else max(10, min(200, int(2e8 / n)))


def run_device(kind, n, precision, steps):
    from numba import cuda
    from sphsim.gpu.stepper import DeviceStepper
    from workloads import build
    st, model, dt, shift = build(kind, n)
    used0 = _used(cuda)
    dev = DeviceStepper(model, shift, precision=precision)
    dev.initialize(st)
    for _ in range(2):
        dev.step(st, dt)
    cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        dev.step(st, dt)
    cuda.synchronize()
    secs = time.perf_counter() - t0
    cnt = dev.nb.cnt.copy_to_host()[: dev.nf]
    row = {"n": st.n, "nf": st.n_fluid, "pairs": int(cnt.sum()), "steps": steps, "s": secs,
           "bytes": dev.nbytes(), "used": _used(cuda) - used0}
    del dev
    gc.collect()
    from sphsim.gpu import simulated
    if not simulated():   # (free the row's memory now: numba defers deallocations)
        cuda.current_context().deallocations.clear()
    return row


def run_cpu(kind, n, steps):
    from sphsim.integrators import StormerVerlet
    from workloads import build
    st, model, dt, shift = build(kind, n)
    integ = StormerVerlet(model, shift)
    integ.initialize(st)
    integ.step(st, dt)   # (compiles, or loads from the cache)
    t0 = time.perf_counter()
    for _ in range(steps):
        integ.step(st, dt)
    secs = time.perf_counter() - t0
    pairs = int(model.neighbors.counts()[: st.n_fluid].sum())
    return {"n": st.n, "nf": st.n_fluid, "pairs": pairs, "steps": steps, "s": secs}


def _used(cuda):
    from sphsim.gpu import simulated
    if simulated():
        return 0
    try:
        free, total = cuda.current_context().get_memory_info()
        return total - free
    except Exception:   # (the simulator has no memory count)
        return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tiny", action="store_true")
    p.add_argument("--only", default="")
    p.add_argument("--cpu-steps", type=int, default=3)
    p.add_argument("--cpu-all", action="store_true")
    a = p.parse_args(argv)
    from sphsim.config import ConfigError
    from sphsim.gpu import device_name, require
    try:
        require()
    except ConfigError as e:   # a machine without a device: nothing to measure, no failure
        print(f"not measured: {e}")
        return 0
    rows = TINY if a.tiny else FULL
    if a.only:
        keep = set(a.only.split(","))
        rows = [r for r in rows if r[0] in keep]
    print(f"device: {device_name()}")
    print(f"{'workload':<13} {'prec':<8} {'particles':>10} {'pairs/p':>8} {'steps':>6} "
          f"{'s':>7} {'Mp-steps/s':>11} {'Gpairs/s':>9} {'B/particle':>10} "
          f"{'used B/p':>9} {'x CPU':>7}", flush=True)
    for kind, n in rows:
        cpu = None
        if a.tiny or a.cpu_all or n <= 2 * 10 ** 6:
            cpu = run_cpu(kind, n, 2 if a.tiny else a.cpu_steps)
            _print(kind, "cpu", cpu, None)
        for prec in ("float64", "float32"):
            r = run_device(kind, n, prec, _steps(n, a.tiny))
            _print(kind, prec, r, cpu)
    return 0


def _print(kind, prec, r, cpu):
    pss = r["n"] * r["steps"] / r["s"]
    pairs = 2 * r["pairs"] * r["steps"] / r["s"]
    per = r["pairs"] / max(1, r.get("nf", r["n"]))
    mem = f"{r['bytes'] / r['n']:>10.0f}" if "bytes" in r else f"{'':>10}"
    used = f"{r['used'] / r['n']:>9.0f}" if r.get("used") else f"{'':>9}"
    ratio = ""
    if cpu is not None and prec != "cpu":
        ratio = f"{pss / (cpu['n'] * cpu['steps'] / cpu['s']):>7.1f}"
    print(f"{kind:<13} {prec:<8} {r['n']:>10} {per:>8.1f} {r['steps']:>6} {r['s']:>7.2f} "
          f"{pss / 1e6:>11.2f} {pairs / 1e9:>9.3f} {mem} {used} {ratio}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
