"""§5 and §2: the pair terms of the weakly compressible scheme, and the viscous lattice factor.

Pair terms are small scalar functions of one pair (a, b), each returning the coefficient c
of the pair's contribution ``c * x_ab`` (x_ab = x_a − x_b), with ``fr`` = w'_ab / r_ab:

- :func:`pressure_pair` — the G^k pressure force (§5)
      F^int_(b→a) / m_a = −m_b (ρ_b^2k p_a + ρ_a^2k p_b) / (ρ_a ρ_b)^(k+1) w'_ab e_ab
                        = −m_b (p_a/ρ_a^(k+1) ρ_b^(k−1) + p_b/ρ_b^(k+1) ρ_a^(k−1)) fr x_ab
      (the per-particle factors ``p_rho_k1`` = p/ρ^(k+1) and ``rho_km1`` = ρ^(k−1));
- :func:`viscous_pair` — the 2(d+2) dissipative force (§5)
      F^diss_(b→a) / m_a = 2(d+2) μ̄_ab V_a V_b / m_a (u_ab·x_ab)/r_ab² fr x_ab,
      μ̄_ab = 2 μ_a μ_b / (μ_a + μ_b) (harmonic mean of the dynamic viscosities μ = ρν;
      with one ν, 2(d+2) μ̄_ab V_a V_b / m_a = 4(d+2) ν m_b / (ρ_a + ρ_b));
- :func:`wall_pair` — the Lennard-Jones repulsion of a wall particle (§2)
      F_ab / m_a = D [(r0/r)^n1 − (r0/r)^n2] x_ab / r²,  r < r0,  n1 = 12, n2 = 4;
- :func:`density_pair` — the density rate by D~^k (§5)
      dρ_a/dt = ρ_a^(1−k) Σ_b m_b ρ_b^(k−1) (u_ab·x_ab) fr;
- :func:`density_diffusion_pair` — δ-SPH density diffusion added to that rate, over fluid
  neighbours (Molteni & Colagrossi 2009; with the hydrostatic part removed, Fourtakas et al.
  2019; with the linear part of any density field removed, Antuono et al. 2010)
      D_a = 2 δ h c0 Σ_b V_b [(ρ_a − ρ_b) − g_ab·x_ab] fr,
  g_ab from :func:`density_diffusion_gradient`.

All these force terms are antisymmetric in (a, b) and along x_ab, so linear and angular
momentum are conserved to round-off between fluid particles. Options beside them, each
antisymmetric (linear momentum kept) but not central (angular momentum not exactly kept):

- :func:`viscous_morris_pair` — Morris et al.'s (1997) dissipative force, along u_ab;
- :func:`transport_stress_pair` — the stress of particle shifting as a transport velocity
  (Adami, Hu & Adams 2013), with :mod:`sphsim.shifting`;
- :func:`mirror_factor` — the no-slip mirror velocity of wall particles (Morris et al.
  1997), for the ``adami_mirror`` wall model.

The sweeps (:func:`sphsim.forces.sweep`) call these functions, inlined into their pair
loops; :func:`viscous_lattice_factor` is the discrete response of the dissipative sum
on regular particle arrangements, the correction the model may divide that force by.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["density_diffusion_term", "pressure_pair", "viscous_pair", "viscous_morris_pair", "mirror_factor",
           "wall_pair", "density_pair", "density_diffusion_pair",
           "density_diffusion_gradient", "transport_stress_pair", "viscous_lattice_factor"]


@njit(cache=True, inline="always")
def pressure_pair(p_rho_k1_a, rho_km1_a, p_rho_k1_b, rho_km1_b, m_b, fr):
    """G^k pressure force per unit mass of a, coefficient of x_ab (§5)."""
    return -m_b * (p_rho_k1_a * rho_km1_b + p_rho_k1_b * rho_km1_a) * fr


@njit(cache=True, inline="always")
def viscous_pair(nu, m_b, rho_a, rho_b, udotx, r2, fr, dim):
    """2(d+2) dissipative force per unit mass of a, coefficient of x_ab (§5):

        2(d+2) μ̄_ab V_a V_b / m_a (u_ab·x_ab) / r² fr,   μ̄_ab = 2 μ_a μ_b / (μ_a + μ_b),

    the harmonic mean of the dynamic viscosities μ = ρν. With one kinematic viscosity ν
    (one fluid, as every model here) and V = m/ρ this is exactly

        4(d+2) ν m_b / (ρ_a + ρ_b) (u_ab·x_ab) / r² fr,

    the form computed: one division and two loads fewer per pair than the general one
    (see docs/performance.md). A multi-fluid model would pass μ_a, μ_b and the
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
def density_pair(m_b, rho_km1_b, udotx, fr):
    """Density-rate contribution m_b ρ_b^(k−1) (u_ab·x_ab) fr; times ρ_a^(1−k) after the sum."""
    return m_b * rho_km1_b * udotx * fr


