"""§3 Time integration: Störmer–Verlet (drift–kick–drift), and the time-step limits.

One step of :class:`StormerVerlet` (§3), fluid particles only:

    x^(m+½) = x^m + u^m δt/2              ρ^(m+½) = ρ^m + (dρ/dt)(x^m, u^m) δt/2
    u^(m+1) = u^m + a(x^(m+½), ρ^(m+½), u^m) δt
    x^(m+1) = x^(m+½) + u^(m+1) δt/2      ρ^(m+1) = ρ^(m+½) + (dρ/dt)(x^(m+1), u^(m+1)) δt/2

The density is a position-like variable, advanced in the two half drifts; the second half
drift's rate is the next step's first, so it is computed once per step and carried in
``state.extra['drho_dt']`` (checkpointed with the state). Without the velocity-dependent
dissipative force the step at k = 1 is exactly time-reversible in exact arithmetic (dρ/dt
is odd in u). For k ≠ 1 the rate depends on the densities (§4.1), and the second rate is
evaluated with the end-of-step densities as the first rate predicts them
(:meth:`StormerVerlet._end_density_rate`): second order, reversible to that order. The
δ-SPH term of the density rate (:mod:`sphsim.forces`) depends on the densities too and is
evaluated with ρ^(m+½): a dissipative term, first order in δt as the viscous force would
be without its predictor.

The dissipative force is evaluated with the predicted mid-step velocity
u^m + a^(m−1/2) δt/2 (a^(m−1/2) the previous step's acceleration, carried in
``state.extra['acc']``), which keeps the step second-order accurate with viscosity (with u^m
it would be first order) and leaves the inviscid step at k = 1 exactly reversible.

With particle shifting (:mod:`sphsim.shifting`) both drifts move the fluid with the
transport velocity ũ = u + δu and the density rates are those of ũ; δu, from G{1} at the
mid-step positions of the force sweep, moves the second half drift of a step and the first
of the next (carried in ``state.extra['u_shift']``), so each half drift's density rate is
that of the velocity it drifts with.

Time-step limits (Morris, Fox & Zhu 1997; as PySPH uses them):

    acoustic   δt ≤ 0.25 h / (c0 + |u|max)
    viscous    δt ≤ 0.125 h² / (3 s ν)
    body force δt ≤ 0.25 √(h / |a|max)
    wall       δt ≤ 0.5 / ω = 0.5 r0 / √(8 D)   (Lennard-Jones walls, §2)

The wall limit resolves the small oscillation of a particle in the Lennard-Jones well
(ω² = 8 D / r0² for n1 = 12, n2 = 4) with ω δt ≤ ½. With the default D = ½ (c0 r0 / h)² it
equals the acoustic limit 0.25 h / c0; it only binds for a stiffer D set by hand.

The viscous limit is Morris's 0.125 h²/ν divided by 3 s: the 2(d+2) dissipative force tends
to μ(∇²u + 2∇(∇·u)), so longitudinal (compressive) modes diffuse with 3ν, not ν, and s is
the force's lattice renormalisation (:attr:`WCSPH.visc_scale`): plane Poiseuille at
h = 1.5 dx (s = 1.09) is unstable at δt = 0.125 h²/ν and stable at 0.43 of it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .threads import streaming_parallel

__all__ = ["CFL_ACOUSTIC", "CFL_VISCOUS", "CFL_FORCE", "CFL_WALL", "time_step_limits",
           "stable_time_step", "StormerVerlet"]

CFL_ACOUSTIC = 0.25
CFL_VISCOUS = 0.125
CFL_FORCE = 0.25
CFL_WALL = 0.5


def time_step_limits(*, h: float, c0: float, u_max: float, nu: float, a_max: float,
                     visc_scale: float = 1.0, lj_D: float = 0.0, lj_r0: float = 0.0) -> dict:
    """The stability limits, by name (inf where a limit does not apply)."""
    lim = {"acoustic": CFL_ACOUSTIC * h / (c0 + u_max)}
    lim["viscous"] = CFL_VISCOUS * h * h / (3.0 * visc_scale * nu) if nu > 0 else math.inf
    lim["body force"] = CFL_FORCE * math.sqrt(h / a_max) if a_max > 0 else math.inf
    lim["wall repulsion"] = (CFL_WALL * lj_r0 / math.sqrt(8.0 * lj_D)
                             if lj_D > 0 and lj_r0 > 0 else math.inf)
    return lim


def stable_time_step(**kw) -> tuple[float, str]:
    """(δt, name of the limit that sets it) — the smallest of :func:`time_step_limits`."""
    lim = time_step_limits(**kw)
    name = min(lim, key=lim.get)
    return lim[name], name


# The element-wise loops of a step, each compiled for the dimension (a constant of the
# variant, so the per-component loop unrolls: the cavity's 10^4 fluid particles, one
# thread, drift 46 → 29 µs, speed check 23 → 16 µs; the kick runs over the flattened rows,
# 34 → 17 µs; bit for bit the same results), serial, and parallel for large particle
# counts (sphsim.threads.streaming_parallel).
# Each particle's update is the same operations either way, so results do not depend on
# the choice (the max reduction is exact).
def _make_drift(par, dim):
    PAR = bool(par)
    DIM = int(dim)

    @njit(cache=True, parallel=PAR)
    def drift(x, u, rho, drho, n, half_dt, L, with_density):
        PAR  # (closure cells: key the variants apart in Numba's cache)
        for a in prange(n):
            for c in range(DIM):
                v = x[a, c] + u[a, c] * half_dt
                Lc = L[c]
                if Lc > 0.0:
                    if v >= Lc:
                        v -= Lc
                    elif v < 0.0:
                        v += Lc
                    if v >= Lc:  # -tiny + L rounds to L
                        v = 0.0
                x[a, c] = v
            if with_density:
                rho[a] += drho[a] * half_dt

    return drift


def _make_max_speed2(par, dim):
    PAR = bool(par)
    DIM = int(dim)

    @njit(cache=True, parallel=PAR)
    def max_speed2(u, n):
        PAR  # (closure cells: key the variants apart in Numba's cache)
        best = 0.0
        for a in prange(n):
            s = 0.0
            for c in range(DIM):
                s += u[a, c] * u[a, c]
            best = max(best, s)
        return best

    return max_speed2


def _make_advance(par):
    PAR = bool(par)

    @njit(cache=True, parallel=PAR)
    def advance(out, y, rate, n, dt):
        """out[:n] = y[:n] + rate[:n] δt in one pass, 1-D arrays (out may be y): the same
        operations as NumPy's y + rate * δt, bit for bit, without its temporary."""
        PAR  # (a closure cell: keys the two variants apart in Numba's cache)
        for a in prange(n):
            out[a] = y[a] + rate[a] * dt

    return advance


