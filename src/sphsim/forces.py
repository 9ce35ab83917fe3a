"""§5 and §2: the one fused sweep of the weakly compressible scheme, over the pair terms of
:mod:`sphsim.pairs` (re-exported here).

:func:`sweep` is the one neighbour traversal of the solver: a ``prange`` over fluid particles
gathering over their neighbours (fluid and wall), no atomics. It is called twice per step
by the integrator: for the accelerations at the half-step positions, and for the density rate
at the end-of-step positions (§3 — the density is advanced in the drifts, so
the two are evaluated at different positions). The gathers over wall particles of the wall
models are in :mod:`sphsim.walls` (:func:`~sphsim.walls.wall_state_sweep`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .kernels import eval_fr_select
from .pairs import (density_diffusion_pair, density_diffusion_term, density_pair,
                    mirror_factor, pressure_pair, transport_stress_pair,
                    viscous_lattice_factor, viscous_morris_pair, viscous_pair, wall_pair)
from .threads import equal_work_ranges, streaming_parallel

__all__ = ["pressure_pair", "viscous_pair", "viscous_morris_pair", "mirror_factor",
           "wall_pair", "density_pair", "density_diffusion_pair", "transport_stress_pair",
           "sweep", "SweepSpec", "SweepParticles", "Pairs", "PairParams", "MirrorGeometry",
           "SweepOut", "gather_pairs", "compiled_sweep",
           "particle_factors", "viscous_lattice_factor"]


def _make_particle_factors(par):
    PAR = bool(par)

    @njit(cache=True, parallel=PAR)
    def factors(rho, m, p, k, p_rho_k1, rho_km1, V, inv_rho):
        PAR  # (a closure cell: keys the two variants apart in Numba's cache)
        for a in prange(rho.shape[0]):
            ri = 1.0 / rho[a]
            inv_rho[a] = ri
            V[a] = m[a] * ri
            if k == 1.0:
                p_rho_k1[a] = p[a] * ri * ri
                rho_km1[a] = 1.0
            else:
                rk = rho[a] ** (k - 1.0)
                rho_km1[a] = rk
                p_rho_k1[a] = p[a] * ri * ri / rk

    return factors


_PARTICLE_FACTORS = (_make_particle_factors(False), _make_particle_factors(True))


def particle_factors(rho, m, p, k, p_rho_k1, rho_km1, V, inv_rho):
    """Per-particle factors computed once, not per pair, into the arrays given:
    p_rho_k1 = p/ρ^(k+1), rho_km1 = ρ^(k−1), V = m/ρ, inv_rho = 1/ρ (a streaming loop,
    parallel only for many particles:
    :func:`sphsim.threads.streaming_parallel`)."""
    _PARTICLE_FACTORS[streaming_parallel(rho.shape[0])](rho, m, p, k, p_rho_k1, rho_km1,
                                                         V, inv_rho)


@njit(cache=True, inline="always")
def _image(dx, L, periodic):
    """min_image with the axis' periodicity known at compile time."""
    if periodic:
        if dx > 0.5 * L:
            dx -= L
        elif dx < -0.5 * L:
            dx += L
    return dx


@njit(cache=True)
def _all_equal(m):
    """Whether every entry equals m[0] (False for an empty array; a NaN differs from
    everything), without the temporary of ``np.all(m == m[0])`` (called twice a step): a
    branch-free count of the differences, which vectorises, unlike an early-exit loop
    (every mass is checked either way when they are all equal, the case that matters)."""
    if m.shape[0] == 0:
        return False
    m0 = m[0]
    c = 0
    for a in range(m.shape[0]):
        c += m[a] != m0
    return c == 0


class SweepSpec(NamedTuple):
    """What one compiled variant of :func:`sweep` computes: the flags are compile-time
    constants of the variant, so the hot loop carries no branch for an absent term
    (``uniform_mass`` is not a term: it replaces the per-pair load of m_b by m[0])."""

    dim: int
    periodic: tuple        # (d,) bools
    walls: bool            # wall particles present (b >= n_fluid)
    force: bool            # accelerations
    drho: bool             # density rate
    grad_c: bool           # G{1} for shifting
    viscous: bool          # ν > 0
    morris: bool           # Morris form of the dissipative force
    lj: bool               # Lennard-Jones wall repulsion
    walls_in_pressure: bool
    mirror: bool           # mirror no-slip velocity of wall particles
    stress: bool           # transport-velocity stress
    k_one: bool            # k == 1 (no powers)
    delta: bool            # δ-SPH density diffusion
    uniform_mass: bool     # every particle has the mass m[0] (no per-pair load of m_b)
    kernel: str            # kernel name (its table is a constant of the variant)
    delta_grad: bool = False   # δ-SPH with per-particle density gradients (Antuono)


