"""DeviceStepper: the Störmer–Verlet step of :class:`~sphsim.integrators.StormerVerlet`
(§3) for a :class:`~sphsim.model.WCSPH` model, with the particles on a CUDA device.

It has the integrator's interface — ``initialize(state)``, ``step(state, dt)``,
``sync(state)`` — so a :class:`~sphsim.simulation.Simulation` runs it as it runs the CPU
integrator. The host :class:`~sphsim.state.ParticleState` keeps the time and step count;
its arrays are brought up to date only by ``sync`` (the Simulation calls it before every
frame; the runner before checkpoints and probes). Each step is the CPU step, kernel for
loop: drift (x, ρ), the predicted mid-step velocity for the dissipative force, the Verlet
list check (rebuilt when a fluid particle has moved more than skin/2, the rule of
:meth:`WCSPH.update_neighbors`), Tait pressure, wall state, the force sweep with G{1} and
the transport stress under shifting, kick, the shifting velocity, drift, the density-rate
sweep, the density's second half drift; every ``reorder_every`` steps the fluid is sorted
into cell order on the device (as :meth:`Simulation.reorder` does on the CPU).

Precision: ``"float64"`` (default) holds everything in float64. ``"float32"`` stores in
float32 the arrays the sweeps gather through the neighbour list (positions, velocities,
the per-particle factors, densities, masses: most of the sweeps' memory traffic), copied
from float64 masters before each sweep; the integrated state (x, u, ρ), the rates and
every sum stay float64 — a drift's increment u δt/2 is ~1e-5 of a coordinate, below what
a float32 coordinate can carry from step to step.
"""
from __future__ import annotations

import numpy as np

from ..config import ConfigError
from ..forces import SweepSpec, _all_equal
from ..shifting import Shifting
from ..walls import AdamiWalls, LJWalls, WallModel
from . import PRECISIONS, require
from . import elementwise as ew
from . import sweeps as sw
from .launch import TPB, blocks, grid_reduce_size
from .search import DeviceNeighbors

__all__ = ["DeviceStepper"]

# the state.extra arrays the device advances (the others are carried, permuted on sync)
_MANAGED = ("drho_dt", "acc", "u_shift", "x_nlist", "id", "wall_rho_offset")


def check_supported(model, shifting, density_filter_every) -> None:
    """ConfigError for a model option the device path does not have."""
    if density_filter_every:
        raise ConfigError("the Shepard density filter (density_filter > 0) runs on the CPU "
                          "only; use --device cpu or density_filter=0")
    if shifting is not None and type(shifting) is not Shifting:
        raise ConfigError(f"shifting law {type(shifting).__name__} has no device kernel")
    if getattr(model, "normal_backstop_on", False):
        raise ConfigError("the normal backstop (backstop 'normal') runs on the CPU only; use "
                          "--device cpu or backstop = pair")
    if model.density_diffusion == "antuono":
        raise ConfigError("antuono δ-SPH (its density-gradient pass) runs on the CPU only; "
                          "use --device cpu or density_diffusion = molteni or fourtakas")
    w = model.wall
    if (not isinstance(w, (AdamiWalls, LJWalls))
            and type(w).update is not WallModel.update):
        raise ConfigError(f"wall model {w.name!r} has no device kernel")


