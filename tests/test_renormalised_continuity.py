"""The renormalised continuity equation dρ/dt = −ρ⟨∇·u⟩ (sphsim.renormalised): exact for a
linear velocity on any particle set, a free surface's truncated support included; the same
δ-SPH term as the seed's density rate; the same bits on any thread count; its refusals."""
import numba
import numpy as np
import pytest

from sphsim.config import ConfigError
from sphsim.eos import Tait
from sphsim.model import WCSPH
from sphsim.state import Kind, ParticleState


def _block(dim, n_side, jitter, seed):
    rng = np.random.default_rng(seed)
    dx = 1.0 / n_side
    g = (np.arange(n_side) + 0.5) * dx
    x = np.stack(np.meshgrid(*([g] * dim), indexing="ij"), -1).reshape(-1, dim)
    return x + rng.uniform(-jitter, jitter, x.shape) * dx, dx


def _model(dim, dx, **kw):
    return WCSPH(dim=dim, h=1.5 * dx, dx=dx, eos=Tait(rho0=1.0, c0=10.0, xi=7.0, C=-1.0),
                 wall="lj", **kw)


def _rate(x, dx, u, rho, **kw):
    dim = x.shape[1]
    st = ParticleState(x=x, u=u, m=rho * dx ** dim, rho=rho, p=0.0, kind=Kind.FLUID)
    model = _model(dim, dx, **kw)
    model.update_neighbors(st)
    model.update_pressure(st)
    return model.density_rate(st)


@pytest.mark.parametrize("dim", [2, 3])
def test_exact_for_a_linear_velocity_at_a_free_surface(dim):
    """u = G x + c on an open, jittered block: dρ/dt = −ρ tr G at every particle, the
    corners and faces (a third to a half of their support missing) included, to round-off;
    the seed's D~ is off there by a sizeable fraction of it."""
    x, dx = _block(dim, 12 if dim == 2 else 8, 0.3, seed=dim)
    rng = np.random.default_rng(5)
    G = rng.normal(size=(dim, dim))
    u = x @ G.T + rng.normal(size=dim)
    rho = np.full(len(x), 1.3)
    exact = -1.3 * np.trace(G)
    d = _rate(x, dx, u, rho, continuity="renormalised")
    np.testing.assert_allclose(d, exact, rtol=1e-9, atol=1e-9 * abs(exact))
    d_k = _rate(x, dx, u, rho, continuity="k_family")
    assert np.abs(d_k - exact).max() > 0.1 * abs(exact)


def test_exact_with_wall_particles_in_the_support():
    """Wall particles enter the moment matrix and the sum with their volumes and velocity:
    with every particle, wall ones included, moving with u = G x + c, the rate is −ρ tr G
    at every fluid particle, those beside the walls too, whatever the walls' volumes."""
    x, dx = _block(2, 12, 0.2, seed=7)
    wall = x[x[:, 1] < 3 * dx]                      # three rows below the fluid
    fluid = x[x[:, 1] >= 3 * dx]
    x = np.concatenate([fluid, wall])
    kind = np.r_[np.full(len(fluid), Kind.FLUID), np.full(len(wall), Kind.WALL)]
    rng = np.random.default_rng(8)
    G = rng.normal(size=(2, 2))
    u = x @ G.T + rng.normal(size=2)
    m = np.where(kind == Kind.FLUID, 1.3, 0.6) * dx * dx   # walls of other volumes
    st = ParticleState(x=x, u=u, m=m, rho=1.3, p=0.0, kind=kind.astype(np.int8))
    model = _model(2, dx, continuity="renormalised")
    model.update_neighbors(st)
    model.update_pressure(st)
    d = model.density_rate(st)
    exact = -1.3 * np.trace(G)
    np.testing.assert_allclose(d, exact, rtol=1e-9, atol=1e-9 * abs(exact))


@pytest.mark.parametrize("form", ["molteni", "fourtakas"])
def test_its_diffusion_is_the_seeds(form):
    """At rest the rate is the δ-SPH term alone: the same as the k-family rate's."""
    x, dx = _block(2, 16, 0.3, seed=1)
    rho = 1.0 + 0.01 * np.random.default_rng(2).standard_normal(len(x))
    kw = dict(density_diffusion=form, body_acceleration=(0.0, -9.81))
    d_r = _rate(x, dx, np.zeros_like(x), rho, continuity="renormalised", **kw)
    d_k = _rate(x, dx, np.zeros_like(x), rho, continuity="k_family", **kw)
    assert np.abs(d_k).max() > 1e-3   # the term is on
    np.testing.assert_allclose(d_r, d_k, rtol=1e-10, atol=1e-12 * np.abs(d_k).max())


def test_the_same_bits_on_one_and_two_threads():
    x, dx = _block(2, 40, 0.3, seed=3)
    rng = np.random.default_rng(4)
    u, rho = rng.normal(size=x.shape), 1.0 + 0.01 * rng.standard_normal(len(x))
    before = numba.get_num_threads()
    out = []
    try:
        for t in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(t)
            out.append(_rate(x, dx, u, rho, continuity="renormalised",
                             density_diffusion="molteni"))
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(out[0], out[1])


def test_refusals():
    x, dx = _block(2, 8, 0.0, seed=0)
    with pytest.raises(ConfigError, match="k = 1"):
        _model(2, dx, continuity="renormalised", k=0.5)
    with pytest.raises(ConfigError, match="antuono"):
        _model(2, dx, continuity="renormalised", density_diffusion="antuono")
    with pytest.raises(ValueError, match="unknown continuity"):
        _model(2, dx, continuity="summation")