_DIMS = (1, 2, 3)
_DRIFT = {(p, d): _make_drift(p, d) for p in (False, True) for d in _DIMS}
_MAX_SPEED2 = {(p, d): _make_max_speed2(p, d) for p in (False, True) for d in _DIMS}
_ADVANCE = (_make_advance(False), _make_advance(True))


def _drift(x, u, rho, drho, n, half_dt, L, with_density):
    _DRIFT[streaming_parallel(n), x.shape[1]](x, u, rho, drho, n, half_dt, L, with_density)


def _max_speed2(u, n):
    return _MAX_SPEED2[streaming_parallel(n), u.shape[1]](u, n)


def _kick(u, acc, n, dt):
    """u[:n] += acc[:n] δt: over the flattened rows of C-order arrays, one vectorised pass
    (the operations of NumPy's u + acc * δt, bit for bit)."""
    if u.flags.c_contiguous and acc.flags.c_contiguous:
        f = u.reshape(-1)   # a view (C order)
        _ADVANCE[streaming_parallel(n)](f, f, acc.reshape(-1), n * u.shape[1], dt)
    else:
        u[:n] += acc[:n] * dt


def _advance(out, y, rate, n, dt):
    _ADVANCE[streaming_parallel(n)](out, y, rate, n, dt)


