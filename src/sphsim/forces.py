"""§5 and §2: the pair terms of the weakly compressible scheme, and the one fused sweep.

Pair terms are small scalar functions of one pair (a, b), each returning the coefficient c
of the pair's contribution ``c * x_ab`` (x_ab = x_a − x_b), with ``fr`` = w'_ab / r_ab:

- :func:`pressure_pair` — the G^k pressure force (equations.md §5)
      F^int_(b→a) / m_a = −m_b (ρ_b^2k p_a + ρ_a^2k p_b) / (ρ_a ρ_b)^(k+1) w'_ab e_ab
                        = −m_b (P_a R_b + P_b R_a) fr x_ab,   P = p/ρ^(k+1),  R = ρ^(k−1);
- :func:`viscous_pair` — the 2(d+2) dissipative force (equations.md §5)
      F^diss_(b→a) / m_a = 2(d+2) μ̄_ab V_a V_b / m_a (u_ab·x_ab)/r_ab² fr x_ab,
      μ̄_ab = 2 μ_a μ_b / (μ_a + μ_b) (harmonic mean of the dynamic viscosities μ = ρν;
      with one ν, 2(d+2) μ̄_ab V_a V_b / m_a = 4(d+2) ν m_b / (ρ_a + ρ_b));
- :func:`wall_pair` — the Lennard-Jones repulsion of a wall particle (equations.md §2)
      F_ab / m_a = D [(r0/r)^n1 − (r0/r)^n2] x_ab / r²,  r < r0,  n1 = 12, n2 = 4;
- :func:`density_pair` — the density rate by D~^k (equations.md §5)
      dρ_a/dt = ρ_a^(1−k) Σ_b m_b ρ_b^(k−1) (u_ab·x_ab) fr;
- :func:`density_diffusion_pair` — δ-SPH density diffusion added to that rate, over fluid
  neighbours (Molteni & Colagrossi 2009; with the hydrostatic part removed, Fourtakas et al.
  2019)
      D_a = 2 δ h c0 Σ_b V_b [(ρ_a − ρ_b) − ρ0 g·x_ab / c0²] fr.

All these force terms are antisymmetric in (a, b) and along x_ab, so linear and angular
momentum are conserved to round-off between fluid particles. Options beside them, each
antisymmetric (linear momentum kept) but not central (angular momentum not exactly kept):

- :func:`viscous_morris_pair` — Morris et al.'s (1997) dissipative force, along u_ab;
- :func:`transport_stress_pair` — the stress of particle shifting as a transport velocity
  (Adami, Hu & Adams 2013), with :mod:`sphsim.shifting`;
- :func:`mirror_factor` — the no-slip mirror velocity of wall particles (Morris et al.
  1997), for the ``adami_mirror`` wall model.

:func:`sweep` is the one neighbour traversal of the solver: a ``prange`` over fluid particles
gathering over their neighbours (fluid and wall), no atomics. It is called twice per step
by the integrator: for the accelerations at the half-step positions, and for the density rate
at the end-of-step positions (equations.md §3 — the density is advanced in the drifts, so
the two are evaluated at different positions). :func:`wall_state_sweep` is the gather over
wall particles of the Adami, Hu & Adams (2012) wall model (extrapolated wall pressure and
ghost velocity); it runs only when that model is chosen.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from .eos import tait_density, tait_pressure
from .kernels import eval_f, eval_fr_select
from .neighbors import min_image
from .threads import streaming_parallel

__all__ = ["pressure_pair", "viscous_pair", "viscous_morris_pair", "mirror_factor",
           "wall_pair", "density_pair", "density_diffusion_pair", "transport_stress_pair",
           "sweep", "SweepSpec", "SweepParticles", "Pairs", "PairParams",
           "MirrorGeometry", "SweepOut", "compiled_sweep", "wall_state_sweep", "particle_factors",
           "viscous_lattice_factor"]


@njit(cache=True, inline="always")
def pressure_pair(P_a, R_a, P_b, R_b, m_b, fr):
    """G^k pressure force per unit mass of a, coefficient of x_ab (§5)."""
    return -m_b * (P_a * R_b + P_b * R_a) * fr


@njit(cache=True, inline="always")
def viscous_pair(nu, m_b, rho_a, rho_b, udotx, r2, fr, dim):
    """2(d+2) dissipative force per unit mass of a, coefficient of x_ab (§5):

        2(d+2) μ̄_ab V_a V_b / m_a (u_ab·x_ab) / r² fr,   μ̄_ab = 2 μ_a μ_b / (μ_a + μ_b),

    the harmonic mean of the dynamic viscosities μ = ρν. With one kinematic viscosity ν
    (one fluid, as every model here) and V = m/ρ this is exactly

        4(d+2) ν m_b / (ρ_a + ρ_b) (u_ab·x_ab) / r² fr,

    the form computed: one division and two loads fewer per pair than the general one
    (measured 5–10 % faster force sweep). A multi-fluid model would pass μ_a, μ_b and the
    volumes instead; the pair stays antisymmetric and central either way."""
    return 4.0 * (dim + 2) * nu * m_b * udotx * fr / ((rho_a + rho_b) * r2)


@njit(cache=True, inline="always")
def viscous_morris_pair(nu, m_b, rho_a, rho_b, fr):
    """Morris, Fox & Zhu (1997) dissipative force per unit mass of a, coefficient of u_ab:

        F^diss_(b→a) / m_a = 2 μ̄_ab V_a V_b / m_a (x_ab·∇_a w_ab) / r_ab² u_ab
                           = 2 μ̄_ab V_a V_b / m_a fr u_ab  =  4 ν m_b / (ρ_a + ρ_b) fr u_ab

    (one ν, V = m/ρ, as :func:`viscous_pair`), whose continuum limit is μ ∇²u. Antisymmetric
    (linear momentum is conserved) but along u_ab, not x_ab (angular momentum is not,
    exactly). Its discrete response to a shear is within 0.3 % of the continuum at
    h = 1.5 dx on a lattice and on sliding rows alike (the central 2(d+2) form of §5: 11 %
    and 8 % low, :func:`viscous_lattice_factor`)."""
    return 4.0 * nu * m_b * fr / (rho_a + rho_b)


@njit(cache=True, inline="always")
def mirror_factor(d_a, d_b, d_min):
    """β_ab = 1 + d_b / max(d_a, d_min): the no-slip mirror of Morris, Fox & Zhu (1997)
    (after Takeda et al. 1994). Wall particle b, at depth d_b below the wall surface, carries
    for fluid particle a, at distance d_a from that surface, the velocity
    u_b = u_w − (d_b/d_a)(u_a − u_w) that continues the fluid's velocity linearly through
    the wall, so that u_a − u_b = β_ab (u_a − u_w): exact for a linear profile (a Couette
    flow or a wall shear layer) at every wall layer. d_min bounds β for a fluid particle that
    comes very close to the wall (Morris et al. cap β at 1.5 instead, which under-extrapolates
    the deeper layers)."""
    return 1.0 + d_b / max(d_a, d_min)


@njit(cache=True, inline="always")
def wall_pair(r2, r0, D):
    """Lennard-Jones wall repulsion per unit mass, coefficient of x_ab (§2); 0 beyond r0."""
    if r2 >= r0 * r0:
        return 0.0
    s2 = r0 * r0 / r2
    s4 = s2 * s2
    s12 = s4 * s4 * s4
    return D * (s12 - s4) / r2


@njit(cache=True, inline="always")
def density_pair(m_b, R_b, udotx, fr):
    """Density-rate contribution m_b ρ_b^(k−1) (u_ab·x_ab) fr; times ρ_a^(1−k) after the sum."""
    return m_b * R_b * udotx * fr


@njit(cache=True, inline="always")
def density_diffusion_pair(rho_a, rho_b, V_b, gx, fr):
    """δ-SPH diffusion V_b [(ρ_a − ρ_b) − gx] fr; times 2 δ h c0 after the sum.

    This is Brookshaw's Laplacian 2 Σ_b V_b (ρ_a − ρ_b) fr ≈ ∇²ρ_a (fr < 0), so the term adds
    δ h c0 ∇²ρ to the density rate (Molteni & Colagrossi 2009) and damps the density noise
    of weakly compressible flow at the kernel scale. ``gx`` = ρ0 g·x_ab / c0² removes the
    hydrostatic density difference ρ_a^H − ρ_b^H (Fourtakas et al. 2019, linearised in
    g·x_ab / c0² — below 1e-2 in every case here — which keeps it antisymmetric), so a fluid
    at rest under gravity is not diffused out of equilibrium; gx = 0 is the original form.
    The pair weight V_a V_b (ρ_a − ρ_b − gx) fr is antisymmetric in (a, b): Σ_a V_a D_a = 0.
    It is not a force, so momentum conservation is untouched; it is dissipative by design,
    so the exact energy balance of the adjoint pair D~^k / G^k (equations.md §4–5) no longer
    holds while it is on (and the inviscid step is no longer time-reversible)."""
    return V_b * (rho_a - rho_b - gx) * fr


@njit(cache=True, inline="always")
def transport_stress_pair(m_b, inv_rho_b, s_b, fr):
    """The transport-velocity stress term (Adami, Hu & Adams 2013, their eq. 8, in the
    symmetric form of §5):

        (1/ρ_a) ∇·A_a ≈ Σ_b m_b (A_a/ρ_a² + A_b/ρ_b²)·∇_a w_ab,   A = ρ u ⊗ δu,
        (A_b/ρ_b²)·∇_a w_ab = u_b (δu_b·x_ab) fr / ρ_b,

    with δu = ũ − u the transport (shifting) velocity. Returns c_b, the coefficient of u_b,
    with s_b = δu_b·x_ab. The a-part, Σ_b m_b u_a (δu_a·x_ab) fr / ρ_a, is
    u_a (δu_a·T_a) / ρ_a with T_a = Σ_b m_b fr x_ab: the sweep sums T_a and adds it after
    the neighbour loop (the same sum, a third of the work per pair). Antisymmetric in (a, b),
    so linear momentum is conserved; not central (angular momentum is not)."""
    return m_b * s_b * fr * inv_rho_b


def _make_particle_factors(par):
    PAR = bool(par)

    @njit(cache=True, parallel=PAR)
    def factors(rho, m, p, k, P, R, V, Ri):
        PAR  # (a closure cell: keys the two variants apart in Numba's cache)
        for a in prange(rho.shape[0]):
            ri = 1.0 / rho[a]
            Ri[a] = ri
            V[a] = m[a] * ri
            if k == 1.0:
                P[a] = p[a] * ri * ri
                R[a] = 1.0
            else:
                rk = rho[a] ** (k - 1.0)
                R[a] = rk
                P[a] = p[a] * ri * ri / rk

    return factors


_PARTICLE_FACTORS = (_make_particle_factors(False), _make_particle_factors(True))


def particle_factors(rho, m, p, k, P, R, V, Ri):
    """Per-particle factors computed once, not per pair: P = p/ρ^(k+1), R = ρ^(k−1),
    V = m/ρ, Ri = 1/ρ (a streaming loop, parallel only for many particles:
    :func:`sphsim.threads.streaming_parallel`)."""
    _PARTICLE_FACTORS[streaming_parallel(rho.shape[0])](rho, m, p, k, P, R, V, Ri)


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
    branch-free count of the differences, which vectorises — 2.3 µs for the nx = 100
    cavity's 14,236 masses against 13.8 µs for an early-exit loop (every mass is checked
    either way when they are all equal, the case that matters)."""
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


