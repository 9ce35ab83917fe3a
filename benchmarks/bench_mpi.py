"""Strong and weak scaling of the distributed driver (sphsim.parallel), and a model for
large runs.

    python benchmarks/bench_mpi.py [--steps 4] [--repeats 2]
                                   [--only tg2d,box3d,tg2d_weak,box3d_weak] [--per-rank N]
    python benchmarks/bench_mpi.py --model-only        # ping-pong + prediction only

Strong scaling (``tg2d``, ``box3d``): a 2D Taylor–Green vortex of 10^6 particles
(taylor_green nx = 1000, doubly periodic, shifting on) and a 3D box of 10^6
(taylor_green3d nx = 100, triply periodic), each stepped on 1 rank and on 2 ranks; the
efficiency printed is t1 / (2 t2). Weak scaling (``tg2d_weak``, ``box3d_weak``): the same
cases with ``--per-rank`` particles a rank (default 5·10^5): 1 rank at nx = (N)^(1/d)
rounded (707 in 2D, 79 in 3D), 2 ranks at nx = (2N)^(1/d) (1000, 100); the efficiency
printed is t1 / t2 (1 for perfect weak scaling; the particle counts differ from N and 2N by
the rounding of nx, printed with them). A smaller ``--per-rank`` makes a quick check of the
benchmark itself, not a measurement.

Each run is one thread a rank, the 1- and 2-rank runs alternating, each in its own
``mpiexec``; per step it reports the time of the step and, from the domain's
counters, its parts: halo refresh, rebuild (migration + halo rebuild + neighbour rows),
migration and rebalancing alone, the gather + write of one output frame (rank 0), the halo
fraction (halo / owned particles) and the bytes a rank sends. The 1-rank runs also time the
plain single-process step (sphsim.integrators.StormerVerlet) on the same state.

The model (:func:`predict`) takes the per-particle compute cost of the 3D run, the
per-message latency α and bandwidth β of a ping-pong between two ranks of this machine, and
the halo of a cubic subdomain (a shell one search cell wide) and predicts the parallel
efficiency of a 3D run of 10^8 particles on 64 and 1,024 ranks; its assumptions are printed
with it.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
WORKLOADS = {"tg2d": ("taylor_green", 1000), "box3d": ("taylor_green3d", 100)}
# weak scaling: the case and its dimension (nx from the particles a rank, _nx)
WEAK = {"tg2d_weak": ("taylor_green", 2), "box3d_weak": ("taylor_green3d", 3)}
PER_RANK = 500_000


def _nx(name: str, ranks: int, per_rank: int) -> tuple[str, int]:
    """(case, nx) of workload ``name`` on ``ranks`` ranks."""
    if name in WORKLOADS:
        return WORKLOADS[name]
    case, d = WEAK[name]
    return case, int(round((ranks * per_rank) ** (1.0 / d)))


def _mpiexec():
    cand = Path(sys.executable).parent / "mpiexec"
    return str(cand) if cand.exists() else "mpiexec"


def inner(case: str, nx: int, steps: int) -> None:
    """One measurement, run under mpiexec: prints a JSON line on rank 0."""
    from mpi4py import MPI
    import numba
    from sphsim import runner
    from sphsim.io import ResultWriter
    from sphsim.integrators import StormerVerlet
    from sphsim.parallel.domain import FRAME_FIELDS, Domain
    from sphsim.parallel.model import DistributedVerlet, distribute
    from sphsim.shifting import Shifting
    numba.set_num_threads(1)
    comm = MPI.COMM_WORLD
    P, rank = comm.Get_size(), comm.Get_rank()
    mod, cfg = runner.configure(case, overrides={"nx": nx})
    setup = mod.build(cfg)
    shift = cfg.get("shifting", 0.0)
    res = {"case": case, "nx": nx, "ranks": P, "n": setup.state.n}
    t0 = time.perf_counter()
    dom = Domain(comm, setup.state, setup.model, verbose=rank == 0)
    model = distribute(setup.model, dom)
    integ = DistributedVerlet(model, Shifting(A=shift) if shift else None)
    st = dom.state
    integ.initialize(st)
    integ.step(st, setup.dt)             # (warm: every code path compiled or loaded)
    comm.Barrier()
    res["setup_s"] = time.perf_counter() - t0
    for k in dom.stats:
        dom.stats[k] = 0 * dom.stats[k]
    halo_frac, times = [], []
    for _ in range(steps):
        comm.Barrier()
        t = time.perf_counter()
        integ.step(st, setup.dt)
        comm.Barrier()
        times.append(time.perf_counter() - t)
        halo_frac.append((dom.nhf + dom.nhw) / max(dom.nof + dom.now, 1))
    s = dom.stats
    per = lambda v: comm.allreduce(v, op=MPI.MAX) / steps   # noqa: E731 (slowest rank)
    res.update(step_s=float(np.median(times)), step_min_s=float(min(times)),
               halo_s=per(s["halo_s"]), rebuild_s=per(s["rebuild_s"]),
               migrate_s=per(s["migrate_s"]), rebalance_s=per(s["rebalance_s"]),
               rebuilds=s["n_rebuild"], rebalances=s["n_rebalance"],
               halo_fraction=comm.allreduce(float(np.mean(halo_frac)), op=MPI.MAX),
               bytes_sent=per(float(s["halo_bytes"] + s["migrate_bytes"])),
               msgs=per(float(s["halo_msgs"])), neighbours=sorted(map(int, dom.send_f)))
    res["compute_s"] = res["step_s"] - res["halo_s"] - res["rebuild_s"]
    # one forced rebuild, with a forced rebalance in it (a few steps rarely see either);
    # the Verlet interval it amortises over: half the skin at the fastest particle's speed
    before = dict(s)
    dom.imbalance_at_balance, thr, dom.threshold = None, dom.threshold, 0.0
    comm.Barrier()
    t = time.perf_counter()
    model.update_neighbors(st, force=True)
    comm.Barrier()
    dom.threshold = thr
    one = lambda k: comm.allreduce(s[k] - before[k], op=MPI.MAX)   # noqa: E731
    res.update(rebuild_one_s=time.perf_counter() - t, migrate_one_s=one("migrate_s"),
               rebalance_one_s=one("rebalance_s"),
               migrate_one_bytes=one("migrate_bytes"))
    u2 = float(np.max(np.sum(st.u[: dom.nof] ** 2, axis=1))) if dom.nof else 0.0
    umax = math.sqrt(comm.allreduce(u2, op=MPI.MAX))
    half_skin = 0.5 * (model.search_radius - model.kernel.radius(model.h))
    res["rebuild_every"] = half_skin / max(umax * setup.dt, 1e-300)
    with tempfile.TemporaryDirectory() as d:
        comm.Barrier()
        t = time.perf_counter()
        dom.stats["gather_s"] = 0.0
        integ.sync(st)
        g = dom.gather(fields=FRAME_FIELDS)
        tg = time.perf_counter() - t
        if rank == 0:
            w = ResultWriter(Path(d) / "o", case=case, dim=st.dim, dx=model.dx, h=model.h,
                             config=cfg, durable=False)
            w.write_frame(g)
            w.close()
        comm.Barrier()
        res["gather_s"], res["output_s"] = tg, time.perf_counter() - t
    if P == 1:   # the plain single-process step on the same particles
        del dom, st, g
        setup = mod.build(cfg)
        sv = StormerVerlet(setup.model, Shifting(A=shift) if shift else None)
        sv.initialize(setup.state)
        sv.step(setup.state, setup.dt)
        ts = []
        for _ in range(steps):
            t = time.perf_counter()
            sv.step(setup.state, setup.dt)
            ts.append(time.perf_counter() - t)
        res["plain_step_s"] = float(np.median(ts))
    if rank == 0:
        print("RESULT " + json.dumps(res), flush=True)


def pingpong() -> None:
    """Under mpiexec -n 2: round-trip times for 8 B … 8 MiB; prints α (s) and β (B/s)."""
    from mpi4py import MPI
    comm = MPI.COMM_WORLD
    rank = comm.Get_rank()
    rows = []
    for size in [8, 64, 512, 4096, 32768, 262144, 2097152, 8388608]:
        buf = np.zeros(size // 8)
        reps = max(5, min(2000, int(2e8 / max(size, 1)) // 100))
        comm.Barrier()
        t = time.perf_counter()
        for _ in range(reps):
            if rank == 0:
                comm.Send(buf, dest=1)
                comm.Recv(buf, source=1)
            else:
                comm.Recv(buf, source=0)
                comm.Send(buf, dest=0)
        one_way = (time.perf_counter() - t) / reps / 2
        rows.append((size, one_way))
    if rank == 0:
        sz = np.array([r[0] for r in rows], float)
        tt = np.array([r[1] for r in rows])
        alpha = float(np.median(tt[sz <= 512]))
        beta = float(sz[-1] / (tt[-1] - alpha))
        print("PINGPONG " + json.dumps({"rows": rows, "alpha": alpha, "beta": beta}),
              flush=True)


def _launch(n: int, args: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               NUMBA_NUM_THREADS="1")
    r = subprocess.run([_mpiexec(), "-n", str(n), sys.executable, __file__, *args],
                       capture_output=True, text=True, env=env)
    for line in r.stdout.splitlines():
        if line.startswith(("RESULT ", "PINGPONG ")):
            return json.loads(line.split(" ", 1)[1])
    raise RuntimeError(f"run failed ({r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}")


def predict(inp: dict, alpha: float, beta: float, *, N: float = 1e8, ranks=(64, 1024),
            w: float = 3.3, kappa=(1.0, 1.5), cell_s: float = 5e-9) -> list:
    """Predicted efficiency E = t_work / (t_work + t_mpi) a step of a 3D run of N particles.

    A rank holds n = N/P particles in a cube of n^(1/3) spacings a side; its halo is the
    shell one search cell (w spacings: support 2h = 3 dx at h = 1.5 dx, + 10 % skin) wide,
    (n^(1/3) + 2w)^3 − n particles, times κ (1 for a cube; 1.5 for the ragged pieces of a
    Morton curve). ``inp`` (:func:`model_inputs`): work ``c_step`` a particle-step plus
    the neighbour search, ``c_search`` a particle every ``rebuild_every`` steps (both as on
    one rank). MPI overhead a step:
    ``refreshes`` halo refreshes of 26 messages (the cube's neighbours) at α each and the
    halo's ``halo_bytes`` a particle at β; at each rebuild the copies of migration and halo
    (``copy_pp`` a local particle), the halo's full records (``record_bytes`` a particle) at
    β and two all-to-alls of P α, and the search's cell counters, which span the whole
    domain on every rank (N / w³ cells at ``cell_s`` each); about six small collectives a
    step at 2 α log2 P each."""
    c_step, c_search, halo_bytes = inp["c_step"], inp["c_search"], inp["halo_bytes"]
    refreshes, rebuild_every, copy_pp = inp["refreshes"], inp["rebuild_every"], inp["copy_pp"]
    record_bytes = inp.get("record_bytes", 200.0)
    out = []
    for P in ranks:
        n = N / P
        s = n ** (1 / 3)
        work = c_step * n + c_search * n / rebuild_every
        for k in kappa:
            halo = k * ((s + 2 * w) ** 3 - n)
            t_halo = refreshes * 26 * alpha + halo * halo_bytes / beta
            t_reb = (copy_pp * (n + halo) + halo * record_bytes / beta
                     + 2 * P * alpha + cell_s * N / w ** 3) / rebuild_every
            t_coll = 6 * 2 * alpha * math.log2(P)
            e = work / (work + t_halo + t_reb + t_coll)
            out.append({"ranks": P, "kappa": k, "n_rank": n, "halo_fraction": halo / n,
                        "t_work": work, "t_halo": t_halo, "t_rebuild": t_reb,
                        "t_collectives": t_coll, "efficiency": e})
    return out


def model_inputs(runs: list, steps: int) -> dict:
    """The model's per-particle figures from the 3D runs (1 and 2 ranks)."""
    three = [r for r in runs if r.get("workload") == "box3d"]
    one = min((r for r in three if r["ranks"] == 1), key=lambda r: r["step_s"])
    two = min((r for r in three if r["ranks"] == 2), key=lambda r: r["step_s"])
    n2 = two["n"] / 2
    halo_n = two["halo_fraction"] * n2
    return {"c_step": one["compute_s"] / one["n"],
            "c_search": one["rebuild_one_s"] / one["n"],
            "halo_bytes": two["bytes_sent"] / max(halo_n, 1),
            "refreshes": two["msgs"] / max(1, len(two.get("neighbours", [1]))),
            "rebuild_every": min(two["rebuild_every"], 1e3),
            "copy_pp": (two["migrate_one_s"] + two["rebalance_one_s"]) / ((1 + two[
                "halo_fraction"]) * n2)}


def print_model(inp: dict, alpha: float, beta: float, label: str) -> list:
    pred = predict(inp, alpha, beta)
    print(f"model ({label}: α = {alpha * 1e6:.1f} µs, β = {beta / 1e9:.2f} GB/s): work "
          f"{inp['c_step'] * 1e6:.2f} µs a particle-step + search {inp['c_search'] * 1e6:.2f} "
          f"µs a particle every {inp['rebuild_every']:.1f} steps; {inp['halo_bytes']:.0f} B "
          f"a halo particle a step in {inp['refreshes']:.1f} refreshes; rebuild copies "
          f"{inp['copy_pp'] * 1e6:.2f} µs a local particle")
    for q in pred:
        print(f"  N = 1e8, {q['ranks']:5d} ranks, κ = {q['kappa']:.1f}: {q['n_rank']:.3g} a "
              f"rank, halo {q['halo_fraction']:.1%}; a step: work {q['t_work']:.3f} s, halo "
              f"{q['t_halo'] * 1e3:.2f} ms, rebuild {q['t_rebuild'] * 1e3:.2f} ms, "
              f"collectives {q['t_collectives'] * 1e3:.2f} ms: efficiency "
              f"{q['efficiency']:.2f}")
    return pred


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=4)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--only", default="tg2d,box3d,tg2d_weak,box3d_weak",
                   help=f"workloads, of {', '.join([*WORKLOADS, *WEAK])}")
    p.add_argument("--per-rank", type=int, default=PER_RANK,
                   help="particles a rank of the weak-scaling workloads (default 5e5)")
    p.add_argument("--model-only", action="store_true")
    p.add_argument("--inner", nargs=3, metavar=("CASE", "NX", "STEPS"), help=argparse.SUPPRESS)
    p.add_argument("--pingpong", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--json", default=None, help="also write the figures to this file")
    p.add_argument("--runs-from", default=None,
                   help="take the runs from this --json file (with --model-only)")
    a = p.parse_args(argv)
    if a.inner:
        inner(a.inner[0], int(a.inner[1]), int(a.inner[2]))
        return 0
    if a.pingpong:
        pingpong()
        return 0
    print(f"load average at start: {os.getloadavg()} on {os.cpu_count()} cores", flush=True)
    runs = []
    names = [n for n in a.only.split(",") if n]
    bad = [n for n in names if n not in WORKLOADS and n not in WEAK]
    if bad:
        p.error(f"unknown workload {bad[0]!r} (known: {', '.join([*WORKLOADS, *WEAK])})")
    if not a.model_only:
        for name in names:
            for rep in range(a.repeats):
                for n in (1, 2):         # alternating, so that a load change hits both
                    case, nx = _nx(name, n, a.per_rank)
                    r = _launch(n, ["--inner", case, str(nx), str(a.steps)])
                    r["workload"], r["load"] = name, os.getloadavg()[0]
                    runs.append(r)
                    print(_row(r), flush=True)
        for name in names:
            print(_summary(name, runs), flush=True)
    if a.runs_from:
        runs = json.loads(Path(a.runs_from).read_text())["runs"]
    load = os.getloadavg()[0]
    pp = _launch(2, ["--pingpong"])
    print(f"ping-pong (2 ranks, this machine): α = {pp['alpha'] * 1e6:.2f} µs, "
          f"β = {pp['beta'] / 1e9:.2f} GB/s", flush=True)
    preds = {}
    if any(r.get("workload") == "box3d" for r in runs):
        inp = model_inputs(runs, a.steps)
        preds["measured"] = print_model(inp, pp["alpha"], pp["beta"],
                                        f"this machine's ping-pong, load {load:.0f}")
        # an unloaded cluster: an HDR InfiniBand link (α 2 µs, β 10 GB/s) and compute at
        # this machine's single-core speed without the load (the figures above ÷ the load
        # factor: loadavg / cores)
        f = max(1.0, load / (os.cpu_count() or 1))
        inp_u = dict(inp, c_step=inp["c_step"] / f, c_search=inp["c_search"] / f,
                     copy_pp=inp["copy_pp"] / f)
        preds["cluster"] = print_model(inp_u, 2e-6, 10e9,
                                       f"assumed interconnect, compute ÷ {f:.1f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"runs": runs, "pingpong": pp, "model": preds},
                                           indent=1))
    return 0


