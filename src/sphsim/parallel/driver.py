"""The distributed driver: ``sphsim run`` / ``resume`` over MPI ranks, one result per run.

Every rank builds the case (or reads the checkpoint), keeps the particles of its subdomain
(:class:`~sphsim.parallel.domain.Domain`) and steps them (:mod:`.model`). Output is one
result whatever the rank count: at each frame every rank writes its own particles to its
own file (:func:`sphsim.io.write_frame_piece`) and rank 0 joins them into the frame file
(:meth:`~sphsim.io.ResultWriter.join_frame`, virtual datasets), which the reader returns in
the particles' order as one process wrote it — on one rank, rank 0 writes the frame itself.
At each checkpoint rank 0 gathers the owned particles of all ranks into the single-process
layout (rows in single-process order, ``extra['id']`` once reordered) and writes it as one
process does, so a checkpoint of N ranks resumes on M. Decisions that must agree on every
rank are taken collectively: the Verlet rebuild (max), δt-limiting |u|max (max), the health
check (the first problem in single-process order over all ranks), a stop criterion
(evaluated on rank 0 over the gathered state and broadcast), wall-clock schedules (rank 0's
clock, broadcast), an interrupt (any rank's), the leak check (the deepest particle over all
ranks). Moving solids are placed on every rank's local walls (:mod:`.solids`); probes are
sampled collectively, each as one process samples it, and written by rank 0
(:mod:`.probes`).

A Python exception on one rank that the others cannot see (anything but the configuration
and output errors, which every rank raises alike) aborts the whole job with MPI_Abort after
printing its traceback, so a failed rank ends the run within seconds instead of leaving the
others waiting; the last checkpoint resumes.
"""
from __future__ import annotations

import signal
import sys
from dataclasses import fields
import threading
import time as _time
import traceback
from pathlib import Path

import numpy as np

from .. import runner as _runner
from ..config import ConfigError
from ..io import (OutputError, ResultWriter, read_checkpoint, write_checkpoint,
                  write_frame_piece)
from ..monitors import HealthCheck, scan
from ..probes import ProbeSet
from ..case import find
from ..simulation import EverySteps, EveryWall, ProgressPrinter, Simulation
from . import world
from .domain import CORE, FRAME_FIELDS, Domain
from .model import DistributedVerlet, distribute
from .probes import DistributedProbe, check as check_probe
from .solids import DistributedLeakCheck

__all__ = ["run_case", "resume_case", "write_distributed_frame"]


def _collective(comm, fn):
    """Run ``fn()`` on rank 0; its result, or its ConfigError / OutputError, on every rank."""
    res = err = None
    if comm.Get_rank() == 0:
        try:
            res = fn()
        except (ConfigError, OutputError) as e:
            err = (type(e).__name__, str(e))
    err = comm.bcast(err, root=0)
    if err is not None:
        raise (ConfigError if err[0] == "ConfigError" else OutputError)(err[1])
    return res


class _RootSchedule:
    """A wall-clock schedule decided by rank 0's clock (ranks' clocks differ)."""

    def __init__(self, comm, schedule):
        self.comm, self.schedule = comm, schedule

    def due(self, sim) -> bool:
        return self.comm.bcast(self.schedule.due(sim) if self.comm.Get_rank() == 0 else None,
                               root=0)


class _View:
    """What a stop criterion sees on rank 0: the gathered state and the run's schedule."""

    def __init__(self, sim, state):
        self.state, self.dt, self.t_end, self.steps = state, sim.dt, sim.t_end, sim.steps
        self.model = sim.model