@njit(cache=True, inline="always")
def density_diffusion_pair(rho_a, rho_b, V_b, gx, fr):
    """δ-SPH diffusion V_b [(ρ_a − ρ_b) − gx] fr; times 2 δ h c0 after the sum.

    This is Brookshaw's Laplacian 2 Σ_b V_b (ρ_a − ρ_b) fr ≈ ∇²ρ_a (fr < 0), so the term adds
    δ h c0 ∇²ρ to the density rate (Molteni & Colagrossi 2009) and damps the density noise
    of weakly compressible flow at the kernel scale. ``gx`` (:func:`density_diffusion_gradient`)
    removes the part of ρ_a − ρ_b that is not noise: ρ0 g·x_ab / c0², the hydrostatic
    difference ρ_a^H − ρ_b^H (Fourtakas et al. 2019, linearised in g·x_ab / c0² — below 1e-2
    in every case here — which keeps it antisymmetric), so a fluid at rest under gravity is
    not diffused out of equilibrium; or ½(⟨∇ρ⟩_a + ⟨∇ρ⟩_b)·x_ab (Antuono et al. 2010), so
    no quadratic density field is; gx = 0 is the original form.
    The pair weight V_a V_b (ρ_a − ρ_b − gx) fr is antisymmetric in (a, b): Σ_a V_a D_a = 0.
    It is not a force, so momentum conservation is untouched; it is dissipative by design,
    so the exact energy balance of the adjoint pair D~^k / G^k (§4–5) no longer
    holds while it is on (and the inviscid step is no longer time-reversible)."""
    return V_b * (rho_a - rho_b - gx) * fr


@njit(cache=True, inline="always")
def density_diffusion_gradient(ga0, ga1, ga2, gb0, gb1, gb2, d0, d1, d2, three):
    """½(⟨∇ρ⟩_a + ⟨∇ρ⟩_b)·x_ab, the ``gx`` of :func:`density_diffusion_pair` in Antuono
    et al.'s (2010) form: (ga0, ga1, ga2) and (gb0, gb1, gb2) the renormalised density
    gradients of a and b (:func:`sphsim.renormalised.fluid_gradient`), (d0, d1, d2) = x_ab,
    the third components read only if ``three``. Exact for ρ_a − ρ_b on a quadratic field
    whose gradients are exact, so the diffusion acts only on what a quadratic cannot fit
    (the noise); symmetric in the gradients, so the pair term stays antisymmetric."""
    gx = (ga0 + gb0) * d0 + (ga1 + gb1) * d1
    if three:
        gx += (ga2 + gb2) * d2
    return 0.5 * gx


@njit(cache=True, inline="always")
def density_diffusion_term(wall, rho_a, rho_b, V_b, fr, d0, d1, d2, delta_g, grad, ga0, ga1,
                           ga2, rho_grad, b, three):
    """a's δ-SPH term from neighbour b as the fluid sweeps add it: 0 for a wall b (the
    diffusion runs over fluid neighbours), else :func:`density_diffusion_pair` with gx from
    Antuono's gradients (``grad``: a's (ga0, ga1, ga2) and ``rho_grad[b]``, which has fluid
    rows only, so it is read for a fluid b alone) or Fourtakas' ``delta_g``·x_ab. In the
    second form the term is evaluated for every b and dropped for a wall by a select: the
    caller's loads of ρ_b and V_b are then not under a branch, which would keep its
    neighbour loop from vectorising."""
    if grad:
        if wall:
            return 0.0
        gx = density_diffusion_gradient(ga0, ga1, ga2, rho_grad[b, 0], rho_grad[b, 1],
                                        rho_grad[b, 2] if three else 0.0, d0, d1, d2, three)
        return density_diffusion_pair(rho_a, rho_b, V_b, gx, fr)
    gx = delta_g[0] * d0 + delta_g[1] * d1
    if three:
        gx += delta_g[2] * d2
    e = density_diffusion_pair(rho_a, rho_b, V_b, gx, fr)
    return 0.0 if wall else e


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


def viscous_lattice_factor(kernel, h: float, dx: float, arrangement: str = "lattice",
                           form: str = "central") -> float:
    """λ: the discrete 2(d+2) sum's response to a unit viscous term, relative to the continuum.

    ``form="morris"``: the same for the Morris form (:func:`viscous_morris_pair`),
    λ = −Σ_b V_b y_b² w'(r_b)/r_b on the lattice (isotropic: the second moments of a square
    lattice are), or the row integral of the same: 0.974, 0.997, 0.999 at h = 1.3, 1.5, 2 dx
    on the lattice and on rows alike.

    The dissipative sum (§5) tends to μ(∇²u + 2∇(∇·u)) only as h/dx → ∞; at finite h/dx its
    fourth moment is under-resolved (§5). Arrangements:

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
    n = int(np.ceil(kernel.radius(h) / dx)) + 1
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
    xs = np.linspace(-kernel.radius(h), kernel.radius(h), 4001)
    wq = np.full(xs.size, xs[1] - xs[0])
    wq[0] = wq[-1] = 0.5 * (xs[1] - xs[0])
    Y = np.stack(np.meshgrid(*([g] * (d - 1)), indexing="ij"), -1).reshape(-1, d - 1)
    tot = 0.0
    for yz in Y:
        rr = np.sqrt(xs ** 2 + np.sum(yz ** 2))
        ok = rr > 0
        tot += np.sum(wq[ok] * f(xs[ok], yz[0], rr[ok])) * dx ** (d - 1)
    return float(tot)