class StormerVerlet:
    """Drift–kick–drift with the density in the drifts (see the module docstring)."""

    name = "stormer_verlet"

    def __init__(self, model, shifting=None, density_filter_every: int = 0, motions=()):
        self.model = model
        self.shifting = shifting
        self.density_filter_every = int(density_filter_every)
        self.motions = list(motions)
        # a solid that changes position must be watched by the Verlet list's skin test
        model.moving_walls = any(mo.moves for mo in self.motions)
        self._grad_c = None
        self._half = None

    def _place_solids(self, state, t: float) -> None:
        """Solids at time ``t``: positions and velocities from their motion laws."""
        for mo in self.motions:
            mo.apply(state, t)

    def initialize(self, state) -> None:
        """Compute dρ/dt at the initial state unless the state carries it (a resume)."""
        for mo in self.motions:
            mo.bind(state)
        self._place_solids(state, state.time)
        nf = state.n_fluid
        if state.extra.get("drho_dt") is None or state.extra["drho_dt"].shape != (nf,):
            state.extra["drho_dt"] = self.model.density_rate(state)
        self.model.update_neighbors(state)
        self.model.update_pressure(state)

    def sync(self, state) -> None:
        """Make ``state.p`` (and wall states) consistent with ``state.rho`` (before output)."""
        self.model.update_neighbors(state)
        self.model.update_pressure(state)

    def _predict(self, u, acc, half_dt):
        """The mid-step velocity u + a δt/2 for the dissipative force, in a reused buffer."""
        if self._half is None or self._half.shape != u.shape:
            self._half = np.empty(u.shape)  # C order: its reshape(-1) below is a view
        _advance(self._half.reshape(-1), u.reshape(-1), acc.reshape(-1), u.size, half_dt)
        return self._half

    def step(self, state, dt: float) -> None:
        """Advance ``state`` by one step δt in place."""
        m = self.model
        nf = state.n_fluid
        drho = state.extra["drho_dt"]
        acc = state.extra.get("acc")
        if acc is None or acc.shape != (nf, state.dim):
            acc = state.extra["acc"] = np.zeros((nf, state.dim))
        if self.shifting is not None:
            self._step_shifted(state, dt, drho, acc)
        else:
            _drift(state.x, state.u, state.rho, drho, nf, 0.5 * dt, m.box, True)
            self._place_solids(state, state.time + 0.5 * dt)
            u_half = self._predict(state.u[:nf], acc, 0.5 * dt) if m.nu > 0 else None
            m.acceleration(state, acc, u_visc=u_half)
            _kick(state.u, acc, nf, dt)
            _drift(state.x, state.u, state.rho, drho, nf, 0.5 * dt, m.box, False)
            self._place_solids(state, state.time + dt)
            self._end_density_rate(state, drho, dt)
            _advance(state.rho, state.rho, drho, nf, 0.5 * dt)
        state.time += dt
        state.step += 1
        if self.density_filter_every and state.step % self.density_filter_every == 0:
            m.shepard_filter_density(state)
        # state.p now lags ρ by half a step until sync() (done before any output)

    def _end_density_rate(self, state, drho, dt, **kw):
        """The end-of-step density rate, at x^(m+1) and u^(m+1), into ``drho`` (which
        holds the step's first rate). At k = 1 the rate does not depend on the densities
        and is evaluated as it stands, with ρ^(m+½). For k ≠ 1 it carries
        ρ_a^(1−k) ρ_b^(k−1) (§4.1), and ρ^(m+½) in it would make the density first-order
        accurate: it is evaluated with the end-of-step densities predicted by the first
        rate, ρ^(m+½) + (dρ/dt)^m δt/2 (right to O(δt²)), which keeps the step second
        order."""
        m = self.model
        if m.k == 1.0:
            m.density_rate(state, drho, **kw)
            return
        nf = state.n_fluid
        mid = state.rho[:nf].copy()
        _advance(state.rho, state.rho, drho, nf, 0.5 * dt)
        m.density_rate(state, drho, **kw)
        state.rho[:nf] = mid

    def _step_shifted(self, state, dt, drho, acc):
        """The same step with particles moving at the transport velocity ũ = u + δu
        (:mod:`sphsim.shifting`): δu is held over a half-step pair around each density
        evaluation, so that the rate used in each half drift is that of the velocity the
        particles drift with — δu from G{1} at the mid-step positions (computed in the
        force sweep) moves the second half drift of this step and the first of the next,
        and the end-of-step density rate is evaluated with it."""
        m = self.model
        sh = self.shifting
        nf = state.n_fluid
        u_shift = state.extra.get("u_shift")
        if u_shift is None or u_shift.shape != (nf, state.dim):
            u_shift = state.extra["u_shift"] = np.zeros((nf, state.dim))
        if self._grad_c is None or self._grad_c.shape != (nf, state.dim):
            self._grad_c = np.empty((nf, state.dim))
            self._adv = np.empty((nf, state.dim))
        u_adv = self._adv
        np.add(state.u[:nf], u_shift, out=u_adv)
        _drift(state.x, u_adv, state.rho, drho, nf, 0.5 * dt, m.box, True)
        self._place_solids(state, state.time + 0.5 * dt)
        u_half = self._predict(state.u[:nf], acc, 0.5 * dt) if m.nu > 0 else None
        m.acceleration(state, acc, u_visc=u_half, grad_c=self._grad_c,
                       u_shift=u_shift if m.transport_stress else None)
        _kick(state.u, acc, nf, dt)
        u_max = math.sqrt(_max_speed2(state.u, nf))
        sh.velocity(self._grad_c, h=m.h, u_max=u_max, dt=dt, rho=state.rho[:nf], out=u_shift)
        np.add(state.u[:nf], u_shift, out=u_adv)
        _drift(state.x, u_adv, state.rho, drho, nf, 0.5 * dt, m.box, False)
        self._place_solids(state, state.time + dt)
        self._end_density_rate(state, drho, dt, u_adv=u_adv)
        _advance(state.rho, state.rho, drho, nf, 0.5 * dt)
