"""δ-SPH density diffusion (Molteni & Colagrossi 2009; Fourtakas et al. 2019; Antuono et al.
2010): its exact properties (antisymmetry, the hydrostatic null space of the Fourtakas form,
the linear and quadratic null space of the Antuono form and the exactness of its
renormalised gradient) and its continuum limit δ h c0 ∇²ρ."""
import numpy as np
import pytest

from sphsim.eos import Tait
from sphsim.model import WCSPH
from sphsim.state import Kind, ParticleState


def _block(n_side, jitter, seed=0, periodic=True):
    rng = np.random.default_rng(seed)
    dx = 1.0 / n_side
    g = (np.arange(n_side) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    x = x + rng.uniform(-jitter, jitter, x.shape) * dx
    if periodic:
        x %= 1.0
    return x, dx


def _rate(x, dx, rho, form, g=(0.0, 0.0), periodic=True, m=None):
    """The density rate with the particles at rest: the diffusion alone."""
    n = len(x)
    m = np.full(n, dx * dx) if m is None else m
    st = ParticleState(x=x, u=np.zeros_like(x), m=m, rho=rho, p=0.0, kind=Kind.FLUID)
    model = WCSPH(dim=2, h=1.5 * dx, dx=dx, eos=Tait(rho0=1.0, c0=10.0, xi=7.0, C=-1.0),
                  box=[1.0, 1.0] if periodic else None, wall="lj", density_diffusion=form,
                  delta=0.1, body_acceleration=g)
    model.update_neighbors(st)
    model.update_pressure(st)
    return model.density_rate(st), st, model


@pytest.mark.parametrize("form", ["molteni", "fourtakas", "antuono"])
def test_diffusion_is_antisymmetric(form):
    """Σ_a V_a D_a = 0 to round-off on a jittered open set with random masses and densities:
    the pair weight V_a V_b (ρ_a − ρ_b − ρ0 g·x_ab/c0²) fr is antisymmetric."""
    x, dx = _block(20, 0.3, seed=1, periodic=False)
    rng = np.random.default_rng(3)
    rho = 1.0 + 0.05 * rng.standard_normal(len(x))
    m = dx * dx * (1.0 + 0.2 * rng.uniform(-1, 1, len(x)))
    d, st, _ = _rate(x, dx, rho, form, g=(0.0, -9.81), periodic=False, m=m)
    V = m / rho
    assert np.abs(d).max() > 1.0  # the term is on
    assert abs(np.sum(V * d)) <= 1e-12 * np.sum(np.abs(V * d))


def test_fourtakas_keeps_the_hydrostatic_density():
    """The Fourtakas form vanishes exactly (round-off) on the linear hydrostatic density
    ρ = ρ0 (1 + g·x / c0²) on any particle set (open, jittered); the Molteni form does not
    near the free surface (where the neighbourhood is one-sided)."""
    x, dx = _block(20, 0.3, seed=2, periodic=False)
    g = np.array([0.0, -9.81])
    rho = 1.0 * (1.0 + x @ g / 10.0 ** 2)
    d_f, _, _ = _rate(x, dx, rho, "fourtakas", g=g, periodic=False)
    d_m, _, _ = _rate(x, dx, rho, "molteni", g=g, periodic=False)
    scale = np.abs(d_m).max()
    assert scale > 1e-2
    assert np.abs(d_f).max() <= 1e-12 * scale * 1e3


def test_renormalised_gradient_is_exact_for_linear_fields():
    """⟨∇A⟩ of A = c·r + const equals c to round-off at every fluid particle of a jittered
    open set, the one-sided neighbourhoods of its edges included, in 2D and 3D; wall
    particles in the list are left out of the sums (their A is garbage here)."""
    from sphsim import kernels
    from sphsim.neighbors import find_neighbors
    from sphsim.threads import equal_work_ranges
    from sphsim.renormalised import fluid_gradient
    rng = np.random.default_rng(5)
    for d, n in ((2, 600), (3, 900)):
        x = rng.random((n, d))
        nf = n - 50   # the last 50: "walls"
        h = 1.6 * n ** (-1.0 / d)
        kern = kernels.get("wendland_c2", d)
        nl = find_neighbors(x, kern.radius(h), None)
        c = rng.standard_normal(d)
        A = x @ c + 2.0
        A[nf:] = 1e9
        V = np.full(n, 1.0 / n)
        g = fluid_gradient(x, A, V, nf, nl.offsets, nl.indices,
                           equal_work_ranges(nl.offsets, 0, nf), np.zeros(d), kern, h)
        assert np.abs(g - c).max() <= 1e-10 * np.abs(c).max()


def test_antuono_leaves_linear_and_lattice_quadratic_fields_alone():
    """The Antuono form vanishes on a linear density field at every particle of a jittered
    open set (its gradients exact there), and on a quadratic one at the interior particles
    of a lattice (whose symmetric neighbourhoods make the renormalised gradient exact for
    it), where Molteni's gives its δ h c0 ∇²ρ. On the quadratic field, exact up to the
    nonlinearity of the volumes V_b = m/ρ_b, which vary by O(ε) over a neighbourhood: the
    residual is below 0.05 ε of Molteni's term (ε = 1e-3, the field's amplitude)."""
    x, dx = _block(20, 0.3, seed=2, periodic=False)
    rho = 1.0 + 1e-3 * (x @ np.array([0.3, -0.7]))
    d_a, _, _ = _rate(x, dx, rho, "antuono", periodic=False)
    d_m, _, _ = _rate(x, dx, rho, "molteni", periodic=False)
    scale = np.abs(d_m).max()
    assert scale > 1e-4
    assert np.abs(d_a).max() <= 1e-9 * scale
    x, dx = _block(30, 0.0, periodic=False)
    r = x - 0.5
    eps = 1e-3
    rho = 1.0 + eps * (r[:, 0] ** 2 + 0.5 * r[:, 0] * r[:, 1] - 2.0 * r[:, 1] ** 2)
    d_a, _, model = _rate(x, dx, rho, "antuono", periodic=False)
    d_m, _, _ = _rate(x, dx, rho, "molteni", periodic=False)
    inner = np.all(np.abs(r) < 0.5 - 2.0 * model.kernel.radius(model.h), axis=1)
    lap = 0.1 * model.h * 10.0 * eps * (2.0 - 4.0)   # δ h c0 ∇²ρ
    assert inner.sum() > 100
    assert np.abs(d_m[inner] / lap - 1.0).max() < 0.05
    assert np.abs(d_a[inner]).max() <= 0.05 * eps * abs(lap)


def test_diffusion_tends_to_delta_h_c0_laplacian():
    """On a periodic lattice, ρ = 1 + ε sin 2πx: D → −δ h c0 (2π)² ε sin 2πx; the
    Brookshaw Laplacian's error at fixed h/dx = 1.5 is its lattice factor (here measured
    within 2 %), and the shape is exact up to the O(ε) nonlinearity (the lattice sums are
    translation invariant)."""
    x, dx = _block(40, 0.0)
    eps = 1e-5  # V_b = m/ρ_b makes D nonlinear at O(ε / (2π h)²): keep that below 1e-3
    s = np.sin(2 * np.pi * x[:, 0])
    d, _, model = _rate(x, dx, 1.0 + eps * s, "molteni")
    expect = -0.1 * model.h * 10.0 * (2 * np.pi) ** 2 * eps * s
    ratio = np.dot(d, expect) / np.dot(expect, expect)
    assert abs(ratio - 1.0) < 0.02
    assert np.abs(d - ratio * expect).max() < 1e-3 * np.abs(expect).max() + 1e-12


@pytest.mark.parametrize("form", ["molteni", "fourtakas"])
@pytest.mark.parametrize("traversal", ["gather", "pair_once"])
def test_wall_neighbours_take_no_part(form, traversal):
    """δ-SPH diffuses over fluid neighbours only: with everything at rest (so the continuity
    part is zero), three rows of wall particles under an open fluid block, at a density far
    from the fluid's, leave the fluid's rate as it is without them (to the round-off of the
    reordered sums), in either traversal."""
    x, dx = _block(16, 0.2, seed=4, periodic=False)
    rng = np.random.default_rng(5)
    rho = 1.0 + 0.05 * rng.standard_normal(len(x))
    g = (0.0, -9.81)

    def rate(with_walls):
        parts = [ParticleState.block(x, m=dx * dx, rho=rho)]
        if with_walls:
            gx = (np.arange(16) + 0.5) * dx
            wx = np.stack(np.meshgrid(gx, -(np.arange(3) + 0.5) * dx, indexing="ij"),
                          -1).reshape(-1, 2)
            parts.append(ParticleState.block(wx, m=dx * dx, rho=3.0, kind=Kind.WALL))
        st = ParticleState.concat(*parts)
        model = WCSPH(dim=2, h=1.5 * dx, dx=dx, eos=Tait(rho0=1.0, c0=10.0, xi=7.0, C=-1.0),
                      wall="lj", density_diffusion=form, delta=0.1, body_acceleration=g,
                      sweep=traversal)
        model.update_neighbors(st)
        model.update_pressure(st)
        return model.density_rate(st)

    alone, walled = rate(False), rate(True)
    assert np.abs(alone).max() > 1.0   # the term is on
    assert np.abs(walled - alone).max() <= 1e-12 * np.abs(alone).max()


def test_unknown_form_is_refused():
    with pytest.raises(ValueError, match="density_diffusion"):
        WCSPH(dim=2, h=0.1, dx=0.1, eos=Tait(rho0=1, c0=1, xi=1, C=0), density_diffusion="x")


@pytest.mark.parametrize("traversal", ["gather", "pair_once"])
def test_antuono_run_is_the_same_on_one_and_two_threads(traversal):
    """A short dam break with ``antuono`` δ-SPH (free surface, Adami walls, gravity): its
    gradient pass and the sweeps it feeds give the same bits on one and two threads, in
    either traversal; and the two traversals agree at round-off."""
    import numba
    from sphsim.integrators import StormerVerlet
    from sphsim.runner import configure
    from sphsim.simulation import Simulation

    def run(threads, sweep):
        mod, cfg = configure("dam_break", overrides={"nx": 8,
                                                     "density_diffusion": "antuono"})
        s = mod.build(cfg)
        s.model.sweep = sweep
        sim = Simulation(s.model, s.state, dt=s.dt, steps=30,
                         integrator=StormerVerlet(s.model), threads=threads)
        sim.run()
        return s.state

    one = run(1, traversal)
    if numba.config.NUMBA_NUM_THREADS >= 2:
        two = run(2, traversal)
        for f in ("x", "u", "rho", "p"):
            assert np.array_equal(getattr(one, f), getattr(two, f)), f
    other = run(1, "pair_once" if traversal == "gather" else "gather")
    nf = one.n_fluid
    assert np.abs(one.rho[:nf] - other.rho[:nf]).max() <= 1e-12 * one.rho[:nf].max()