class SweepParticles(NamedTuple):
    """The per-particle arrays a sweep reads: fluid rows a < n_fluid first, then walls."""

    x: np.ndarray          # (N, d) positions
    u: np.ndarray          # (N, d) velocity of the density rate and the stress (ũ if moved by it)
    u_visc: np.ndarray     # (N, d) velocity of the dissipative force (walls: wall or ghost)
    m: np.ndarray          # (N,) masses
    rho: np.ndarray        # (N,) densities
    P: np.ndarray          # (N,) the factors of :func:`particle_factors`
    R: np.ndarray
    V: np.ndarray
    Ri: np.ndarray
    n_fluid: int


class Pairs(NamedTuple):
    """A neighbour list in CSR form: a's neighbours are indices[offsets[a]:offsets[a + 1]]."""

    offsets: np.ndarray    # (N + 1,) int64
    indices: np.ndarray    # (pairs,) int64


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
    WIP = spec.walls_in_pressure
    MIRROR = spec.mirror and spec.walls
    STRESS = spec.stress and spec.force
    KONE = spec.k_one
    DELTA = spec.delta and spec.drho
    UNIFORM = spec.uniform_mass

    # fastmath: reassociation only. It lets LLVM vectorise the neighbour loop's sums
    # (measured 16 % faster density sweep, 4 % force sweep, 10^4-particle Taylor–Green);
    # results change at round-off and stay deterministic. Not nnan/ninf (NaN and Inf must
    # reach the health check), and not contract/arcp/nsz with it: with those, the code
    # compiled in a process and the same code loaded from Numba's cache in the next gave
    # different last bits (3e-21), which broke bit-for-bit resume on a cold cache.
    @njit(cache=True, parallel=True, fastmath={"reassoc"})
    def sweep_variant(pa, nl, prm, mirror, du, out):
        x, u, u_visc, m, rho = pa.x, pa.u, pa.u_visc, pa.m, pa.rho
        P, R, V, Ri, n_fluid = pa.P, pa.R, pa.V, pa.Ri, pa.n_fluid
        offsets, indices = nl.offsets, nl.indices
        L, h, nu, visc_scale, k = prm.L, prm.h, prm.nu, prm.visc_scale, prm.k
        D, r0, delta_dc, delta_g = prm.D, prm.r0, prm.delta_dc, prm.delta_g
        wall_n, wall_d, d_min = mirror.normal, mirror.depth, mirror.d_min
        acc, drho, grad_c = out.acc, out.drho, out.grad_c
        hinv = 1.0 / h
        frnorm = hinv ** (DIM + 2)
        M0 = m[0] if UNIFORM else 0.0
        L0 = L[0]
        L1 = L[1]
        L2 = L[2] if THREE else 0.0
        for a in prange(n_fluid):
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
            P_a = P[a]
            R_a = R[a]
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
                sa0 = du[a, 0]
                sa1 = du[a, 1]
                sa2 = du[a, 2] if THREE else 0.0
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
                # No branch on the support (measured 8 % faster force and density sweeps,
                # 10^5-particle Taylor–Green): beyond it fr = 0 and every term below is 0
                # (wall_pair is 0 beyond r0 < the support); r2s keeps the self pair
                # (r2 = 0, every term 0) out of 0/0.
                r2s = r2 if r2 > 0.0 else 1.0
                # w'_ab / r_ab, the kernel's table a constant of the variant
                fr = eval_fr_select(np.sqrt(r2) * hinv, BREAKS, FRCOEFS) * frnorm
                wall = WALLS and b >= n_fluid
                # one mass for all (most cases): a constant instead of a gathered load a
                # pair (measured 10 % of a density sweep); V_b = m_b/ρ_b then comes from the
                # 1/ρ_b the stress loads anyway (the same product particle_factors forms)
                m_b = M0 if UNIFORM else m[b]
                if DRHO:
                    udotx = (ua0 - u[b, 0]) * d0 + (ua1 - u[b, 1]) * d1
                    if THREE:
                        udotx += (ua2 - u[b, 2]) * d2
                    dr += density_pair(m_b, 1.0 if KONE else R[b], udotx, fr)
                    if DELTA and not wall:
                        gx = delta_g[0] * d0 + delta_g[1] * d1
                        if THREE:
                            gx += delta_g[2] * d2
                        dd += density_diffusion_pair(rho_a, rho[b], V[b], gx, fr)
                if GRADC:
                    vf = (M0 * Ri[b] if UNIFORM and STRESS else V[b]) * fr
                    gc0 += vf * d0
                    gc1 += vf * d1
                    if THREE:
                        gc2 += vf * d2
                if FORCE:
                    coef = 0.0
                    if WIP or not wall:
                        if KONE:
                            coef += pressure_pair(P_a, 1.0, P[b], 1.0, m_b, fr)
                        else:
                            coef += pressure_pair(P_a, R_a, P[b], R[b], m_b, fr)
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
                        s_b = du[b, 0] * d0 + du[b, 1] * d1
                        if THREE:
                            s_b += du[b, 2] * d2
                        c_b = transport_stress_pair(m_b, Ri[b], s_b, fr)
                        ax0 += c_b * u[b, 0]
                        ax1 += c_b * u[b, 1]
                        if THREE:
                            ax2 += c_b * u[b, 2]
            if STRESS:   # the a-part of the stress: u_a (δu_a·T_a) / ρ_a
                c_a = sa0 * t0 + sa1 * t1
                if THREE:
                    c_a += sa2 * t2
                c_a *= Ri[a]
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


