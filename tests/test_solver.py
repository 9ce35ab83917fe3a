"""The solver (§2, §3, §5): conservation, reversibility, integrator order, the fused sweep
against the operator library, and the analytic flows (sized for CI)."""
import math

import numpy as np
import pytest

from sphsim import operators as op
from sphsim.eos import Tait
from sphsim.integrators import StormerVerlet
from sphsim.model import WCSPH
from sphsim.runner import configure
from sphsim.simulation import Simulation
from sphsim.state import Kind, ParticleState


def _blob(n_side=12, seed=0, box=None, uniform_mass=False):
    """A jittered block of fluid with random velocities and densities (open or periodic);
    masses dx² ρ, or dx² for all (``uniform_mass``: the sweep's one-mass variant)."""
    rng = np.random.default_rng(seed)
    dx = 1.0 / n_side
    g = (np.arange(n_side) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    x += rng.uniform(-0.15, 0.15, x.shape) * dx
    if box is not None:
        x %= 1.0
    rho = 1.0 + 0.01 * rng.standard_normal(len(x))
    u = 0.1 * rng.standard_normal(x.shape)
    m = np.full(len(x), dx * dx) if uniform_mass else dx * dx * rho
    st = ParticleState(x=x, u=u, m=m, rho=rho, p=0.0, kind=Kind.FLUID)
    model = WCSPH(dim=2, h=1.5 * dx, dx=dx, eos=Tait(rho0=1.0, c0=10.0, xi=7.0, C=-0.5),
                  nu=0.01, k=1.0, box=box, wall="lj")
    return st, model, 0.2 * 1.5 * dx / 10.0


def _momenta(st):
    P = st.m @ st.u
    Lz = np.sum(st.m * (st.x[:, 0] * st.u[:, 1] - st.x[:, 1] * st.u[:, 0]))
    scale = np.sum(st.m * np.linalg.norm(st.u, axis=1))
    return P, Lz, scale


def test_linear_momentum_periodic_200_steps():
    st, model, dt = _blob(box=[1.0, 1.0])
    P0, _, scale = _momenta(st)
    m0 = st.m.copy()
    integ = StormerVerlet(model)
    integ.initialize(st)
    for _ in range(200):
        integ.step(st, dt)
    P1, _, _ = _momenta(st)
    assert np.all(np.abs(P1 - P0) <= 1e-12 * scale)
    assert np.array_equal(st.m, m0)  # mass is carried, never changed


def test_linear_and_angular_momentum_isolated_200_steps():
    # an isolated (open) blob: all pair forces are central and antisymmetric
    st, model, dt = _blob(seed=3)
    P0, L0, scale = _momenta(st)
    integ = StormerVerlet(model)
    integ.initialize(st)
    for _ in range(200):
        integ.step(st, dt)
    P1, L1, _ = _momenta(st)
    assert np.all(np.abs(P1 - P0) <= 1e-12 * scale)
    assert abs(L1 - L0) <= 1e-12 * scale  # positions are O(1), so Σ m|u| is the scale of L


def test_time_reversibility_without_viscosity():
    st, model, dt = _blob(box=[1.0, 1.0], seed=5)
    model.nu = 0.0
    x0 = st.x.copy()
    integ = StormerVerlet(model)
    integ.initialize(st)
    for _ in range(100):
        integ.step(st, dt)
    assert np.abs(st.x - x0).max() > 1e-3  # it really moved
    st.u *= -1
    st.extra["drho_dt"] = -st.extra["drho_dt"]  # dρ/dt is odd in u
    for _ in range(100):
        integ.step(st, dt)
    d = st.x - x0
    d -= np.round(d)  # periodic images
    assert np.abs(d).max() < 1e-9  # of the box size 1


@pytest.mark.parametrize("k", [1.0, 0.0, 2.0])
def test_integrator_is_second_order(k):
    """Halving δt divides the error of u and ρ at a fixed time by ≈ 4 (Störmer–Verlet is
    order 2), for k ≠ 1 too, where the density rate depends on the densities (§4.1)."""
    def final(nsteps):
        st, model, dt = _blob(box=[1.0, 1.0], seed=7)
        model.k = k
        integ = StormerVerlet(model)
        integ.initialize(st)
        T = 40 * dt
        for _ in range(nsteps):
            integ.step(st, T / nsteps)
        return st.u.copy(), st.rho.copy()

    ref_u, ref_rho = final(320)
    for i, ref in enumerate((ref_u, ref_rho)):
        errs = [np.abs(final(n)[i] - ref).max() for n in (20, 40, 80)]
        r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
        assert 3.3 < r1 < 4.7 and 3.3 < r2 < 4.7, (i, errs, r1, r2)


# The gather at every k and mass; the pair-once sweep (equal to the gather at round-off for
# every term, k and mass: tests/test_pair_once.py) at k ≠ 1 with unequal masses, the form
# with every factor present.
@pytest.mark.parametrize("k,uniform,sweep", [
    (k, u, "gather") for k in (1.0, 0.5, 2.0) for u in (False, True)] + [
    (2.0, False, "pair_once")])
def test_fused_sweep_equals_operator_library(k, uniform, sweep):
    from sphsim import forces, paironce
    variants = (forces if sweep == "gather" else paironce)._VARIANTS
    variants.clear()   # (reloaded from Numba's cache) to see which variants run
    st, model, _ = _blob(box=[1.0, 1.0], seed=11, uniform_mass=uniform)
    model.sweep = sweep
    model.nu = 0.0
    model.k = k
    model.update_neighbors(st)
    model.update_pressure(st)
    acc = model.acceleration(st)
    ref = -op.G_k(st.x, st.m, st.rho, st.p, model.h, box=[1, 1], k=k) / st.rho[:, None]
    assert np.abs(acc - ref).max() <= 1e-12 * np.abs(ref).max() * 100
    drho = model.density_rate(st)
    ref2 = -st.rho * op.D_k_tilde(st.x, st.m, st.rho, st.u, model.h, box=[1, 1], k=k)
    assert np.abs(drho - ref2).max() <= 1e-12 * np.abs(ref2).max() * 100
    # the variants that ran are the one-mass ones exactly when the masses are all equal
    assert variants and all(key[0].uniform_mass == uniform for key in variants)


def _run_case(case, **over):
    mod, cfg = configure(case, overrides=over)
    setup = mod.build(cfg)
    sim = Simulation(setup.model, setup.state, dt=setup.dt, t_end=setup.t_end)
    return mod, cfg, setup, sim


@pytest.mark.parametrize("case", ["poiseuille", "couette"])
def test_channel_start_up_matches_series(case):
    """Velocity profile within 2 % of u_max of the series solution at Morris's times."""
    mod, cfg, setup, sim = _run_case(case, nx=16)
    st = setup.state
    um = mod.u_max(cfg) if case == "poiseuille" else cfg["V0"]
    integ = sim.integrator
    integ.initialize(st)
    nf = st.n_fluid
    worst = []
    for t in (0.0225, 0.1125, 0.225, 1.0):
        while st.time < t - 1e-12:
            integ.step(st, setup.dt)
        err = np.abs(st.u[:nf, 0] - setup.reference(st.x[:nf, 1], st.time)).max() / um
        worst.append(err)
    assert max(worst) < 0.02, worst


def test_hydrostatic_tank_settles():
    mod, cfg, setup, sim = _run_case("hydrostatic", nx=16, t_end=3.0)
    sim.run()
    st = setup.state
    sim.integrator.sync(st)
    nf = st.n_fluid
    x, y = st.x[:nf, 0], st.x[:nf, 1]
    H, g, rho0 = cfg["H"], cfg["g"], cfg["rho0"]
    interior = (y > 0.15 * H) & (y < 0.8 * H) & (x > 0.15) & (x < 0.85)
    p_ex = rho0 * g * (H - y)
    assert np.abs(st.p[:nf] - p_ex)[interior].max() < 0.02 * rho0 * g * H
    assert np.abs(st.u[:nf]).max() < 1e-3 * math.sqrt(g * H)
    assert y.min() > 0 and x.min() > 0 and x.max() < cfg["W"]  # nobody crossed a wall


@pytest.mark.parametrize("nx", [40, 42])
def test_taylor_green_decay_rate(nx):
    """Re = 100, h = 2 dx, shifting A = 6: KE decay rate within 5 % of 16π²/Re. nx = 42
    (≡ 2 mod 4) puts lattice rows on the flow's stagnation lines, where an exact lattice
    decays 28 % too fast (see :mod:`sphsim.cases.taylor_green`, ``jitter``)."""
    mod, cfg, setup, sim = _run_case("taylor_green", nx=nx)
    from sphsim.integrators import StormerVerlet as SV
    from sphsim.shifting import Shifting
    st = setup.state
    integ = SV(setup.model, Shifting(A=cfg["shifting"]))
    integ.initialize(st)
    ke = lambda: 0.5 * np.sum(st.m * np.sum(st.u ** 2, 1))
    ke0 = ke()
    ts, ks = [], []
    while st.time < 1.0 - 1e-12:
        integ.step(st, setup.dt)
        if st.step % 10 == 0:
            ts.append(st.time)
            ks.append(ke() / ke0)
    rate = -np.polyfit(ts, np.log(ks), 1)[0]
    assert abs(rate / (16 * math.pi ** 2 / cfg["re"]) - 1) < 0.05


def test_reorder_fluid_moves_every_per_particle_array():
    """reorder_fluid permutes the fluid rows of the state and of its per-particle extras,
    keeps the walls, records the original index in extra['id'], and refuses an order that
    is not a permutation of the fluid rows."""
    st, _, _ = _blob(n_side=6)
    walls = ParticleState.block([[2.0, 2.0], [2.5, 2.0]], m=1.0, rho=1.0, kind=Kind.WALL)
    st = ParticleState.concat(st, walls)
    nf, n = st.n_fluid, st.n
    st.extra["per_fluid"] = np.arange(nf, dtype=float) * 10
    st.extra["per_all"] = np.arange(2 * n, dtype=float).reshape(n, 2)
    ref = st.copy()
    order = np.random.default_rng(3).permutation(nf)
    st.reorder_fluid(order)
    for f in ("x", "u", "m", "rho", "p"):
        a, b = getattr(st, f), getattr(ref, f)
        assert np.array_equal(a[:nf], b[order]) and np.array_equal(a[nf:], b[nf:])
    assert np.array_equal(st.extra["per_fluid"], ref.extra["per_fluid"][order])
    assert np.array_equal(st.extra["per_all"][:nf], ref.extra["per_all"][order])
    assert np.array_equal(st.extra["per_all"][nf:], ref.extra["per_all"][nf:])
    assert np.array_equal(st.extra["id"], np.r_[order, np.arange(nf, n)])
    st.reorder_fluid(order[::-1])           # ids compose
    assert np.array_equal(st.x[:nf], ref.x[order][order[::-1]])
    assert np.array_equal(ref.x[st.extra["id"]], st.x)
    with pytest.raises(ValueError, match="permutation"):
        st.reorder_fluid(np.zeros(nf, dtype=int))
    with pytest.raises(ValueError, match="permutation"):
        st.reorder_fluid(np.arange(nf + 1))


def test_cell_order_sorts_by_cell():
    """cell_order is a permutation listing the particles cell by cell (cells of side ≥ the
    radius, row-major), by index within a cell."""
    from sphsim.neighbors import cell_order
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 1, (500, 2))
    r = 0.1
    order = cell_order(x, r)
    assert np.array_equal(np.sort(order), np.arange(len(x)))
    lo = x.min(axis=0)
    cid = np.floor((x[order] - lo) / (r * (1 + 1e-12))).astype(int)
    key = cid[:, 0] * 1000 + cid[:, 1]
    assert np.all(np.diff(key) >= 0)
    same = np.diff(key) == 0
    assert np.all(np.diff(order)[same] > 0)


def test_reordering_changes_only_round_off():
    """A Taylor–Green run sorted into cell order every 5 steps matches the run never sorted
    (un-permuted by extra['id']) to round-off, its linear momentum included."""
    runs = []
    for every in (0, 5):
        mod, cfg = configure("taylor_green", overrides={"nx": 20, "jitter": 0.05})
        s = mod.build(cfg)
        sim = Simulation(s.model, s.state, dt=s.dt, steps=40, threads=1, reorder_every=every)
        sim.run()
        runs.append(sim.state)
    plain, sorted_ = runs
    assert "id" not in plain.extra
    ids = sorted_.extra["id"]
    assert not np.array_equal(ids, np.arange(len(ids)))
    x = np.empty_like(sorted_.x)
    x[ids] = sorted_.x
    u = np.empty_like(sorted_.u)
    u[ids] = sorted_.u
    assert np.abs(x - plain.x).max() < 1e-12
    assert np.abs(u - plain.u).max() < 1e-10 * np.abs(plain.u).max()
    scale = np.sum(plain.m[:, None] * np.abs(plain.u))
    assert np.abs(sorted_.m @ sorted_.u - plain.m @ plain.u).max() < 1e-12 * scale