class DistributedHealth:
    """:class:`~sphsim.monitors.HealthCheck` over the ranks: each scans its owned fluid, the
    first problem in single-process order (kind, then row) is the one reported, on every
    rank alike; the last good state is a snapshot of the owned particles, and the local
    layout it was taken in."""

    def __init__(self, dom, health: HealthCheck):
        self.dom, self.h = dom, health
        self.last_good = None
        self._layout = None

    @property
    def problem(self):
        return self.h.problem

    def _keep(self) -> None:
        self.last_good = self.dom.snapshot()
        self._layout = self.dom.row      # (a rebuild or a reorder replaces the array)

    def start(self, st) -> None:
        self._keep()

    def restore(self, sim) -> bool:
        """Put the last good state back into the local state and synchronise its pressures
        and wall states, as one process does before writing it. While the layout is the one
        it was kept in, the kept values go back into their rows; after a neighbour-list
        rebuild they are laid out again — the kept owned particles migrated to the present
        owners and their halo rebuilt, at the positions of the list they were kept with (a
        neighbour row is ordered by single-process row and a skin pair adds an exact zero,
        so any valid list gives one process's sums bit for bit). False if nothing was kept."""
        dom, snap, st = self.dom, self.last_good, sim.state
        if snap is None:
            return False
        if self._layout is dom.row:
            for pack, at in ((snap["f"], np.arange(dom.nof)),
                             (snap["w"], dom.nfl + np.arange(dom.now))):
                for k, v in pack.items():
                    if k != "row":
                        (getattr(st, k) if k in CORE else st.extra[k])[at] = v
        else:
            dom._assemble(snap["f"], None, snap["w"], None)
            sim.model.neighbors = dom.rebuild()
            sim.model.n_builds += 1   # (the lists made from it, the wall rows, are stale)
            sim.model._fresh = True
            self._layout = dom.row
        st.time, st.step = snap["time"], snap["step"]
        sim.integrator._place_solids(st, st.time)     # (the halo walls of moving solids)
        sim.model.moved()
        sim.integrator.sync(st)
        return True

    def __call__(self, sim):
        dom, h = self.dom, self.h
        st = sim.state
        lo, hi = h._bounds(st.dim)
        code, a, c, value = scan(st.x, st.u, st.rho, dom.nof, h.rho0, h.max_dev, lo, hi)
        row = int(dom.row[a]) if code else -1
        gid = (int(st.extra["id"][a]) if "id" in st.extra else row) if code else -1
        found = [f for f in dom.comm.allgather((int(code), row, gid, int(c), float(value)))
                 if f[0]]
        if not found:
            self._keep()
            return None
        code, _, gid, c, value = min(found)

        class _Stamp:
            step, time, extra = st.step, st.time, {}
        msg = h.describe(_Stamp, code, gid, c, value)
        if h.action == "warn" and code != 1:
            if code not in h._warned:
                h._warned.add(code)
                if dom.rank == 0:
                    print(f"sphsim: warning: {msg}", file=h.stream)
            return None
        h.problem = msg
        return f"blow-up: {msg}"


class DistributedSimulation(Simulation):
    """:class:`~sphsim.simulation.Simulation` over ranks: the same loop, with the interrupt
    decided collectively, and the fluid reordered in single-process order."""

    def run(self, *, final_write: bool = True) -> str:
        from mpi4py import MPI
        comm = self.model.dom.comm
        st = self.state
        self.integrator.initialize(st)
        for e in self.callbacks:
            if hasattr(e.schedule, "start"):
                e.schedule.start(self)
        if self.writers and self._last_written_step != st.step:
            self.write_now()
        reason = self._finished()
        interrupted = []
        old = None
        if threading.current_thread() is threading.main_thread():
            old = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
        try:
            while reason is None:
                t0 = _time.perf_counter()
                self.integrator.step(st, self.dt)
                self.wall_time_stepping += _time.perf_counter() - t0
                self.steps_taken += 1
                if self.reorder_every and st.step % self.reorder_every == 0:
                    t0 = _time.perf_counter()
                    self.reorder()
                    self.wall_time_stepping += _time.perf_counter() - t0
                for e in self.callbacks:
                    if e.schedule.due(self):
                        r = e.fn(self)
                        if isinstance(r, str):
                            reason = r
                            break
                if comm.allreduce(bool(interrupted), op=MPI.LOR) and reason is None:
                    reason = "interrupted"
                reason = reason or self._finished()
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
        self.stop_reason = reason
        if final_write and self.writers and self._last_written_step != st.step:
            self.write_now()
        return reason

    def reorder(self) -> None:
        self.model.dom.reorder()
        self.model.update_neighbors(self.state, force=True)

    @property
    def particle_steps_per_second(self) -> float:
        if self.wall_time_stepping <= 0:
            return 0.0
        return self.model.dom.N * self.steps_taken / self.wall_time_stepping


# the keyword options of sphsim.runner.run_case / resume_case, with their defaults
_RUN_OPTIONS = {"config_file": None, "overrides": None, "steps": None, "t_end": None,
                "overwrite": False}
# the run-control options: those of sphsim.runner.RunControl, with its defaults
_DRIVE_OPTIONS = {f.name: f.default for f in fields(_runner.RunControl)}