class DeviceStepper:
    """Drift–kick–drift on a CUDA device (see the module docstring)."""

    name = "stormer_verlet"

    def __init__(self, model, shifting=None, density_filter_every: int = 0, *,
                 precision: str = "float64", reorder_every: int = 0):
        self.cuda = require()
        check_supported(model, shifting, density_filter_every)
        if precision not in PRECISIONS:
            raise ConfigError(f"precision must be one of {', '.join(PRECISIONS)}, "
                              f"got {precision!r}")
        self.model = model
        self.shifting = shifting
        self.density_filter_every = 0
        self.precision = precision
        self.gdtype = np.float64 if precision == "float64" else np.float32
        self.reorder_every = int(reorder_every or 0)
        self.n_builds = 0
        self._host = None
        self._snap = None

    # -- host <-> device -------------------------------------------------------------------
    def upload(self, state) -> None:
        """Copy ``state`` to the device (and take it as the state this stepper advances)."""
        cuda = self.cuda
        m = self.model
        n, d = state.x.shape
        nf = state.n_fluid
        ex = state.extra
        self.n, self.nf, self.dim = n, nf, d
        dev = cuda.to_device
        self.x, self.u, self.m = dev(state.x), dev(state.u), dev(state.m)
        self.rho, self.p = dev(state.rho), dev(state.p)
        self.drho = dev(_extra(ex, "drho_dt", (nf,)))
        self.acc = dev(_extra(ex, "acc", (nf, d)))
        self.du = dev(_extra(ex, "u_shift", (nf, d)))
        x0 = ex.get("x_nlist")
        self.x0 = dev(x0 if x0 is not None and x0.shape == state.x.shape else state.x)
        self._ids_up = (np.array(ex["id"]) if "id" in ex else np.arange(n, dtype=np.int64))
        self.ids = dev(self._ids_up)
        self._with_ids = "id" in ex   # (written back once there is an order to keep)
        self._have_drho = "drho_dt" in ex and ex["drho_dt"].shape == (nf,)
        self.uniform = bool(_all_equal(state.m))
        G = self.gdtype
        self.uvisc = cuda.device_array((n, d), dtype=G)
        self.uadv = dev(state.u)                 # fluid rows: u + δu; walls: their u
        self.dug = cuda.to_device(np.zeros((n, d), dtype=G))   # δu with walls at 0
        self.grad_c = cuda.device_array((nf, d))
        self.P, self.R, self.V, self.Ri = (cuda.device_array(n, dtype=G) for _ in range(4))
        if G is np.float64:
            self.xg, self.rhog, self.mg, self.ug = self.x, self.rho, self.m, None
        else:
            self.xg = cuda.device_array((n, d), dtype=G)
            self.rhog = cuda.device_array(n, dtype=G)
            self.mg = cuda.device_array(n, dtype=G)
            self.ug = cuda.device_array((n, d), dtype=G)
            ew.copy1[blocks(n), TPB](self.mg, self.m, 0, n)
        if m.wall.mirror:
            try:
                self.wall_n = dev(ex["wall_normal"])
                self.wall_d = dev(ex["wall_depth"])
            except KeyError:
                raise ConfigError(f"wall model {m.wall.name!r} needs state.extra"
                                  "['wall_normal'] and ['wall_depth']") from None
        else:
            self.wall_n = dev(np.zeros((1, d)))
            self.wall_d = dev(np.zeros(1))
        # the lj walls' continuity offset (state.extra['wall_rho_offset'], zero on fluid
        # rows): carried on, or set at the first wall state (as the CPU's LJWalls.update)
        off = ex.get("wall_rho_offset")
        self._lj = isinstance(m.wall, LJWalls) and n > nf
        self._off_init = self._lj and (off is None or off.shape != (n,))
        self.wall_off = dev(np.zeros(n) if off is None or off.shape != (n,)
                            else np.ascontiguousarray(off, dtype=float))
        self.L = dev(np.asarray(m.box, dtype=float))
        self.g = dev(np.asarray(m.body_acceleration, dtype=float))
        self.delta_g = dev(np.asarray(m._delta_g, dtype=float))
        e = m.eos
        self.eos = dev(np.array([e.rho0, e.c0, e.xi, e.C], dtype=float))
        self.scalar = cuda.device_array(1)
        self.nb = DeviceNeighbors(n, nf, d, m.search_radius, np.asarray(m.box, dtype=float))
        self._build()
        self._host = state
        self._snap = None

    def sync(self, state) -> None:
        """Bring the device's pressures up to date (as the CPU ``sync``) and copy the state
        into the host ``state`` (which becomes the state this stepper advances)."""
        if self._host is None:
            self.upload(state)
        self._update_neighbors()
        self._update_pressure(None)
        self._download(state)
        self._host = state

    def _download(self, state) -> None:
        for name in ("x", "u", "m", "rho", "p"):
            getattr(self, name).copy_to_host(getattr(state, name))
        ex = state.extra
        ex["drho_dt"] = self.drho.copy_to_host()
        ex["acc"] = self.acc.copy_to_host()
        if self.shifting is not None or "u_shift" in ex:
            ex["u_shift"] = self.du.copy_to_host()
        ex["x_nlist"] = self.x0.copy_to_host()
        if self._lj and not self._off_init:
            ex["wall_rho_offset"] = self.wall_off.copy_to_host()
        if self._with_ids:
            ids = self.ids.copy_to_host()
            _permute_carried(ex, self._ids_up, ids, self.n, self.nf)
            ex["id"] = ids
            self._ids_up = ids.copy()

    def probe(self, fn):
        """``fn(sim)`` with the host state synced first (for stop criteria that read it)."""
        def probed(sim):
            self.sync(sim.state)
            return fn(sim)
        probed.__name__ = getattr(fn, "__name__", "probe")
        return probed

    # -- the integrator's interface --------------------------------------------------------
    def initialize(self, state) -> None:
        """Upload ``state``; dρ/dt at it unless the state carries it (a resume)."""
        self.upload(state)
        if not self._have_drho:
            self._density_rate(self.u)
        self._update_neighbors()
        self._update_pressure(None)

    def step(self, state, dt: float) -> None:
        """Advance the device state by δt; the host ``state``'s time and step count on."""
        if state is not self._host:   # (a state swapped in by the caller)
            self.initialize(state)
        m = self.model
        nf = self.nf
        bn = blocks(nf)
        if self.shifting is not None:
            self._step_shifted(dt)
        else:
            ew.drift[bn, TPB](self.x, self.u, self.rho, self.drho, nf, 0.5 * dt, self.L, True)
            if m.nu > 0:
                ew.advance2[bn, TPB](self.uvisc, self.u, self.acc, nf, 0.5 * dt)
            self._acceleration(m.nu > 0, False, False)
            ew.advance2[bn, TPB](self.u, self.u, self.acc, nf, dt)
            ew.drift[bn, TPB](self.x, self.u, self.rho, self.drho, nf, 0.5 * dt, self.L,
                              False)
            self._density_rate(self.u)
            ew.advance1[bn, TPB](self.rho, self.rho, self.drho, nf, 0.5 * dt)
        state.time += dt
        state.step += 1
        if self.reorder_every and state.step % self.reorder_every == 0:
            self.reorder()

    def _step_shifted(self, dt) -> None:
        """The step of :meth:`StormerVerlet._step_shifted`: particles drift with ũ = u + δu."""
        m = self.model
        nf = self.nf
        bn = blocks(nf)
        ew.add2[bn, TPB](self.uadv, self.u, self.du, nf)
        ew.drift[bn, TPB](self.x, self.uadv, self.rho, self.drho, nf, 0.5 * dt, self.L, True)
        if m.nu > 0:
            ew.advance2[bn, TPB](self.uvisc, self.u, self.acc, nf, 0.5 * dt)
        if m.transport_stress:
            ew.copy2[bn, TPB](self.dug, self.du, 0, nf)
        self._acceleration(m.nu > 0, True, m.transport_stress)
        ew.advance2[bn, TPB](self.u, self.u, self.acc, nf, dt)
        ew.set1[1, 1](self.scalar, 0, 0.0)
        ew.max_speed2[grid_reduce_size(nf), TPB](self.u, nf, self.scalar)
        ew.shift_velocity[bn, TPB](self.grad_c, nf, -self.shifting.A * m.h, self.scalar,
                                   self.du)
        ew.add2[bn, TPB](self.uadv, self.u, self.du, nf)
        ew.drift[bn, TPB](self.x, self.uadv, self.rho, self.drho, nf, 0.5 * dt, self.L,
                          False)
        self._density_rate(self.uadv)
        ew.advance1[bn, TPB](self.rho, self.rho, self.drho, nf, 0.5 * dt)

    # -- the model's right-hand side -------------------------------------------------------
    def _build(self) -> None:
        self.nb.build(self.x0)
        self.n_builds += 1

    def _update_neighbors(self) -> None:
        """Rebuild the Verlet list if a fluid particle moved more than skin/2 since the last
        build (:meth:`WCSPH.update_neighbors`; one number read back)."""
        m = self.model
        half_skin = 0.5 * (m.search_radius - m.kernel.radius(m.h))
        ew.set1[1, 1](self.scalar, 0, 0.0)
        ew.max_displacement2[grid_reduce_size(self.nf), TPB](self.x, self.x0, self.L, self.nf,
                                                             self.scalar)
        if float(self.scalar.copy_to_host()[0]) > half_skin ** 2:
            ew.copy2[blocks(self.n), TPB](self.x0, self.x, 0, self.n)
            self._build()

    def _update_pressure(self, predicted: bool) -> None:
        """Tait pressure of the fluid; the fluid rows of u_visc (u, or the predicted
        mid-step velocity already in them); the wall state (:meth:`WCSPH.update_pressure`)."""
        m = self.model
        e = m.eos
        n, nf = self.n, self.nf
        sw.tait_fluid[blocks(nf), TPB](self.rho, self.p, nf, e.rho0, e.c0, e.xi, e.C)
        if not predicted:
            ew.copy2[blocks(nf), TPB](self.uvisc, self.u, 0, nf)
        if n > nf:
            if isinstance(m.wall, (AdamiWalls, LJWalls)):
                nb = self.nb
                sw.make_wall_state(m.kernel, lj=self._lj)[blocks(n - nf), TPB](
                    self.x, self.u, self.m, self.rho, self.p, nf, n, nb.cnt, nb.nbr, self.L,
                    float(m.h), self.g, self.eos, self.uvisc, self.wall_off,
                    self._off_init)
                self._off_init = False
            else:
                ew.copy2[blocks(n - nf), TPB](self.uvisc, self.u, nf, n)

    def _acceleration(self, predicted, grad_c, stress) -> None:
        self._update_neighbors()
        self._update_pressure(predicted)
        self._sweep(True, False, grad_c, self.u, stress)

    def _density_rate(self, u) -> None:
        self._update_neighbors()
        self._sweep(False, True, False, u, False)

    def _sweep(self, force, drho, grad_c, u, stress) -> None:
        m = self.model
        n, nf, d = self.n, self.nf, self.dim
        if force or grad_c or m.k != 1.0 or m._delta_dc > 0.0:
            sw.factors[blocks(n), TPB](self.rho, self.m, self.p, float(m.k), n, self.P,
                                       self.R, self.V, self.Ri)
        ug = u
        if self.ug is not None:   # float32 gathers: refresh the copies of the masters
            ew.copy2[blocks(n), TPB](self.xg, self.x, 0, n)
            ew.copy1[blocks(n), TPB](self.rhog, self.rho, 0, n)
            ew.copy2[blocks(n), TPB](self.ug, u, 0, n)
            ug = self.ug
        spec = SweepSpec(
            dim=d, periodic=tuple(bool(v > 0.0) for v in m.box[:d]), walls=n > nf,
            force=bool(force), drho=bool(drho), grad_c=bool(grad_c), viscous=m.nu > 0.0,
            morris=m.viscous == "morris", lj=m.lj_D > 0.0,
            walls_in_pressure=bool(m.wall.walls_in_pressure), mirror=bool(m.wall.mirror),
            stress=bool(stress), k_one=m.k == 1.0, delta=m._delta_dc > 0.0,
            uniform_mass=self.uniform, kernel=m.kernel.name)
        f = sw.make_sweep(spec, m.kernel, body=bool(m.body_acceleration.any()))
        nb = self.nb
        f[blocks(nf), TPB](self.xg, ug, self.uvisc, self.mg, self.rhog, self.P, self.R,
                           self.V, self.Ri, nf, nb.cnt, nb.nbr, self.L, float(m.h),
                           float(m.nu), float(m.visc_scale), float(m.k), float(m.lj_D),
                           float(m.lj_r0), self.wall_n, self.wall_d,
                           0.5 * m.dx if m.wall.mirror else 0.0, float(m._delta_dc),
                           self.delta_g, self.dug, self.g, self.acc, self.drho, self.grad_c)

    # -- cell order ------------------------------------------------------------------------
    def reorder(self) -> None:
        """Sort the fluid rows into cell order on the device (every per-particle array
        moves; ``id`` keeps each row's original index) and rebuild the list at the
        permuted reference positions, as :meth:`Simulation.reorder`."""
        cuda = self.cuda
        n, nf = self.n, self.nf
        _, _, order = self.nb.cell_sort(self.x, nf)
        self._with_ids = True
        bn = blocks(n)
        for name in ("x", "u", "x0"):
            src = getattr(self, name)
            dst = cuda.device_array_like(src)
            ew.permute2[bn, TPB](dst, src, order, nf, n)
            setattr(self, name, dst)
        for name in ("m", "rho", "p", "ids"):
            src = getattr(self, name)
            dst = cuda.device_array_like(src)
            ew.permute1[bn, TPB](dst, src, order, nf, n)
            setattr(self, name, dst)
        for name in ("acc", "du"):
            src = getattr(self, name)
            dst = cuda.device_array_like(src)
            ew.permute2[blocks(nf), TPB](dst, src, order, nf, nf)
            setattr(self, name, dst)
        dst = cuda.device_array_like(self.drho)
        ew.permute1[blocks(nf), TPB](dst, self.drho, order, nf, nf)
        self.drho = dst
        if self.ug is None:
            self.xg, self.rhog, self.mg = self.x, self.rho, self.m
        else:
            ew.copy1[bn, TPB](self.mg, self.m, 0, n)
        self._build()

    def nbytes(self) -> int:
        """Device memory held by the state, its buffers and the neighbour list (bytes)."""
        kind = type(self.x)
        arrs = {id(v): v for v in vars(self).values() if isinstance(v, kind)}
        return int(sum(a.nbytes for a in arrs.values())) + self.nb.nbytes()


def _extra(ex, key, shape):
    v = ex.get(key)
    if v is None or v.shape != shape:
        return np.zeros(shape)
    return np.ascontiguousarray(v, dtype=float)


def _permute_carried(ex, ids_before, ids_now, n, nf) -> None:
    """Permute the host extras the device does not advance (wall geometry, ...) from the
    row order of ``ids_before`` to that of ``ids_now`` (each the rows' original indices)."""
    if np.array_equal(ids_before, ids_now):
        return
    pos = np.empty(n, dtype=np.int64)
    pos[ids_before] = np.arange(n)
    src = pos[ids_now]
    for k, a in ex.items():
        if k in _MANAGED or not isinstance(a, np.ndarray) or a.ndim < 1:
            continue
        if a.shape[0] == n:
            a[:] = a[src]
        elif a.shape[0] == nf:
            a[:] = a[src[:nf]]