class SweepParticles(NamedTuple):
    """The per-particle arrays a sweep reads: fluid rows a < n_fluid first, then walls."""

    x: np.ndarray          # (N, d) positions
    u: np.ndarray          # (N, d) velocity of the density rate and the stress (ũ if moved by it)
    u_visc: np.ndarray     # (N, d) velocity of the dissipative force (walls: wall or ghost)
    m: np.ndarray          # (N,) masses
    rho: np.ndarray        # (N,) densities
    p_rho_k1: np.ndarray   # (N,) p/ρ^(k+1)    (the factors of :func:`particle_factors`)
    rho_km1: np.ndarray    # (N,) ρ^(k−1)
    V: np.ndarray          # (N,) m/ρ
    inv_rho: np.ndarray    # (N,) 1/ρ
    n_fluid: int


class Pairs(NamedTuple):
    """A neighbour list in CSR form: a's neighbours are indices[offsets[a]:offsets[a + 1]];
    the sweep runs over the fluid rows in the ranges ``tasks`` (:func:`gather_pairs`)."""

    offsets: np.ndarray    # (N + 1,) int64
    indices: np.ndarray    # (pairs,) int64
    tasks: np.ndarray      # (TASKS + 1,) int64: fluid row ranges of about equal entries


def gather_pairs(offsets: np.ndarray, indices: np.ndarray, n_fluid: int) -> Pairs:
    """The :class:`Pairs` of a CSR list whose first ``n_fluid`` rows the sweep gathers
    over, cut into ranges of equal work (:func:`sphsim.threads.equal_work_ranges`): a
    fluid particle next to a wall has more neighbours than one at a free surface, and an
    even split of the rows would give one thread more of them."""
    return Pairs(offsets=offsets, indices=indices,
                 tasks=equal_work_ranges(offsets, 0, n_fluid))


class PairParams(NamedTuple):
    """The scalars (and small vectors) of the pair terms."""

    L: np.ndarray          # (d,) periodic lengths, 0 = open axis
    h: float               # smoothing length
    nu: float              # kinematic viscosity; 0 = no dissipative force
    visc_scale: float      # factor of the dissipative force (:func:`viscous_lattice_factor`)
    k: float               # exponent of the k-family (§4.1)
    D: float               # Lennard-Jones strength; 0 = no wall repulsion
    r0: float              # Lennard-Jones range
    delta_dc: float        # 2 δ h c0 of δ-SPH; 0 = no density diffusion
    delta_g: np.ndarray    # (d,) ρ0 g / c0² of its hydrostatic correction (or zeros)
    rho_grad: np.ndarray | None = None   # (n_fluid, d) ⟨∇ρ⟩ of Antuono's δ-SPH instead


class MirrorGeometry(NamedTuple):
    """Where each wall particle lies, for the mirror velocity of :func:`mirror_factor`."""

    normal: np.ndarray     # (N, d) unit normal of the wall surface, into the fluid
    depth: np.ndarray      # (N,) depth below the wall surface
    d_min: float           # the least fluid distance to the wall that β sees


class SweepOut(NamedTuple):
    """What a sweep writes, per fluid particle; an absent output is an empty array."""

    acc: np.ndarray        # (n_fluid, d) or (0, d)
    drho: np.ndarray       # (n_fluid,) or (0,)
    grad_c: np.ndarray     # (n_fluid, d) or (0, d)


_VARIANTS: dict = {}


def compiled_sweep(spec: SweepSpec, kernel):
    """The compiled variant of the sweep for ``spec`` and ``kernel`` (made once per process;
    Numba's cache keeps each variant on disk, keyed by its constants)."""
    key = (spec, kernel.breaks.tobytes(), kernel.frcoefs.tobytes())
    f = _VARIANTS.get(key)
    if f is None:
        f = _VARIANTS[key] = _make_sweep(spec, np.array(kernel.breaks),
                                         np.array(kernel.frcoefs))
    return f


