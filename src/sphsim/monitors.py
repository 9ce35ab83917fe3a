"""Run health: blow-up and leak detection.

:class:`HealthCheck` is a callback (run on a schedule by the
:class:`~sphsim.simulation.Simulation`) that inspects the fluid particles for

- a non-finite position, velocity or density (NaN or Inf);
- a density deviation |ρ/ρ0 − 1| above ``max_density_deviation`` (default 0.10: the weakly
  compressible limit — beyond it the Tait law's c0 no longer keeps the flow near
  incompressible, and the run is no longer the flow it claims to be);
- a fluid particle outside the case's domain (``lo``/``hi`` per axis; NaN = unbounded),
  i.e. one that leaked through a wall;

and :class:`LeakCheck` for a fluid particle inside one of the case's solids (an obstacle,
a paddle: any shape, moving or not).

On a problem it either stops the run (``action="stop"``, the default) or warns once per
kind of problem (``action="warn"``; a NaN or Inf stops the run either way, since nothing
after it could be continued or written); the message names the step, the time, the particle
index and the quantity. At each passing check it copies the state into a buffer (one copy
of the arrays, no allocation), so that a stop can hand the driver the last good state to
write as the final frame and checkpoint (the state before the first step counts as good:
:meth:`HealthCheck.start`); run it every step, before any writer, so that no
frame is ever written from a state that was not checked.
"""
from __future__ import annotations

import sys

import numpy as np
from numba import njit

__all__ = ["HealthCheck", "LeakCheck", "scan"]

_OK, _NONFINITE, _DENSITY, _OUTSIDE = 0, 1, 2, 3


@njit(cache=True)
def scan(x, u, rho, n, rho0, max_dev, lo, hi):
    """First problem among fluid particles [0, n): (code, particle, axis or −1, value)."""
    d = x.shape[1]
    for a in range(n):
        for c in range(d):
            if not (np.isfinite(x[a, c]) and np.isfinite(u[a, c])):
                return _NONFINITE, a, c, x[a, c] if not np.isfinite(x[a, c]) else u[a, c]
        if not np.isfinite(rho[a]):
            return _NONFINITE, a, -1, rho[a]
    for a in range(n):
        if abs(rho[a] / rho0 - 1.0) > max_dev:
            return _DENSITY, a, -1, rho[a]
    for a in range(n):
        for c in range(d):
            if x[a, c] < lo[c] or x[a, c] > hi[c]:
                return _OUTSIDE, a, c, x[a, c]
    return _OK, -1, -1, 0.0


# the density deviation |ρ/ρ0 − 1| a weakly compressible run stays within (Mach ≈ 0.1 gives
# about 1 %): past it the health check calls the run a blow-up, unless a case sets its own
MAX_DENSITY_DEVIATION = 0.10


class HealthCheck:
    """Stop (or warn) on NaN/Inf, a density deviation or a particle outside the domain."""

    def __init__(self, *, rho0: float, domain=None,
                 max_density_deviation: float = MAX_DENSITY_DEVIATION,
                 action: str = "stop", stream=None):
        if action not in ("stop", "warn"):
            raise ValueError(f"action must be 'stop' or 'warn', got {action!r}")
        self.rho0 = float(rho0)
        self.max_dev = float(max_density_deviation)
        self.action = action
        self.stream = stream or sys.stderr
        self.domain = domain
        self.last_good = None
        self.problem: str | None = None
        self._warned: set[int] = set()

    def _bounds(self, d):
        lo = np.full(d, -np.inf)
        hi = np.full(d, np.inf)
        if self.domain is not None:
            dlo, dhi = self.domain
            lo = np.where(np.isnan(dlo), -np.inf, np.asarray(dlo, dtype=float))
            hi = np.where(np.isnan(dhi), np.inf, np.asarray(dhi, dtype=float))
        return lo, hi

    def start(self, st) -> None:
        """Take ``st`` (the set-up or resumed state, before the first step) as the state to
        fall back to if the very first check fails."""
        self._keep(st)

    def _keep(self, st):
        """Copy ``st`` into the last-good buffers (no allocation after the first call)."""
        g = self.last_good
        if g is None or g.n != st.n or set(g.extra) != set(st.extra) or any(
                g.extra[k].shape != v.shape for k, v in st.extra.items()):
            self.last_good = st.copy()
            return
        for f in ("x", "u", "m", "rho", "p", "kind"):
            np.copyto(getattr(g, f), getattr(st, f))
        for k, v in st.extra.items():
            np.copyto(g.extra[k], v)
        g.time = st.time
        g.step = st.step

    def describe(self, st, code, a, c, value) -> str:
        axis = "xyz"[c] if c >= 0 else ""
        what = {
            _NONFINITE: (f"non-finite {'position/velocity ' + axis if c >= 0 else 'density'} "
                         f"({value})"),
            _DENSITY: (f"density {value:.6g} deviates {abs(value / self.rho0 - 1):.1%} from "
                       f"rho0 = {self.rho0:g} (limit {self.max_dev:.0%})"),
            _OUTSIDE: f"fluid particle outside the domain: {axis} = {value:.6g}",
        }[code]
        ids = st.extra.get("id")   # (the index in the output frames, if reordered)
        a = int(ids[a]) if ids is not None else a
        return f"step {st.step}, t = {st.time:.6g}: particle {a}: {what}"

    def __call__(self, sim):
        st = sim.state
        lo, hi = self._bounds(st.dim)
        code, a, c, value = scan(st.x, st.u, st.rho, st.n_fluid, self.rho0, self.max_dev,
                                 lo, hi)
        if code == _OK:
            self._keep(st)
            return None
        msg = self.describe(st, code, a, c, value)
        # (a non-finite value stops the run even with action "warn": nothing after it could
        # be written or continued)
        if self.action == "warn" and code != _NONFINITE:
            if code not in self._warned:
                self._warned.add(code)
                print(f"sphsim: warning: {msg}", file=self.stream)
            return None
        self.problem = msg
        return f"blow-up: {msg}"


class LeakCheck:
    """Stop (or warn, as the health check does) when a fluid particle is inside a solid.

    ``solids``: :class:`~sphsim.case.Solid` entries — a shape (``sdf(x)``, negative
    inside), the depth ``margin`` a fluid particle may reach into it (half the wall spacing:
    the centres of the first wall layer; deeper means it has passed through the wall), and
    the solid's motion if it moves (the fluid is then looked at in the solid's own frame).
    Shares the action, stream and reporting of ``health`` (a :class:`HealthCheck`)."""

    def __init__(self, solids, health: HealthCheck):
        self.solids = list(solids)
        self.health = health

    def __call__(self, sim):
        st = sim.state
        x = st.x[: st.n_fluid]
        for solid in self.solids:
            xs = x if solid.motion is None else solid.motion.to_body(x, st.time)
            depth = -solid.shape.sdf(xs)
            a = int(np.argmax(depth)) if depth.size else 0
            if depth.size and depth[a] > solid.margin:
                ids = st.extra.get("id")
                pid = int(ids[a]) if ids is not None else a
                msg = (f"step {st.step}, t = {st.time:.6g}: particle {pid}: fluid particle "
                       f"{depth[a]:.3g} inside solid '{solid.name}' (through its wall)")
                if self.health.action == "warn":
                    if solid.name not in self.health._warned:
                        self.health._warned.add(solid.name)
                        print(f"sphsim: warning: {msg}", file=self.health.stream)
                    continue
                self.health.problem = msg
                return f"blow-up: {msg}"
        return None