def sweep(particles: SweepParticles, pairs: Pairs, params: PairParams, *, kernel,
          walls_in_pressure: bool, morris: bool = False,
          mirror: MirrorGeometry | None = None, shift: np.ndarray | None = None,
          acc: np.ndarray | None = None, drho: np.ndarray | None = None,
          grad_c: np.ndarray | None = None) -> None:
    """The fused gather over the neighbours of every fluid particle a < n_fluid: a ``prange``
    over fluid particles, no atomics, written once. What is given selects a compiled variant
    (:class:`SweepSpec`) in which absent terms cost nothing.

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
    shift: (N, d) transport (shifting) velocity δu = ũ − u (zero on walls); if given, the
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
        stress=shift is not None, k_one=params.k == 1.0, delta=params.delta_dc > 0.0,
        uniform_mass=_all_equal(m), kernel=kernel.name)
    none2 = np.empty((0, d))
    if mirror is None:
        mirror = MirrorGeometry(normal=none2, depth=np.empty(0), d_min=0.0)
    out = SweepOut(acc=none2 if acc is None else acc,
                   drho=np.empty(0) if drho is None else drho,
                   grad_c=none2 if grad_c is None else grad_c)
    compiled_sweep(spec, kernel)(particles, pairs, params, mirror,
                                 none2 if shift is None else shift, out)


@njit(cache=True, parallel=True)
def wall_state_sweep(x, u, rho, p, n_fluid, offsets, indices, L, breaks, coefs, h, g,
                     rho0, c0, xi, C, u_visc, p_out, rho_out):
    """Adami, Hu & Adams (2012) wall state, for every wall particle w ≥ n_fluid:

        p_w = [Σ_f p_f w_wf + g·Σ_f ρ_f x_wf w_wf] / Σ_f w_wf       (their eq. 27, fixed wall)
        ρ_w = Tait⁻¹(p_w),   ũ_w = Σ_f u_f w_wf / Σ_f w_wf,   u_visc_w = 2 u_w − ũ_w

    over fluid neighbours f. g is the body acceleration (d,). A wall particle with no fluid
    neighbour keeps p(ρ0), ρ0 and its own velocity (it has no effect on the fluid anyway).
    """
    n = x.shape[0]
    d = x.shape[1]
    three = d == 3
    hinv = 1.0 / h
    rmax2 = (breaks[breaks.shape[0] - 1] * h) ** 2
    g2 = g[2] if three else 0.0
    L2 = L[2] if three else 0.0
    for w in prange(n_fluid, n):
        # components as scalars: a per-particle temporary array would cost a heap allocation
        sw = 0.0
        sp = 0.0
        su0 = 0.0
        su1 = 0.0
        su2 = 0.0
        xw0 = x[w, 0]
        xw1 = x[w, 1]
        xw2 = x[w, 2] if three else 0.0
        for j in range(offsets[w], offsets[w + 1]):
            f = indices[j]
            if f >= n_fluid:
                continue
            d0 = min_image(xw0 - x[f, 0], L[0])
            d1 = min_image(xw1 - x[f, 1], L[1])
            d2 = min_image(xw2 - x[f, 2], L2) if three else 0.0
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 >= rmax2:
                continue
            gx = g[0] * d0 + g[1] * d1 + g2 * d2
            wk = eval_f(np.sqrt(r2) * hinv, breaks, coefs)
            sw += wk
            sp += (p[f] + rho[f] * gx) * wk
            su0 += u[f, 0] * wk
            su1 += u[f, 1] * wk
            if three:
                su2 += u[f, 2] * wk
        if sw > 0.0:
            p_out[w] = sp / sw
            rho_out[w] = tait_density(p_out[w], rho0, rho0 * c0 * c0, xi, C)
            u_visc[w, 0] = 2.0 * u[w, 0] - su0 / sw
            u_visc[w, 1] = 2.0 * u[w, 1] - su1 / sw
            if three:
                u_visc[w, 2] = 2.0 * u[w, 2] - su2 / sw
        else:
            p_out[w] = tait_pressure(rho0, rho0, rho0 * c0 * c0, xi, C)
            rho_out[w] = rho0
            for c in range(d):
                u_visc[w, c] = u[w, c]


def viscous_lattice_factor(kernel, h: float, dx: float, arrangement: str = "lattice",
                           form: str = "central") -> float:
    """λ: the discrete 2(d+2) sum's response to a unit viscous term, relative to the continuum.

    ``form="morris"``: the same for the Morris form (:func:`viscous_morris_pair`),
    λ = −Σ_b V_b y_b² w'(r_b)/r_b on the lattice (isotropic: the second moments of a square
    lattice are), or the row integral of the same: 0.974, 0.997, 0.999 at h = 1.3, 1.5, 2 dx
    on the lattice and on rows alike.

    The dissipative sum (§5) tends to μ(∇²u + 2∇(∇·u)) only as h/dx → ∞; at finite h/dx its
    fourth moment is under-resolved (equations.md §5). Arrangements:

    ``"lattice"`` — a shear u = (y²/2, 0) on the square/cubic lattice of spacing dx:
        λ = −(d+2) Σ_b V_b x_b² y_b² w'(r_b)/r_b³ (0.81 at h = 1.3 dx, 0.886 at 1.5 dx,
        0.96 at 2 dx; Wendland C2, 2D);
    ``"rows"`` — the same shear on rows parallel to the flow that slide past each other
        (a developed channel flow): the sum along each row becomes an integral,
        λ = −(d+2) Σ_rows dx^(d−1) ∫ x² y² w'(r)/r³ dx (0.919 at 1.5 dx);
    ``"isotropic"`` — the isotropic part of the lattice's fourth-moment tensor,
        (3 λ_xxxx + λ_xxyy)/4 (0.997 at 1.5 dx), the response averaged over flow directions.

    Dividing the force by λ (a global constant: the force stays antisymmetric and central,
    so conservation is untouched) makes the viscous term exact for that arrangement.
    """
    d = kernel.dim
    V = dx ** d
    n = int(np.ceil(kernel.support * h / dx)) + 1
    g = np.arange(-n, n + 1, dtype=float) * dx
    X = np.stack(np.meshgrid(*([g] * d), indexing="ij"), -1).reshape(-1, d)
    r = np.linalg.norm(X, axis=1)
    s = r > 0
    X, r = X[s], r[s]
    if form == "morris":
        if arrangement in ("lattice", "isotropic"):
            return float(-np.sum(V * X[:, 1] ** 2 * kernel.dwdr(r, h) / r))
        if arrangement != "rows":
            raise ValueError(f"unknown arrangement {arrangement!r}")
        return -_row_sum(kernel, h, dx, g, lambda xs, y, rr: y ** 2 * kernel.dwdr(rr, h) / rr)
    if form != "central":
        raise ValueError(f"unknown viscous form {form!r}")
    dw = kernel.dwdr(r, h) / r ** 3
    l22 = float(-(d + 2) * np.sum(V * X[:, 0] ** 2 * X[:, 1] ** 2 * dw))
    if arrangement == "lattice":
        return l22
    if arrangement == "isotropic":
        l4 = float(-(d + 2) / 3 * np.sum(V * X[:, 0] ** 4 * dw))
        return 0.25 * (3 * l4 + l22)
    if arrangement == "rows":
        return -(d + 2) * _row_sum(kernel, h, dx, g, lambda xs, y, rr:
                                   xs ** 2 * y ** 2 * kernel.dwdr(rr, h) / rr ** 3)
    raise ValueError(f"unknown arrangement {arrangement!r}")


def _row_sum(kernel, h, dx, g, f):
    """Σ over rows y = j dx (and, in 3D, z = l dx) of dx^(d−1) ∫ f(x, y, r) dx along the
    row (trapezoidal, 4001 points across the support): a lattice sum whose rows slide."""
    d = kernel.dim
    xs = np.linspace(-kernel.support * h, kernel.support * h, 4001)
    wq = np.full(xs.size, xs[1] - xs[0])
    wq[0] = wq[-1] = 0.5 * (xs[1] - xs[0])
    Y = np.stack(np.meshgrid(*([g] * (d - 1)), indexing="ij"), -1).reshape(-1, d - 1)
    tot = 0.0
    for yz in Y:
        rr = np.sqrt(xs ** 2 + np.sum(yz ** 2))
        ok = rr > 0
        tot += np.sum(wq[ok] * f(xs[ok], yz[0], rr[ok])) * dx ** (d - 1)
    return float(tot)
