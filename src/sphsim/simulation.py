"""Run control: a :class:`Simulation` steps a model to a stop time and calls writers and
callbacks on schedules (after Oceananigans' Simulation). The physics is not here: the model
(:class:`~sphsim.model.WCSPH`) says what the right-hand side is, the integrator
(:class:`~sphsim.integrators.StormerVerlet`) how a step is taken.

Schedules: :class:`EverySteps` (every n steps), :class:`EveryTime` (every Δt of simulated
time, on the first step at or past each multiple), :class:`EveryWall` (every n wall seconds).
A callback is any ``fn(sim)``; a stop criterion is a callback that returns a string (the
reason) to stop the run. The first and the last state are always passed to the writers.
"""
from __future__ import annotations

import math
import signal
import sys
import threading
import time as _time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .integrators import StormerVerlet
from .neighbors import cell_order
from .threads import ThreadTuner, set_threads

__all__ = ["Simulation", "EverySteps", "EveryTime", "EveryWall", "ProgressPrinter",
           "kinetic_energy"]


class EverySteps:
    """Due every ``n`` steps."""

    def __init__(self, n: int):
        self.n = max(1, int(n))

    def due(self, sim) -> bool:
        return sim.state.step % self.n == 0


class EveryTime:
    """Due on the first step at or past each multiple of ``interval`` of simulated time;
    with ``fine = (t_from, fine_interval)``, also at each multiple of ``fine_interval``
    from ``t_from`` on (a denser sampling of a final window that a time mean is taken
    over, without the density elsewhere)."""

    def __init__(self, interval: float, *, fine: tuple[float, float] | None = None):
        self.interval = float(interval)
        self.fine = None if fine is None else (float(fine[0]), float(fine[1]))
        self._last = None
        self._last_fine = None

    def _counts(self, time: float) -> tuple[int, int | None]:
        k = math.floor(time / self.interval + 1e-9)
        kf = None if self.fine is None else math.floor(time / self.fine[1] + 1e-9)
        return k, kf

    def start(self, sim) -> None:
        """Count from the state the run starts at (t = 0, or a resumed run's time): the
        first multiple due is the next one after it."""
        self._last, self._last_fine = self._counts(sim.state.time)

    def due(self, sim) -> bool:
        t = sim.state.time
        k, kf = self._counts(t)
        if self._last is None:
            self._last, self._last_fine = k, kf
            return False
        due = k > self._last
        self._last = max(k, self._last)
        if kf is not None:
            if kf > self._last_fine and t >= self.fine[0] - 1e-9 * self.fine[1]:
                due = True
            self._last_fine = max(kf, self._last_fine)
        return due


class EveryWall:
    """Due when ``seconds`` of wall-clock time have passed since it was last due."""

    def __init__(self, seconds: float):
        self.seconds = float(seconds)
        self._t = _time.perf_counter()

    def due(self, sim) -> bool:
        now = _time.perf_counter()
        if now - self._t >= self.seconds:
            self._t = now
            return True
        return False


@dataclass
class _Entry:
    fn: Callable
    schedule: object
    name: str


def kinetic_energy(state) -> float:
    """Σ ½ m |u|² over the fluid."""
    nf = state.n_fluid
    return float(0.5 * np.sum(state.m[:nf] * np.sum(state.u[:nf] ** 2, axis=1)))