def _one_device(o: dict, setup=None) -> None:
    device = o.get("device") or (setup.device if setup is not None else "cpu")
    if device != "cpu":
        raise ConfigError("--device cuda runs in one process (not under mpiexec) for now")
    # (each rank gathers each of its rows' sums in the one-process order: sphsim.parallel.nlist)
    if o.get("sweep", "auto") not in ("auto", "gather"):
        raise ConfigError("--sweep pair_once runs in one process; under mpiexec the sweeps "
                          "gather (--sweep gather, or auto)")


def _options(given: dict, allowed: dict) -> dict:
    bad = sorted(set(given) - set(allowed))
    if bad:
        raise TypeError(f"unexpected keyword argument(s): {', '.join(bad)}")
    return {**allowed, **given}


def run_case(case: str, out_dir, *, comm=None, **options):
    """:func:`sphsim.runner.run_case` over the ranks of ``comm`` (default COMM_WORLD): the
    same keyword options, the same result."""
    comm = comm or world()
    o = _options(options, {**_RUN_OPTIONS, **_DRIVE_OPTIONS})
    _one_device(o)
    steps = o["steps"]
    mod, cfg = _runner.configure(case, config_file=o["config_file"], overrides=o["overrides"])
    if o["t_end"] is not None:
        cfg = mod.with_end_time(cfg, _runner._end_time(o["t_end"]))
    if steps is not None and steps < 0:
        raise ConfigError(f"--steps must be ≥ 0, got {steps}")
    setup = mod.build(cfg)
    _runner._check_setup(setup, mod.name)
    if _runner._cpu_only(setup):
        raise ConfigError(f"{_runner._cpu_only(setup)} runs in one process, not over MPI ranks")
    _prepare(setup)
    planned = setup.t_end / setup.dt if steps is None else steps
    if planned > _runner.MAX_STEPS:
        raise ConfigError(f"this run would take {planned:.3g} steps; more than "
                          f"{_runner.MAX_STEPS:.0e}: check the parameters, or give --steps")
    writer = _collective(comm, lambda: ResultWriter(
        Path(out_dir), case=mod.name, dim=setup.state.dim, dx=setup.model.dx,
        h=setup.model.h, config=_runner._recorded(cfg, setup), overwrite=o["overwrite"],
        list_every=_runner.LIST_EVERY_S))
    meta = _runner._checkpoint_meta(mod, cfg, setup.dt, setup.t_end, steps)
    d = {k: o[k] for k in _DRIVE_OPTIONS}
    return _guarded(comm, lambda: _drive(comm, cfg, setup, writer, meta, Path(out_dir),
                                         steps, d, header=True))


def resume_case(out_dir, *, comm=None, steps: int | None = None, t_end: float | None = None,
                **options):
    """:func:`sphsim.runner.resume_case` over the ranks of ``comm`` (any number of ranks,
    whatever number wrote the checkpoint)."""
    comm = comm or world()
    d = _options(options, _DRIVE_OPTIONS)
    _one_device(d)
    out = Path(out_dir)
    stream = d["stream"] or sys.stderr
    state, meta, _ = read_checkpoint(out)
    try:
        text = meta.get("case_text")
        mod = find(str(meta["case"]), text=None if text is None else str(text))
        cfg = mod.restore(dict(meta["config"]))
        dt = float(meta["dt"])
    except ConfigError as e:
        raise OutputError(f"checkpoint in '{out}': its case cannot be set up again: {e}"
                          ) from None
    except (KeyError, TypeError, ValueError) as e:
        raise OutputError(f"checkpoint in '{out}' has damaged metadata ({e})") from None
    case = mod.name
    if t_end is not None:
        cfg = mod.with_end_time(cfg, _runner._end_time(t_end))
    setup = mod.build(cfg)
    _prepare(setup)
    if state.n != setup.state.n or state.n_fluid != setup.state.n_fluid:
        raise OutputError(f"checkpoint in '{out}' does not match its case's particle set")
    setup.state, setup.dt = state, dt
    if steps is None and t_end is None:
        steps = meta.get("steps")

    def reopen():
        w = ResultWriter.resume(out, list_every=_runner.LIST_EVERY_S)
        w.truncate_after_step(state.step)
        return w

    writer = _collective(comm, reopen)
    meta = _runner._checkpoint_meta(mod, cfg, dt, setup.t_end, steps)
    by_steps = steps is not None and state.step >= steps
    if comm.Get_rank() == 0 and (by_steps or state.time >= setup.t_end - 1e-9 * dt):
        print(f"sphsim: note: the run in {out} is already at step {state.step}, "
              f"t = {state.time:.6g}, past its end: nothing to step", file=stream)
    if d["progress"] and comm.Get_rank() == 0:
        print(f"sphsim: resuming {case} in {out} at step {state.step}, t = {state.time:.6g} "
              f"on {comm.Get_size()} ranks", file=stream)
    return _guarded(comm, lambda: _drive(comm, cfg, setup, writer, meta, out, steps, d,
                                         header=False))