def _make_sweep(spec: SweepSpec, BREAKS, FRCOEFS):
    # The closure holds only flags and arrays: Numba's cache keys a closure by its pickled
    # cell contents, which must be the same in every process (a captured dispatcher is not:
    # it pickles with a per-process id, and every process would recompile).
    DIM = spec.dim
    THREE = DIM == 3
    P0 = bool(spec.periodic[0])
    P1 = bool(spec.periodic[1])
    P2 = bool(spec.periodic[2]) if THREE else False
    WALLS = spec.walls
    FORCE = spec.force
    DRHO = spec.drho
    GRADC = spec.grad_c
    VISC = spec.viscous and spec.force
    MORRIS = spec.morris
    LJ = spec.lj and spec.walls and spec.force
    WALLS_IN_PRESSURE = spec.walls_in_pressure
    MIRROR = spec.mirror and spec.walls
    STRESS = spec.stress and spec.force
    KONE = spec.k_one
    DELTA = spec.delta and spec.drho
    DGRAD = spec.delta_grad
    UNIFORM = spec.uniform_mass

    # One kernel of ~150 lines, not split: every term is evaluated in the same pass over a's
    # neighbours, sharing the pair's x_ab, r_ab and fr in registers, and the switches of
    # `spec` are compile-time constants, so a term that is off is not compiled in.
    # fastmath: reassociation only. It lets LLVM vectorise the neighbour loop's sums
    # (see docs/performance.md); results change at round-off and stay deterministic. Not
    # nnan/ninf (NaN and Inf must reach the health check), and not contract/arcp/nsz with
    # it: with those, the code compiled in a process and the same code loaded from Numba's
    # cache in the next differ in the last bits, and a resume on a cold cache would not be
    # bit for bit the run it continues.
    # 30 arguments, flat: :func:`sweep` unpacks its named structures into plain arrays and
    # scalars, the argument types the loop is tuned with.
    @njit(cache=True, parallel=True, fastmath={"reassoc"})
    def sweep_variant(x, u, u_visc, m, rho, p_rho_k1, rho_km1, V, inv_rho, n_fluid, offsets,
                      indices, tasks, L, h, nu, visc_scale, k, D, r0, wall_n, wall_d, d_min,
                      delta_dc, delta_g, rho_grad, u_shift, acc, drho, grad_c):
        hinv = 1.0 / h
        frnorm = hinv ** (DIM + 2)
        M0 = m[0] if UNIFORM else 0.0
        L0 = L[0]
        L1 = L[1]
        L2 = L[2] if THREE else 0.0
        for t in prange(tasks.shape[0] - 1):   # fluid rows, in ranges of equal work
            for a in range(tasks[t], tasks[t + 1]):
                xa0 = x[a, 0]
                xa1 = x[a, 1]
                xa2 = x[a, 2] if THREE else 0.0
                ax0 = 0.0
                ax1 = 0.0
                ax2 = 0.0
                gc0 = 0.0
                gc1 = 0.0
                gc2 = 0.0
                t0 = 0.0
                t1 = 0.0
                t2 = 0.0
                dr = 0.0
                dd = 0.0
                p_rho_k1_a = p_rho_k1[a]
                rho_km1_a = rho_km1[a]
                rho_a = rho[a]
                if DRHO or STRESS:
                    ua0 = u[a, 0]
                    ua1 = u[a, 1]
                    ua2 = u[a, 2] if THREE else 0.0
                if VISC:
                    va0 = u_visc[a, 0]
                    va1 = u_visc[a, 1]
                    va2 = u_visc[a, 2] if THREE else 0.0
                if STRESS:
                    sa0 = u_shift[a, 0]
                    sa1 = u_shift[a, 1]
                    sa2 = u_shift[a, 2] if THREE else 0.0
                ga0 = ga1 = ga2 = 0.0
                if DGRAD:
                    ga0 = rho_grad[a, 0]
                    ga1 = rho_grad[a, 1]
                    ga2 = rho_grad[a, 2] if THREE else 0.0
                for j in range(offsets[a], offsets[a + 1]):
                    b = indices[j]
                    d0 = _image(xa0 - x[b, 0], L0, P0)
                    d1 = _image(xa1 - x[b, 1], L1, P1)
                    d2 = _image(xa2 - x[b, 2], L2, P2) if THREE else 0.0
                    # (every third component is under `if THREE`: LLVM may not fold a
                    # 2D run's x * 0.0 away, NaN and −0 being kept, and each would cost a
                    # multiply-add a pair)
                    r2 = d0 * d0 + d1 * d1
                    if THREE:
                        r2 += d2 * d2
                    # No branch on the support (faster: see docs/performance.md): beyond it
                    # fr = 0 and every term below is 0
                    # (wall_pair is 0 beyond r0 < the support); r2s keeps the self pair
                    # (r2 = 0, every term 0) out of 0/0.
                    r2s = r2 if r2 > 0.0 else 1.0
                    # w'_ab / r_ab, the kernel's table a constant of the variant
                    fr = eval_fr_select(np.sqrt(r2) * hinv, BREAKS, FRCOEFS) * frnorm
                    wall = WALLS and b >= n_fluid
                    # one mass for all (most cases): a constant instead of a gathered load a
                    # pair (see docs/performance.md); V_b = m_b/ρ_b then comes from the
                    # 1/ρ_b the stress loads anyway (the same product particle_factors forms)
                    m_b = M0 if UNIFORM else m[b]
                    if DRHO:
                        udotx = (ua0 - u[b, 0]) * d0 + (ua1 - u[b, 1]) * d1
                        if THREE:
                            udotx += (ua2 - u[b, 2]) * d2
                        dr += density_pair(m_b, 1.0 if KONE else rho_km1[b], udotx, fr)
                        if DELTA:
                            dd += density_diffusion_term(
                                wall, rho_a, rho[b], V[b], fr, d0, d1, d2, delta_g, DGRAD,
                                ga0, ga1, ga2, rho_grad, b, THREE)
                    if GRADC:
                        vf = (M0 * inv_rho[b] if UNIFORM and STRESS else V[b]) * fr
                        gc0 += vf * d0
                        gc1 += vf * d1
                        if THREE:
                            gc2 += vf * d2
                    if FORCE:
                        coef = 0.0
                        if WALLS_IN_PRESSURE or not wall:
                            if KONE:
                                coef += pressure_pair(p_rho_k1_a, 1.0, p_rho_k1[b], 1.0, m_b, fr)
                            else:
                                coef += pressure_pair(p_rho_k1_a, rho_km1_a, p_rho_k1[b],
                                                      rho_km1[b], m_b, fr)
                        if VISC:
                            if MIRROR and wall:
                                dn = d0 * wall_n[b, 0] + d1 * wall_n[b, 1]
                                if THREE:
                                    dn += d2 * wall_n[b, 2]
                                beta = mirror_factor(dn - wall_d[b], wall_d[b], d_min)
                                w0 = beta * (va0 - u[b, 0])
                                w1 = beta * (va1 - u[b, 1])
                                w2 = beta * (va2 - u[b, 2]) if THREE else 0.0
                            else:
                                w0 = va0 - u_visc[b, 0]
                                w1 = va1 - u_visc[b, 1]
                                w2 = va2 - u_visc[b, 2] if THREE else 0.0
                            if MORRIS:
                                cm = visc_scale * viscous_morris_pair(nu, m_b, rho_a, rho[b], fr)
                                ax0 += cm * w0
                                ax1 += cm * w1
                                if THREE:
                                    ax2 += cm * w2
                            else:
                                uvx = w0 * d0 + w1 * d1
                                if THREE:
                                    uvx += w2 * d2
                                coef += visc_scale * viscous_pair(nu, m_b, rho_a, rho[b], uvx,
                                                                  r2s, fr, DIM)
                        if LJ and wall:
                            coef += wall_pair(r2s, r0, D)
                        ax0 += coef * d0
                        ax1 += coef * d1
                        if THREE:
                            ax2 += coef * d2
                        if STRESS:
                            mf = m_b * fr
                            t0 += mf * d0
                            t1 += mf * d1
                            if THREE:
                                t2 += mf * d2
                            s_b = u_shift[b, 0] * d0 + u_shift[b, 1] * d1
                            if THREE:
                                s_b += u_shift[b, 2] * d2
                            c_b = transport_stress_pair(m_b, inv_rho[b], s_b, fr)
                            ax0 += c_b * u[b, 0]
                            ax1 += c_b * u[b, 1]
                            if THREE:
                                ax2 += c_b * u[b, 2]
                if STRESS:   # the a-part of the stress: u_a (δu_a·T_a) / ρ_a
                    c_a = sa0 * t0 + sa1 * t1
                    if THREE:
                        c_a += sa2 * t2
                    c_a *= inv_rho[a]
                    ax0 += c_a * ua0
                    ax1 += c_a * ua1
                    if THREE:
                        ax2 += c_a * ua2
                if FORCE:
                    acc[a, 0] = ax0
                    acc[a, 1] = ax1
                    if THREE:
                        acc[a, 2] = ax2
                if DRHO:
                    drho[a] = (dr if KONE else dr * rho_a ** (1.0 - k)) + delta_dc * dd
                if GRADC:
                    grad_c[a, 0] = gc0
                    grad_c[a, 1] = gc1
                    if THREE:
                        grad_c[a, 2] = gc2

    return sweep_variant