class Simulation:
    """Steps ``state`` with ``model`` at a fixed δt until ``t_end`` or ``steps``.

    Parameters
    ----------
    model, state : the physics and the particles.
    dt : the time step.
    t_end : simulated time to stop at (counted from the run's start, t = 0).
    steps : total step count to stop at (also from the start; a resumed run counts on).
    integrator : default :class:`StormerVerlet` of the model.
    threads : ``"auto"`` (default) — step with whichever of 1 and all cores is measured
        faster as the run goes (:class:`~sphsim.threads.ThreadTuner`; two threads on a
        machine that has lent a core away are slower than one); an int — that many;
        None — leave Numba's setting alone. The results do not depend on it.
    reorder_every : every this many steps (counted from the run's start, so a resumed run
        keeps the schedule), sort the fluid particles into the neighbour search's cell
        order (:func:`~sphsim.neighbors.cell_order`,
        :meth:`~sphsim.state.ParticleState.reorder_fluid`): a flow stirs particles that
        started neighbours in memory apart, and the sweeps' gathers then miss the cache
        (see docs/performance.md). Outputs keep the original order.
        0 or None: never.
    """

    def __init__(self, model, state, *, dt: float, t_end: float | None = None,
                 steps: int | None = None, integrator=None, threads="auto",
                 reorder_every: int | None = 500):
        self.model = model
        self.state = state
        self.dt = float(dt)
        self.t_end = t_end
        self.steps = steps
        self.integrator = integrator or StormerVerlet(model)
        self.callbacks: list[_Entry] = []
        self.writers: list[Callable] = []
        self.stop_reason: str | None = None
        self.wall_time_stepping = 0.0
        self.steps_taken = 0
        self._last_written_step = None
        if threads is not None and threads != "auto" and not (
                isinstance(threads, int) and threads >= 1):
            raise ValueError(f"threads must be 'auto', None or a positive int, got {threads!r}")
        self.threads = threads
        self.tuner = ThreadTuner() if threads == "auto" else None
        self.reorder_every = int(reorder_every or 0)
        if self.reorder_every < 0:
            raise ValueError(f"reorder_every must be >= 0, got {reorder_every!r}")

    def add_callback(self, fn: Callable, schedule, name: str | None = None) -> None:
        """Call ``fn(sim)`` when ``schedule`` is due; a returned string stops the run."""
        self.callbacks.append(_Entry(fn, schedule, name or getattr(fn, "__name__", "cb")))

    def add_writer(self, fn: Callable, schedule) -> None:
        """Call ``fn(sim)`` on ``schedule`` and at the first and last state."""
        self.writers.append(fn)
        self.add_callback(self._write_via(fn), schedule, "writer")

    def _write_via(self, fn):
        def write(sim):
            sim.write_now(only=fn)
        return write

    def write_now(self, only=None) -> None:
        """Bring pressures up to date and call the writers (all, or just ``only``)."""
        self.integrator.sync(self.state)
        for fn in self.writers:
            if only is None or fn is only:
                fn(self)
        self._last_written_step = self.state.step

    @property
    def n_steps_planned(self) -> int | None:
        """Total number of steps of the run (from its start), if known."""
        cand = []
        if self.steps is not None:
            cand.append(self.steps)
        if self.t_end is not None:
            cand.append(int(math.ceil(self.t_end / self.dt - 1e-9)))
        return min(cand) if cand else None

    def _finished(self) -> str | None:
        if self.steps is not None and self.state.step >= self.steps:
            return f"step limit {self.steps} reached"
        if self.t_end is not None and self.state.time >= self.t_end - 1e-9 * self.dt:
            return f"end time {self.t_end:g} reached"
        return None

    def run(self, *, final_write: bool = True) -> str:
        """Run to the end; returns (and stores in ``stop_reason``) why it stopped.

        SIGINT (Ctrl-C) does not interrupt a step: it is noted, the step in progress is
        finished, and the run stops with reason "interrupted" (the driver then writes the
        last frame and a checkpoint).
        """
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
        import numba
        threads_before = numba.get_num_threads()
        if isinstance(self.threads, int):
            set_threads(self.threads)
        tuner = self.tuner
        try:
            while reason is None:
                if tuner is not None:
                    tuner.before_step()
                t0 = _time.perf_counter()
                self.integrator.step(st, self.dt)
                secs = _time.perf_counter() - t0
                self.wall_time_stepping += secs
                if tuner is not None:
                    tuner.after_step(secs)
                self.steps_taken += 1
                if self.reorder_every and st.step % self.reorder_every == 0:
                    t0 = _time.perf_counter()
                    self.reorder()   # (counted as stepping time, not in the tuner's)
                    self.wall_time_stepping += _time.perf_counter() - t0
                for e in self.callbacks:
                    if e.schedule.due(self):
                        r = e.fn(self)
                        if isinstance(r, str):
                            reason = r
                            break
                if interrupted and reason is None:
                    reason = "interrupted"
                reason = reason or self._finished()
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
            numba.set_num_threads(threads_before)
        self.stop_reason = reason
        if final_write and self.writers and self._last_written_step != st.step:
            self.write_now()
        return reason

    def reorder(self) -> None:
        """Sort the fluid particles into cell order now (see ``reorder_every``); the
        neighbour list is rebuilt for the new rows, at the positions it was built at, so
        that its rebuild schedule is unchanged."""
        st = self.state
        nf = st.n_fluid
        m = self.model
        st.reorder_fluid(cell_order(st.x[:nf], m.search_radius, m.box))
        m.update_neighbors(st, force=True)

    @property
    def particle_steps_per_second(self) -> float:
        if self.wall_time_stepping <= 0:
            return 0.0
        return self.state.n * self.steps_taken / self.wall_time_stepping


class ProgressPrinter:
    """One progress line: simulated time, step, ETA, particle-steps per second."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self._t0 = _time.perf_counter()
        self._step0 = None

    def __call__(self, sim) -> None:
        st = sim.state
        if self._step0 is None:
            self._step0 = st.step - sim.steps_taken
        total = sim.n_steps_planned
        rate = sim.particle_steps_per_second
        eta = ""
        if total and sim.steps_taken > 0 and sim.wall_time_stepping > 0:
            left = max(total - st.step, 0) * sim.wall_time_stepping / sim.steps_taken
            eta = f"  ETA {_fmt_time(left)}"
        pct = f" ({100.0 * st.step / total:.0f}%)" if total else ""
        print(f"t = {st.time:.4g}  step {st.step}{pct}{eta}  "
              f"{rate / 1e6:.2f} M particle-steps/s", file=self.stream, flush=True)


def _fmt_time(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"
