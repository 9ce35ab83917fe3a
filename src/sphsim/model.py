"""The weakly compressible SPH model (§5): what the right-hand side of the equations is.

:class:`WCSPH` holds the physical and numerical parameters (kernel, h, Tait law, viscosity,
k, body force, wall model, periodic box) and evaluates, for a :class:`ParticleState`:

- :meth:`WCSPH.density_rate` — dρ_a/dt = −ρ_a D~^k{u}_a over fluid and wall neighbours;
- :meth:`WCSPH.acceleration` — du_a/dt = (Σ_b F^int + F^diss + F^wall) / m_a + g;
- the pressure from the Tait law, and the wall state from the wall model.

It keeps a Verlet neighbour list of radius (support·h + skin), rebuilt only when some
particle has moved more than skin/2 since the last build; the list and the positions it was
built at are part of the state (``state.extra['x_nlist']``), so a resumed run rebuilds the
very same list and reproduces the uninterrupted run bit for bit.
The run control (time stepping, output) lives in :mod:`sphsim.integrators` and
:mod:`sphsim.simulation`, not here.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from . import kernels as _kernels
from .backstop import normal_backstop
from .config import ConfigError
from .eos import Tait, tait_pressure
from .forces import (MirrorGeometry, PairParams, SweepParticles, gather_pairs, particle_factors,
                     sweep, viscous_lattice_factor)
from .neighbors import NeighborList, find_neighbors, min_image, periodic_lengths
from .paironce_list import BLOCK, PairOnceList, pair_once_list
from .renormalised import fluid_gradient, renormalised_density_rate
from .state import ParticleState
from .threads import equal_work_ranges, streaming_parallel
from .walls import WallModel, fluid_rows_of_walls, get_model

__all__ = ["WCSPH", "SWEEPS", "DENSITY_DIFFUSION"]

SWEEPS = ("pair_once", "gather")   # the pair traversals of WCSPH.sweep
DENSITY_DIFFUSION = ("none", "molteni", "fourtakas", "antuono")   # WCSPH.density_diffusion
CONTINUITY = ("k_family", "renormalised")                         # WCSPH.continuity
BACKSTOPS = ("pair", "normal")                                     # WCSPH.backstop


def _make_max_displacement2(par, dim):
    PAR = bool(par)
    DIM = int(dim)   # a constant of the variant: the component loop unrolls

    @njit(cache=True, parallel=PAR)
    def max_displacement2(x, x0, L, n):
        PAR  # (closure cells: key the variants apart in Numba's cache)
        best = 0.0
        for a in prange(n):
            s = 0.0
            for c in range(DIM):
                dx = min_image(x[a, c] - x0[a, c], L[c])
                s += dx * dx
            best = max(best, s)
        return best

    return max_displacement2


def _make_tait_fluid(par):
    PAR = bool(par)

    @njit(cache=True, parallel=PAR)
    def tait_fluid(rho, p, n, rho0, c0, xi, C):
        PAR  # (a closure cell: keys the two variants apart in Numba's cache)
        for a in prange(n):
            p[a] = tait_pressure(rho[a], rho0, rho0 * c0 * c0, xi, C)

    return tait_fluid


# streaming O(N), serial or parallel by size (sphsim.threads.streaming_parallel)
_MAX_DISPLACEMENT2 = {(p, d): _make_max_displacement2(p, d) for p in (False, True)
                      for d in (1, 2, 3)}
_TAIT_FLUID = (_make_tait_fluid(False), _make_tait_fluid(True))


def _max_displacement2(x, x0, L, n):
    return _MAX_DISPLACEMENT2[streaming_parallel(n), x.shape[1]](x, x0, L, n)


def _tait_fluid(rho, p, n, rho0, c0, xi, C):
    _TAIT_FLUID[streaming_parallel(n)](rho, p, n, rho0, c0, xi, C)


@dataclass(kw_only=True)
class WCSPH:
    """Weakly compressible SPH after Violeau (§5).

    Parameters
    ----------
    dim : 2 or 3.
    h : smoothing length; dx : fluid particle spacing (for defaults and the lattice factor).
    eos : the Tait law (ρ0, c0, ξ, C).
    nu : kinematic viscosity (μ = ρν); 0 switches the dissipative force off.
    k : the exponent of the k-family operators (1 = classical).
    body_acceleration : (d,) uniform external acceleration (gravity, a driving force).
    kernel : registered kernel name. box : periodic lengths (d,), 0 = open axis.
    wall : a wall model name or instance (:mod:`sphsim.walls`).
    lj_D, lj_r0 : Lennard-Jones strength (velocity²) and range; None = the defaults
        r0 = wall spacing and D = ½ (c0 r0 / h)², the stiffest wall whose small oscillations
        (ω² = 8 D / r0²) are resolved by the acoustic step 0.25 h/c0 with ω δt ≤ ½; D = 0
        switches it off. Only used if the wall model uses LJ (or lj_D is given).
    backstop : how that repulsion acts: ``"pair"`` — along each fluid–wall pair (§2);
        ``"normal"`` — along each wall particle's normal, a function of the distance to the
        wall surface (:mod:`sphsim.backstop`), the same anywhere along a flat wall. Needs
        ``state.extra['wall_normal']`` and ``['wall_depth']``; CPU, one process.
    viscosity_correction : None, or an arrangement of
        :func:`~sphsim.forces.viscous_lattice_factor` ("lattice", "rows", "isotropic"): the
        dissipative force is divided by that factor λ so that the discrete viscous sum is
        exact for that particle arrangement (the case chooses the one its flow has).
    viscous : the dissipative force: ``"central"`` — the 2(d+2) form of §5
        (:func:`~sphsim.forces.viscous_pair`): central, so angular momentum is conserved
        exactly, but its response to a shear depends on the particle arrangement (11 % low on
        a lattice, 8 % low on sliding rows at h = 1.5 dx, 3.5 % high for a compression);
        ``"morris"`` — Morris, Fox & Zhu (1997) (:func:`~sphsim.forces.viscous_morris_pair`):
        within 0.3 % on any of these at h = 1.5 dx, but not central (angular momentum is not
        exactly conserved). Same cost.
    transport_stress : under particle shifting (particles moving with ũ = u + δu,
        :mod:`sphsim.shifting`), add the transport-velocity stress (1/ρ)∇·(ρ u ⊗ δu) of
        Adami, Hu & Adams (2013) to the momentum equation: the momentum a particle carries
        is advected with ũ, and this term puts back the flux of the difference. No effect
        without shifting.
    density_diffusion : δ-SPH density diffusion in the density rate
        (:func:`~sphsim.forces.density_diffusion_pair`): ``"none"``; ``"molteni"`` —
        Molteni & Colagrossi (2009), δ h c0 ∇²ρ; ``"fourtakas"`` — the same with the
        hydrostatic density difference (from ``body_acceleration``) removed (Fourtakas et
        al. 2019), for free-surface flow under gravity; ``"antuono"`` — the linear part of
        the density field removed with each particle's renormalised ⟨∇ρ⟩ (Antuono et al.
        2010; :mod:`sphsim.renormalised`), so no quadratic density field is diffused, one
        gradient pass more a density rate. Over fluid neighbours only.
    delta : the δ of δ-SPH (0.1, the value of Molteni & Colagrossi and of most codes).
    continuity : the density rate: ``"k_family"`` — D~^k of §4–5, the seed's, the adjoint
        of the pressure force; ``"renormalised"`` — −ρ⟨∇·u⟩ with the renormalised
        divergence (:func:`~sphsim.renormalised.renormalised_density_rate`), exact for a
        linear velocity at a free surface's truncated support (wall particles enter it as
        they enter D~, with their volumes and their own velocity); k = 1, δ-SPH ``none``,
        ``molteni`` or ``fourtakas``; one moment matrix a particle more per density
        rate.
    skin : Verlet skin as a fraction of the support radius.
    sweep : how the sweeps traverse the pairs, the same terms either way (equal at
        round-off): ``"pair_once"`` — each fluid–fluid pair evaluated once and added to both
        particles, in fixed blocks of the particle order (:mod:`sphsim.paironce`);
        ``"gather"`` — each fluid particle gathers over all its neighbours
        (:func:`sphsim.forces.sweep` over the CSR list; the MPI path's traversal);
        ``"auto"`` — the faster here: pair-once in 3D, the gather in 2D (docs/performance.md).
    """

    dim: int
    h: float
    dx: float
    eos: Tait
    nu: float = 0.0
    k: float = 1.0
    body_acceleration: tuple = ()
    kernel: str = _kernels.DEFAULT
    box: object = None
    wall: object = "adami"
    wall_spacing: float | None = None
    lj_D: float | None = None
    lj_r0: float | None = None
    backstop: str = "pair"
    viscosity_correction: str | None = None
    viscous: str = "central"
    transport_stress: bool = False
    density_diffusion: str = "none"
    delta: float = 0.1
    continuity: str = "k_family"
    skin: float = 0.1
    sweep: str = "auto"
    neighbors: NeighborList | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        self.kernel = _kernels.get(self.kernel, self.dim)
        self.box = periodic_lengths(self.box, self.dim)
        g = np.zeros(self.dim)
        if len(self.body_acceleration):
            g[:] = np.asarray(self.body_acceleration, dtype=float)
        self.body_acceleration = g
        if not isinstance(self.wall, WallModel):
            self.wall = get_model(self.wall)
        if self.wall_spacing is None:
            self.wall_spacing = self.wall.wall_spacing * self.dx
        if self.lj_r0 is None:
            self.lj_r0 = self.wall_spacing
        if self.lj_D is None:
            self.lj_D = (0.5 * (self.eos.c0 * self.lj_r0 / self.h) ** 2
                         if self.wall.uses_lj else 0.0)
        for what, value, known in (
                ("backstop", self.backstop, BACKSTOPS),
                ("viscous form", self.viscous, ("central", "morris")),
                ("density_diffusion", self.density_diffusion, DENSITY_DIFFUSION),
                ("sweep", self.sweep, ("auto",) + SWEEPS),
                ("continuity", self.continuity, CONTINUITY)):
            if value not in known:
                raise ConfigError(f"unknown {what} {value!r}; known: {', '.join(known)}")
        if not self.delta >= 0.0:
            raise ValueError(f"delta must be >= 0, got {self.delta}")
        if self.continuity == "renormalised" and (self.k != 1.0
                                                  or self.density_diffusion == "antuono"):
            raise ConfigError("continuity 'renormalised' is the k = 1 density rate, with "
                              "δ-SPH none, molteni or fourtakas (not antuono)")
        on = self.density_diffusion != "none"
        self._delta_dc = 2.0 * self.delta * self.h * self.eos.c0 if on else 0.0
        self._delta_g = (self.eos.rho0 / self.eos.c0 ** 2 * self.body_acceleration
                         if self.density_diffusion == "fourtakas" else np.zeros(self.dim))
        self._rho_grad = self._row_tasks = self._row_tasks_of = None
        self.visc_scale = (1.0 / viscous_lattice_factor(self.kernel, self.h, self.dx,
                                                        self.viscosity_correction,
                                                        form=self.viscous)
                           if self.viscosity_correction else 1.0)
        self.search_radius = self.kernel.radius(self.h) * (1.0 + self.skin)
        if self.lj_D > 0.0 and self.lj_r0 > self.kernel.radius(self.h):
            # (the sweeps sum the repulsion over the listed pairs, which reach the kernel
            # support for certain and beyond it only until the next rebuild)
            raise ConfigError(
                f"Lennard-Jones range lj_r0 = {self.lj_r0:.4g} exceeds the kernel support "
                f"{self.kernel.radius(self.h):.4g}: the repulsion would be cut wherever the "
                f"neighbour list ends; use lj_r0 ≤ the support (default: the wall spacing)")
        short = np.nonzero((self.box > 0.0) & (self.box < 2.0 * self.search_radius))[0]
        if short.size:
            # (the minimum image needs it; raised here, at set-up, as a configuration error)
            ax = "xyz"[short[0]]
            raise ConfigError(
                f"periodic length {float(self.box[short[0]]):.4g} along {ax} is shorter than "
                f"twice the search radius, 2 × {self.search_radius:.4g} (kernel support plus "
                f"Verlet skin): more particles along {ax}, or a smaller h")
        self.n_builds = 0
        self.moving_walls = False   # set by the integrator when a solid changes position
        self._p_rho_k1 = self._u_visc = self._u_adv = None
        self._pairs_now = self._pairs_of = None   # the list in the sweep's form, and its key
        self._wall_rows = self._wall_rows_of = None

    # -- neighbours -----------------------------------------------------------------------
    def update_neighbors(self, state: ParticleState, force: bool = False) -> bool:
        """Rebuild the Verlet list if a particle moved more than skin/2; True if rebuilt."""
        x0 = state.extra.get("x_nlist")
        if self.neighbors is None or force or x0 is None or x0.shape != state.x.shape:
            if x0 is None or x0.shape != state.x.shape:
                x0 = state.x.copy()
            self._build(state, x0)
            return True
        half_skin = 0.5 * (self.search_radius - self.kernel.radius(self.h))
        n_watch = state.n if self.moving_walls else state.n_fluid
        if _max_displacement2(state.x, x0, self.box, n_watch) > half_skin ** 2:
            self._build(state, state.x.copy())
            return True
        return False

    def _build(self, state, x0):
        state.extra["x_nlist"] = x0
        # the list it replaces is overwritten: ``self.neighbors`` is valid until the next
        # rebuild (nothing in the package holds it longer)
        # wall rows with their fluid neighbours only: nothing reads a wall–wall pair
        self.neighbors = find_neighbors(x0, self.search_radius, self.box,
                                        reuse=self.neighbors, n_full=state.n_fluid)
        self.n_builds += 1

    # -- the right-hand side ----------------------------------------------------------------
    def _buffers(self, state):
        n, d = state.x.shape
        if self._p_rho_k1 is None or self._p_rho_k1.shape[0] != n:
            self._p_rho_k1 = np.empty(n)
            self._rho_km1 = np.empty(n)
            self._V = np.empty(n)
            self._inv_rho = np.empty(n)
            self._u_visc = np.empty((n, d))

    def update_pressure(self, state: ParticleState, u_visc: np.ndarray | None = None) -> None:
        """Fluid pressure from the Tait law; wall ρ, p and viscous velocity from the wall model.
        ``u_visc`` (n_fluid, d): the fluid velocity the dissipative force sees (default u).

        Needs an up-to-date neighbour list (the wall model gathers over it).
        """
        self._buffers(state)
        e = self.eos
        _tait_fluid(state.rho, state.p, state.n_fluid, e.rho0, e.c0, e.xi, e.C)
        self._u_visc[: state.n_fluid] = state.u[: state.n_fluid] if u_visc is None else u_visc
        self.wall.update(self, state, self._u_visc)

    def _sweep(self, state, *, acc=None, drho=None, grad_c=None, u=None, u_shift=None):
        """One sweep writing what is given: ``acc``, ``drho``, ``grad_c``; ``u`` replaces
        the velocity of the density rate, ``u_shift`` (N, d) adds the transport-velocity
        stress."""
        self._buffers(state)
        if acc is not None or grad_c is not None or self.k != 1.0 or self._delta_dc > 0.0:
            # (the density rate alone, k = 1, no δ-SPH, reads none of the factors)
            particle_factors(state.rho, state.m, state.p, float(self.k),
                             self._p_rho_k1, self._rho_km1, self._V, self._inv_rho)
        particles = SweepParticles(
            x=state.x, u=state.u if u is None else u, u_visc=self._u_visc, m=state.m,
            rho=state.rho, p_rho_k1=self._p_rho_k1, rho_km1=self._rho_km1, V=self._V,
            inv_rho=self._inv_rho, n_fluid=state.n_fluid)
        antuono = (drho is not None and self._delta_dc > 0.0
                   and self.density_diffusion == "antuono")
        params = PairParams(
            L=self.box, h=float(self.h), nu=float(self.nu), visc_scale=float(self.visc_scale),
            k=float(self.k), D=0.0 if self.backstop == "normal" else float(self.lj_D),
            r0=float(self.lj_r0),
            delta_dc=float(self._delta_dc), delta_g=self._delta_g,
            rho_grad=self._density_gradient(state) if antuono else None)
        sweep(particles, self._pairs(state), params,
              kernel=self.kernel, walls_in_pressure=self.wall.walls_in_pressure,
              morris=self.viscous == "morris", mirror=self._mirror_geometry(state),
              u_shift=u_shift, acc=acc, drho=drho, grad_c=grad_c)

    def _density_gradient(self, state) -> np.ndarray:
        """Every fluid particle's renormalised ⟨∇ρ⟩ (n_fluid, d) over its fluid neighbours
        (:func:`sphsim.renormalised.fluid_gradient`), for ``antuono`` δ-SPH; the volumes
        m/ρ of the current :func:`particle_factors`."""
        nl, nf = self.neighbors, state.n_fluid
        if self._rho_grad is None or self._rho_grad.shape != (nf, self.dim):
            self._rho_grad = np.empty((nf, self.dim))
        return fluid_gradient(state.x, state.rho, self._V, nf, nl.offsets, nl.indices,
                              self._fluid_row_tasks(state), self.box, self.kernel,
                              self.h, out=self._rho_grad)

    def _fluid_row_tasks(self, state) -> np.ndarray:
        """The fluid rows in ranges of equal work, once per list build: for the gathers
        outside the sweep (⟨∇ρ⟩, the renormalised rate, the normal backstop)."""
        key = (id(self.neighbors), self.n_builds, state.n_fluid)
        if self._row_tasks_of != key:
            self._row_tasks = equal_work_ranges(self.neighbors.offsets, 0, state.n_fluid)
            self._row_tasks_of = key
        return self._row_tasks

    @property
    def normal_backstop_on(self) -> bool:
        """The wall repulsion is on (D > 0) and acts along the wall's normal."""
        return self.backstop == "normal" and self.lj_D > 0.0

    @property
    def repulsion_range(self) -> float:
        """r0 along each pair; s0 = dx/2 (the first fluid row) from the wall, normal form."""
        return 0.5 * self.dx if self.backstop == "normal" else float(self.lj_r0)

    @property
    def traversal(self) -> str:
        """The sweep's traversal in use: :attr:`sweep`, with ``"auto"`` resolved."""
        if self.sweep == "auto":
            return "pair_once" if self.dim == 3 else "gather"
        return self.sweep

    def _pairs(self, state):
        """The current neighbour list in the form :attr:`sweep` traverses: the CSR list, or
        its :class:`~sphsim.paironce_list.PairOnceList`, made once per list build."""
        nl = self.neighbors
        key = (id(nl), self.n_builds, state.n_fluid, self.traversal)
        if self._pairs_of != key:
            if self.traversal == "gather":
                self._pairs_now = gather_pairs(nl.offsets, nl.indices, state.n_fluid)
            else:
                old = self._pairs_now if isinstance(self._pairs_now, PairOnceList) else None
                self._pairs_now = pair_once_list(nl.offsets, nl.indices, state.n_fluid,
                                                 BLOCK[self.dim], reuse=old)
            self._pairs_of = key
        return self._pairs_now

    def wall_rows(self, state) -> NeighborList:
        """The wall particles' fluid neighbours, made once per list build: the rows the
        wall models gather over. The search's own wall rows where it listed only their
        fluid neighbours (``n_full`` = n_fluid), with ranges of equal work; else
        :func:`sphsim.walls.fluid_rows_of_walls` (the full rows of the processes' lists)."""
        nl = self.neighbors
        nf = state.n_fluid
        key = (id(nl), self.n_builds, nf)
        if self._wall_rows_of != key:
            if nl.n_full == nf:
                self._wall_rows = NeighborList(
                    offsets=nl.offsets, indices=nl.indices, radius=nl.radius, box=nl.box,
                    tasks=equal_work_ranges(nl.offsets, nf, state.n), n_full=nf)
            else:
                prev = self._wall_rows
                reuse = prev if prev is not None and prev.n_full is None else None
                self._wall_rows = fluid_rows_of_walls(nl, nf, reuse=reuse)
            self._wall_rows_of = key
        return self._wall_rows

    def _mirror_geometry(self, state) -> MirrorGeometry | None:
        """Where the wall particles lie, for a mirror wall model (None for the others).
        d_min = dx/2, the initial distance of the first fluid row from a wall."""
        if not self.wall.mirror:
            return None
        normal, depth = self._wall_geometry(state, f"wall model {self.wall.name!r}")
        return MirrorGeometry(normal=normal, depth=depth, d_min=0.5 * self.dx)

    @staticmethod
    def _wall_geometry(state, who: str):
        """The wall particles' (normal, depth) of ``state.extra``; ``who`` needs them."""
        try:
            return state.extra["wall_normal"], state.extra["wall_depth"]
        except KeyError:
            raise ValueError(f"{who} needs state.extra['wall_normal'] and ['wall_depth'] "
                             "(sphsim.walls.box_wall_geometry)") from None

    def _with_walls(self, state, fluid_rows, wall_rows):
        """An (N, d) array: ``fluid_rows`` for the fluid, ``wall_rows`` (N, d) for walls."""
        nf = state.n_fluid
        if self._u_adv is None or self._u_adv.shape != state.x.shape:
            self._u_adv = np.empty_like(state.x)
        out = self._u_adv
        out[:nf] = fluid_rows
        out[nf:] = wall_rows[nf:] if wall_rows is not None else 0.0
        return out

    def acceleration(self, state: ParticleState, out: np.ndarray | None = None,
                     u_visc: np.ndarray | None = None, grad_c: np.ndarray | None = None,
                     u_shift: np.ndarray | None = None) -> np.ndarray:
        """du/dt (n_fluid, d) at the current positions and densities (pressure updated here).

        ``u_visc`` (n_fluid, d): the fluid velocity the dissipative force sees (default u).
        ``grad_c`` (n_fluid, d): if given, receives G{1} in the same sweep (for shifting).
        ``u_shift`` (n_fluid, d): the transport velocity δu = ũ − u of the fluid; if given,
        the transport-velocity stress (1/ρ)∇·(ρ u ⊗ δu) is added
        (:func:`~sphsim.forces.transport_stress_pair`).
        """
        nf = state.n_fluid
        out = np.empty((nf, self.dim)) if out is None else out
        self.update_neighbors(state)
        self.update_pressure(state, u_visc)
        u_shift_all = None if u_shift is None else self._with_walls(state, u_shift, None)
        self._sweep(state, acc=out, grad_c=grad_c, u_shift=u_shift_all)
        if self.normal_backstop_on and state.n > nf:
            self._normal_backstop(state, out)
        if self.body_acceleration.any():  # (a zero vector would be a pass for nothing)
            out += self.body_acceleration
        return out

    def _normal_backstop(self, state, out) -> None:
        """Add the wall-normal repulsion (:mod:`sphsim.backstop`), s0 = repulsion_range."""
        nl, nf = self.neighbors, state.n_fluid
        normal, depth = self._wall_geometry(state, "backstop 'normal'")
        k = self.kernel
        normal_backstop(state.x, nl.offsets, nl.indices, self._fluid_row_tasks(state), nf,
                        normal, depth, self.box, k.breaks, k.coefs, float(self.h),
                        self.repulsion_range, float(self.lj_D), out)

    def density_rate(self, state: ParticleState, out: np.ndarray | None = None,
                     grad_c: np.ndarray | None = None,
                     u_adv: np.ndarray | None = None) -> np.ndarray:
        """dρ/dt (n_fluid,) at the current positions (D~^k, §5); in the same sweep, G{1} into
        ``grad_c`` (n_fluid, d) if given (for particle shifting).

        ``u_adv`` (n_fluid, d): the velocity the fluid particles actually move with (the
        transport velocity ũ = u + δu under shifting; default u). The rate is then
        dρ_a/dt = ρ_a^(1−2k) Σ_b V_b (ρ_a ρ_b)^k (ũ_a − ũ_b)·w'_ab e_ab, walls carrying
        their own velocity: with fixed particle masses, mass is carried by the particles,
        so the density must follow their motion (with k = 1 and walls at rest it is exactly
        the time derivative of the summation density Σ_b m_b w_ab)."""
        nf = state.n_fluid
        out = np.empty(nf) if out is None else out
        self.update_neighbors(state)
        u = None if u_adv is None else self._with_walls(state, u_adv, state.u)
        if self.continuity == "renormalised":
            self._renormalised_rate(state, out, state.u if u is None else u)
            if grad_c is not None:
                self._sweep(state, grad_c=grad_c)
            return out
        self._sweep(state, drho=out, grad_c=grad_c, u=u)
        return out

    def _renormalised_rate(self, state, out, u) -> None:
        nl, nf = self.neighbors, state.n_fluid
        self._buffers(state)
        np.divide(state.m, state.rho, out=self._V)
        renormalised_density_rate(state.x, u, state.rho, self._V, nf, nl.offsets, nl.indices,
                                  self._fluid_row_tasks(state), self.box, self.kernel,
                                  self.h, self._delta_dc, self._delta_g, out)

    def shepard_filter_density(self, state: ParticleState) -> None:
        """Re-initialise fluid densities by the Shepard filter ρ_a = J^γ{ρ}_a =
        Σ_b m_b w_ab / Σ_b V_b w_ab over fluid and wall neighbours (Colagrossi & Landrini
        2003): ties the continuity density back to the particle arrangement, removing the
        slow drift of a confined flow. Mass is untouched; not time-reversible."""
        from .operators import J_gamma
        self.update_neighbors(state)
        self.update_pressure(state)  # wall densities
        nf = state.n_fluid
        rho = J_gamma(state.x, state.m, state.rho, state.rho, self.h, self.kernel, self.box,
                      neighbors=self.neighbors)
        state.rho[:nf] = rho[:nf]

    # -- derived parameters -----------------------------------------------------------------
    def describe(self) -> dict:
        """The derived parameters printed at start and saved with the run."""
        return {
            "kernel": self.kernel.name, "h": self.h, "dx": self.dx, "h_over_dx": self.h / self.dx,
            "support_radius": self.kernel.radius(self.h), "c0": self.eos.c0,
            "rho0": self.eos.rho0, "tait_xi": self.eos.xi, "tait_C": self.eos.C,
            "background_pressure": self.eos.background, "nu": self.nu, "k": self.k,
            "wall": self.wall.name, "wall_spacing": self.wall_spacing,
            "lj_D": self.lj_D, "lj_r0": self.lj_r0, "viscosity_scale": self.visc_scale,
            "viscous": self.viscous, "transport_stress": self.transport_stress,
            "density_diffusion": self.density_diffusion, "delta": self.delta,
            "continuity": self.continuity, "skin": self.skin, "backstop": self.backstop,
        }