def _prepare(setup) -> None:
    """Bind the solids' motions to the set-up's positions (before a resume replaces its
    state by the checkpoint's, where the solids have moved); refuse, before anything is
    written, a case file asking for a device and a probe of a kind without sampling over
    ranks."""
    _one_device({}, setup)
    for mo in setup.motions:
        mo.bind(setup.state)
    for p in setup.probes:
        check_probe(p)


def _guarded(comm, fn):
    """``fn()``; an exception other than the collective ConfigError / OutputError aborts
    the job (the other ranks would wait for this one forever)."""
    try:
        return fn()
    except (ConfigError, OutputError, KeyboardInterrupt):
        raise
    except BaseException:
        traceback.print_exc()
        print(f"sphsim: error: rank {comm.Get_rank()} failed; aborting all ranks (resume "
              "from the last checkpoint)", file=sys.stderr, flush=True)
        comm.Abort(1)
        raise


def _drive(comm, cfg, setup, writer, meta, out, steps, o: dict, *, header: bool):
    """Step the distributed run to its end, writing from rank 0 (``o``: the run-control
    options of :func:`sphsim.runner.run_case`)."""
    import numba
    root = comm.Get_rank() == 0
    stream = o["stream"] or sys.stderr
    progress, threads = o["progress"], o["threads"]
    checkpoint_every, checkpoint_seconds = o["checkpoint_every"], o["checkpoint_seconds"]
    numba.set_num_threads(threads if isinstance(threads, int) else 1)
    dom = Domain(comm, setup.state, setup.model, stream=stream, verbose=progress)
    model = distribute(setup.model, dom)
    counts, imb = dom.loads()
    if progress and header and root:
        print(f"sphsim: case {meta['case']} -> {out}", file=stream)
        for line in _runner.derived_lines(setup, cfg):
            print("  " + line, file=stream)
    if progress and root:
        print(f"  MPI: {comm.Get_size()} ranks × {numba.get_num_threads()} threads; "
              f"particles a rank {min(counts)}–{max(counts)} (imbalance {imb:.3f})",
              file=stream)
    integ = DistributedVerlet(model, setup.shifting,
                              density_filter_every=setup.density_filter_every,
                              motions=setup.motions)
    sim = DistributedSimulation(model, dom.state, dt=setup.dt, t_end=setup.t_end,
                                steps=steps, integrator=integ, threads=None,
                                reorder_every=setup.reorder_every)
    health = DistributedHealth(dom, HealthCheck(
        rho0=model.eos.rho0, domain=setup.domain, action=o["on_blowup"], stream=stream,
        max_density_deviation=setup.density_bound(o["max_density_deviation"])))
    health.start(sim.state)
    if setup.solids:   # before the health check: a stop then keeps the state before the leak
        sim.add_callback(DistributedLeakCheck(dom, setup.solids, health.h),
                         EverySteps(max(o["check_every"], 10)), "leak")
    sim.add_callback(health, EverySteps(o["check_every"]), "health")

    durable = comm.bcast(writer.durable if root else None, root=0)

    def write_frame(s, snap=None):
        write_distributed_frame(comm, dom, writer, out, snap=snap, durable=durable)

    def checkpoint(s, snap=None):
        if snap is None:
            s.integrator.sync(s.state)
        g = dom.gather(snap)
        def on_root():
            writer.sync()   # every frame before the checkpoint listed: a resume finds them
            write_checkpoint(out, g, meta=meta)
        _collective(comm, on_root)

    sim.add_writer(write_frame, setup.output_schedule())
    sim._last_written_step = writer.last_step if root else None
    sim._last_written_step = comm.bcast(sim._last_written_step, root=0)
    probes = None
    if setup.probes:     # sampled on every rank (collectively), written by rank 0
        probes = ProbeSet([DistributedProbe(p, dom) for p in setup.probes], out / "probes",
                          resume_step=None if header else sim.state.step, files=root)
        probes.attach(sim)
    if checkpoint_every:
        sim.add_callback(checkpoint, EverySteps(checkpoint_every), "checkpoint")
    if checkpoint_seconds:
        sim.add_callback(checkpoint, _RootSchedule(comm, EveryWall(checkpoint_seconds)),
                         "checkpoint")
    for crit, sched in setup.stop_criteria:
        sim.add_callback(_root_criterion(dom, crit), sched)
    if progress and root:
        sim.add_callback(ProgressPrinter(stream), EveryWall(o["progress_seconds"]),
                         "progress")
    complete = False
    try:
        reason = sim.run(final_write=False)
        last = comm.bcast(writer.last_step if root else None, root=0)
        if health.problem is not None and health.last_good is not None:
            snap = health.last_good
            step = snap["step"]
            if health.restore(sim):
                snap = None
            if last is None or step > last:
                write_frame(sim, snap)
            checkpoint(sim, snap)
        else:
            if last is None or sim.state.step > last:
                sim.write_now()
            checkpoint(sim)
        complete = reason is not None and not reason.startswith(("blow-up", "interrupted"))
    finally:
        if root:
            writer.close(complete=complete)
        if probes is not None:
            probes.close(sim)
    if progress and root:
        s = dom.stats
        print(f"sphsim: stopped: {reason}; {sim.steps_taken} steps in "
              f"{sim.wall_time_stepping:.2f} s stepping "
              f"({sim.particle_steps_per_second / 1e6:.2f} M particle-steps/s on "
              f"{comm.Get_size()} ranks; rank 0: halo {s['halo_s']:.2f} s, "
              f"rebuild {s['rebuild_s']:.2f} s, gather {s['gather_s']:.2f} s, "
              f"{s['n_rebalance']} rebalances)", file=stream)
    return sim