def _summary(name: str, runs: list) -> str:
    """The scaling line of one workload: best steps on 1 and 2 ranks and the efficiency
    (strong: t1 / (2 t2); weak, the same particles a rank: t1 / t2)."""
    one = [r for r in runs if r["workload"] == name and r["ranks"] == 1]
    two = [r for r in runs if r["workload"] == name and r["ranks"] == 2]
    t1 = min(r["step_s"] for r in one)
    t2 = min(r["step_s"] for r in two)
    plain = min(r["plain_step_s"] for r in one)
    if name in WEAK:
        return (f"{name}: weak scaling, {one[0]['n']} particles on 1 rank (nx {one[0]['nx']}),"
                f" {two[0]['n']} on 2 ranks (nx {two[0]['nx']}, {two[0]['n'] / 2:.0f} a rank):"
                f" best step 1 rank {t1:.3f} s, 2 ranks {t2:.3f} s: efficiency t1/t2 "
                f"{t1 / t2:.2f} (per particle {t1 / one[0]['n'] * two[0]['n'] / (2 * t2):.2f});"
                f" plain single-process step {plain:.3f} s")
    return (f"{name}: best step 1 rank {t1:.3f} s, 2 ranks {t2:.3f} s: speed-up "
            f"{t1 / t2:.2f}, efficiency {t1 / (2 * t2):.2f}; plain single-process "
            f"step {plain:.3f} s")


def _row(r: dict) -> str:
    return (f"{r['workload']:10s} {r['ranks']} rank(s), {r['n']} particles: step "
            f"{r['step_s']:.3f} s (compute {r['compute_s']:.3f}, halo {r['halo_s']:.3f}, "
            f"rebuild {r['rebuild_s']:.3f} of which migration {r['migrate_s']:.3f} and "
            f"rebalancing {r['rebalance_s']:.3f}); {r['rebuilds']} rebuilds; a forced "
            f"rebuild {r.get('rebuild_one_s', 0):.2f} s (migration "
            f"{r.get('migrate_one_s', 0):.2f}, rebalancing {r.get('rebalance_one_s', 0):.2f}"
            f"), due every {r.get('rebuild_every', 0):.0f} steps; output frame "
            f"{r['output_s']:.2f} s (gather {r['gather_s']:.2f}); halo fraction "
            f"{r['halo_fraction']:.3f}; {r['bytes_sent'] / 1e6:.2f} MB sent a step; load "
            f"{r['load']:.1f}" + (f"; plain step {r['plain_step_s']:.3f} s"
                                  if "plain_step_s" in r else ""))


if __name__ == "__main__":
    sys.exit(main())