def sweep(particles: SweepParticles, pairs, params: PairParams, *, kernel,
          walls_in_pressure: bool, morris: bool = False,
          mirror: MirrorGeometry | None = None, u_shift: np.ndarray | None = None,
          acc: np.ndarray | None = None, drho: np.ndarray | None = None,
          grad_c: np.ndarray | None = None) -> None:
    """The fused gather over the neighbours of every fluid particle a < n_fluid: a ``prange``
    over ranges of fluid rows of about equal work (``pairs``, from :func:`gather_pairs`), no
    atomics, each row written once. What is given selects a compiled variant
    (:class:`SweepSpec`) in which absent terms cost nothing. ``pairs`` a
    :class:`~sphsim.paironce_list.PairOnceList` instead of :class:`Pairs`: the same sums
    with each fluid–fluid pair evaluated once (:mod:`sphsim.paironce`), equal at round-off.

    Outputs, each computed only if given:

    acc (n_fluid, d): Σ_b (pressure + dissipative + wall repulsion) per unit mass;
    drho (n_fluid,): dρ_a/dt by D~^k, plus δ-SPH diffusion if ``params.delta_dc`` > 0
        (:func:`density_diffusion_pair`);
    grad_c (n_fluid, d): G{1}_a = Σ_b V_b w'_ab e_ab, the gradient of the particle
        concentration, used by particle shifting (:mod:`sphsim.shifting`).

    Options:

    kernel: a :class:`~sphsim.kernels.Kernel` (its table is compiled into the variant).
    walls_in_pressure: wall particles enter the pressure force.
    morris: the dissipative force of :func:`viscous_morris_pair` instead of the central
        :func:`viscous_pair`.
    mirror: if given, a wall particle b enters the dissipative force with the mirror
        velocity of :func:`mirror_factor` (u_ab = β_ab (u_a − u_wall,b)) instead of its
        ``u_visc``.
    u_shift: (N, d) transport (shifting) velocity δu = ũ − u (zero on walls); if given, the
        force includes the transport-velocity stress (:func:`transport_stress_pair`). The
        density rate is that of ``particles.u``: pass ũ there when particles move with it.
    """
    x, m, n_fluid = particles.x, particles.m, particles.n_fluid
    d = x.shape[1]
    L = params.L
    spec = SweepSpec(
        dim=d, periodic=tuple(bool(v > 0.0) for v in L[:d]), walls=x.shape[0] > n_fluid,
        force=acc is not None, drho=drho is not None, grad_c=grad_c is not None,
        viscous=params.nu > 0.0, morris=bool(morris), lj=params.D > 0.0,
        walls_in_pressure=bool(walls_in_pressure), mirror=mirror is not None,
        stress=u_shift is not None, k_one=params.k == 1.0, delta=params.delta_dc > 0.0,
        uniform_mass=_all_equal(m), kernel=kernel.name,
        delta_grad=params.rho_grad is not None)
    none2 = np.empty((0, d))
    if mirror is None:
        mirror = MirrorGeometry(normal=none2, depth=np.empty(0), d_min=0.0)
    out = SweepOut(acc=none2 if acc is None else acc,
                   drho=np.empty(0) if drho is None else drho,
                   grad_c=none2 if grad_c is None else grad_c)
    p = params
    u_shift = none2 if u_shift is None else u_shift
    rho_grad = none2 if p.rho_grad is None else p.rho_grad
    if hasattr(pairs, "split"):   # a PairOnceList (sphsim.paironce): each pair evaluated once
        from .paironce import pair_once_sweep
        pair_once_sweep(spec, kernel, particles, pairs, p, mirror, u_shift, rho_grad, out)
        return
    compiled_sweep(spec, kernel)(
        *particles, *pairs, p.L, p.h, p.nu, p.visc_scale, p.k, p.D, p.r0, *mirror,
        p.delta_dc, p.delta_g, rho_grad, u_shift, *out)