def write_distributed_frame(comm, dom, writer, out, *, snap=None, durable: bool = True,
                            pieces: bool | None = None) -> None:
    """One output frame of a distributed run (``writer``: rank 0's ResultWriter of ``out``).

    With ``pieces`` (the default on more than one rank) each rank writes its own particles
    (:func:`sphsim.io.write_frame_piece`) and rank 0 joins the pieces into the frame file
    (:meth:`~sphsim.io.ResultWriter.join_frame`); otherwise rank 0 gathers the particles
    and writes the frame as one process does. ``benchmarks/bench_mpi_output.py`` measures
    the two."""
    if pieces is None:
        pieces = comm.Get_size() > 1
    if not pieces:
        g = dom.gather(snap, fields=None if snap is not None else FRAME_FIELDS)
        _collective(comm, lambda: writer.write_frame(g))
        return
    snap = dom.snapshot(FRAME_FIELDS) if snap is None else snap
    i = comm.bcast(writer.n_frames if comm.Get_rank() == 0 else None, root=0)
    f, w = snap["f"], snap["w"]
    key = "id" if "id" in f else "row"    # the frame's order: the particles' original rows
    piece = err = None
    try:
        piece = write_frame_piece(out, i, comm.Get_rank(),
                                  {k: np.concatenate([f[k], w[k]]) for k in CORE},
                                  np.concatenate([f[key], w[key]]), durable=durable)
    except OutputError as e:
        err = str(e)
    got = comm.gather((piece, err), root=0)

    def join():
        bad = [e for _, e in got if e is not None]
        if bad:
            raise OutputError(bad[0])
        writer.join_frame(snap["time"], snap["step"], [q for q, _ in got])
    _collective(comm, join)


def _root_criterion(dom, crit):
    """A stop criterion evaluated on rank 0 over the gathered state, its answer broadcast."""
    def criterion(sim):
        g = dom.gather(fields=FRAME_FIELDS)
        r = crit(_View(sim, g)) if dom.rank == 0 else None
        return dom.comm.bcast(r, root=0)
    criterion.__name__ = getattr(crit, "__name__", "criterion")
    return criterion


def gathered_state(sim):
    """The whole state of a distributed run, on rank 0 (None elsewhere)."""
    sim.integrator.sync(sim.state)
    return sim.model.dom.gather()

