"""Output of a distributed run, two ways: one writer of gathered frames, or a file a rank
joined by an HDF5 virtual dataset.

    python benchmarks/bench_mpi_output.py [--ranks 1,2,4] [--repeats 3]
                                          [--only tg2d,box3d] [--nx2 1000] [--nx3 100]
    python benchmarks/bench_mpi_output.py --quick     # 10^4 / 8,000 particles, 1 and 2 ranks

What it measures, per frame of 10^6 particles (a 2D Taylor–Green at nx = 1000, a 3D box at
nx = 100, both as set up, not stepped) on 1, 2 and 4 ranks, each count in its own
``mpiexec``, the counts alternating over the repeats:

- ``gather``: every rank's owned particles go to rank 0 (``Domain.gather``), which writes
  the frame with the single-process writer (:meth:`sphsim.io.ResultWriter.write_frame`,
  fsync on), particles in their global order — what one process writes, and what the
  distributed driver does on one rank.
- ``per_rank``: what the distributed driver does on more than one: every rank writes its
  own particles (the six fields and each row's place in the frame) to its own file at
  once (:func:`sphsim.io.write_frame_piece`, fsync on); rank 0 then writes a small frame
  file whose datasets are virtual, the pieces one after another
  (:meth:`~sphsim.io.ResultWriter.join_frame`). A virtual dataset maps hyperslabs only,
  and a rank's particles are scattered over the global order (the particles in its piece
  of the space-filling curve, which moves with the flow), so the joined frame is in rank
  order; the reader (:class:`sphsim.io.Result`) puts it in order by the ids.

``read``: the frame read back by :class:`sphsim.io.Result`, one process, each way (the
two must be equal, bit for bit, or the benchmark fails).

The ranks share this machine's two cores and one disk: past 2 ranks both ways are time
shared, and a rank's file write here is not the parallel file system of a cluster.
It prints one line a run and a table of medians; ``--json`` keeps the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_mpi import _launch as _launch_script  # noqa: E402  (the same launcher)
CASES = {"tg2d": "taylor_green", "box3d": "taylor_green3d"}


def inner(case: str, nx: int) -> None:
    """One measurement under mpiexec: prints a JSON line on rank 0."""
    from mpi4py import MPI
    import numba
    from sphsim import runner
    from sphsim.io import ResultWriter, open_result
    from sphsim.parallel.domain import Domain
    from sphsim.parallel.driver import write_distributed_frame
    numba.set_num_threads(1)
    comm = MPI.COMM_WORLD
    P, rank = comm.Get_size(), comm.Get_rank()
    mod, cfg = runner.configure(case, overrides={"nx": nx})
    setup = mod.build(cfg)
    N = setup.state.n
    dom = Domain(comm, setup.state, setup.model, verbose=False)
    res = {"case": case, "nx": nx, "ranks": P, "n": N}
    with tempfile.TemporaryDirectory(dir=os.environ.get("BENCH_TMP")) as d:
        d = Path(comm.bcast(d if rank == 0 else None, root=0))
        wg = wp = None   # (the series opened outside the timing, as a run opens it once)
        if rank == 0:
            kw = dict(case=case, dim=setup.state.dim, dx=setup.model.dx, h=setup.model.h,
                      config=cfg)
            wg, wp = ResultWriter(d / "gather", **kw), ResultWriter(d / "per_rank", **kw)
        dom.stats["gather_s"] = 0.0
        # gathered: rank 0 writes the whole frame in global order
        comm.Barrier()
        t = time.perf_counter()
        write_distributed_frame(comm, dom, wg, d / "gather", pieces=False)
        comm.Barrier()
        res["gather_s"] = dom.stats["gather_s"]
        res["gather_write_s"] = time.perf_counter() - t
        # per rank: every rank its own piece, then rank 0 joins them
        comm.Barrier()
        t = time.perf_counter()
        write_distributed_frame(comm, dom, wp, d / "per_rank", pieces=True)
        comm.Barrier()
        res["per_rank_write_s"] = time.perf_counter() - t
        if rank == 0:
            wg.close()
            wp.close()
            size = lambda q: sum(p.stat().st_size for p in q.rglob("*.h5"))   # noqa: E731
            res["gather_bytes"], res["per_rank_bytes"] = size(d / "gather"), size(
                d / "per_rank")
            t = time.perf_counter()
            ref = open_result(d / "gather").frame(0)
            res["read_gathered_s"] = time.perf_counter() - t
            t = time.perf_counter()
            back = open_result(d / "per_rank").frame(0)
            res["read_s"] = time.perf_counter() - t
            res["same"] = bool(all(np.array_equal(back[k], ref[k]) for k in ref))
        comm.Barrier()
    if rank == 0:
        print("RESULT " + json.dumps(res), flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ranks", default="1,2,4")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--only", default="tg2d,box3d")
    p.add_argument("--nx2", type=int, default=1000)
    p.add_argument("--nx3", type=int, default=100)
    p.add_argument("--quick", action="store_true",
                   help="a check that it runs: nx 100 / 20, 1 and 2 ranks, once")
    p.add_argument("--json", default=None)
    p.add_argument("--inner", nargs=2, metavar=("CASE", "NX"), help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.inner:
        inner(a.inner[0], int(a.inner[1]))
        return 0
    if a.quick:
        a.nx2, a.nx3, a.ranks, a.repeats = 100, 20, "1,2", 1
    import importlib.util
    if importlib.util.find_spec("mpi4py") is None:
        print("not measured: mpi4py is not installed (pip install 'sphsim[mpi]')")
        return []
    ranks = [int(r) for r in a.ranks.split(",")]
    names = [n for n in a.only.split(",") if n]
    bad = [n for n in names if n not in CASES]
    if bad:
        p.error(f"unknown workload {bad[0]!r} (known: {', '.join(CASES)})")
    print(f"load average at start: {os.getloadavg()} on {os.cpu_count()} cores", flush=True)
    runs = []
    for name in names:
        nx = a.nx2 if name == "tg2d" else a.nx3
        for _ in range(a.repeats):
            for P in ranks:
                r = _launch_script(P, ["--inner", CASES[name], str(nx)], __file__)
                r["workload"], r["load"] = name, os.getloadavg()[0]
                runs.append(r)
                print(f"{name} {P} rank(s), {r['n']} particles: gather {r['gather_s']:.3f} s"
                      f" + write = {r['gather_write_s']:.3f} s; per rank: pieces + join "
                      f"{r['per_rank_write_s']:.3f} s; read "
                      f"{r['read_gathered_s']:.3f} s / {r['read_s']:.3f} s; same frame: "
                      f"{r['same']}; load {r['load']:.1f}", flush=True)
    print("\nmedians, seconds a frame (written; fsync on):")
    print(f"{'workload':9s} {'ranks':>5s} {'gathered':>9s} {'per rank':>9s} "
          f"{'read gathered':>14s} {'read per rank':>14s}")
    for name in names:
        for P in ranks:
            rs = [r for r in runs if r["workload"] == name and r["ranks"] == P]
            med = lambda k: float(np.median([r[k] for r in rs]))   # noqa: E731
            print(f"{name:9s} {P:5d} {med('gather_write_s'):9.3f} {med('per_rank_write_s'):9.3f}"
                  f" {med('read_gathered_s'):14.3f} {med('read_s'):14.3f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"runs": runs}, indent=1))
    if not all(r["same"] for r in runs):
        raise RuntimeError("the joined per-rank frame differs from the gathered one")
    return runs


if __name__ == "__main__":
    main()
