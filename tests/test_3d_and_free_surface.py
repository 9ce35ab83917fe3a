"""3D on the same code paths, and the free-surface dam break (CI-sized)."""
import math

import numpy as np

from sphsim.cases import dam_break
from sphsim.eos import Tait
from sphsim.integrators import StormerVerlet
from sphsim.model import WCSPH
from sphsim.runner import configure
from sphsim.simulation import Simulation
from sphsim.state import Kind, ParticleState


def test_3d_periodic_box_conserves_linear_momentum():
    rng = np.random.default_rng(2)
    n = 7
    dx = 1.0 / n
    g = (np.arange(n) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x = (x + rng.uniform(-0.1, 0.1, x.shape) * dx) % 1.0
    rho = 1 + 0.01 * rng.standard_normal(len(x))
    st = ParticleState(x=x, u=0.1 * rng.standard_normal(x.shape), m=dx ** 3 * rho, rho=rho,
                       p=0.0, kind=Kind.FLUID)
    model = WCSPH(dim=3, h=1.3 * dx, dx=dx, eos=Tait(rho0=1, c0=10, xi=7, C=-0.5), nu=0.01,
                  box=[1, 1, 1], wall="lj")
    P0 = st.m @ st.u
    scale = np.sum(st.m * np.linalg.norm(st.u, axis=1))
    integ = StormerVerlet(model)
    integ.initialize(st)
    for _ in range(200):
        integ.step(st, 0.2 * 1.3 * dx / 10)
    assert np.all(np.abs(st.m @ st.u - P0) <= 1e-12 * scale)


def test_3d_hydrostatic_tank():
    mod, cfg = configure("hydrostatic3d", overrides={"nx": 8, "t_end": 1.5})
    s = mod.build(cfg)
    st = s.state
    sim = Simulation(s.model, st, dt=s.dt, t_end=s.t_end)
    sim.run()
    sim.integrator.sync(st)
    nf = st.n_fluid
    x = st.x[:nf]
    inner = ((x[:, 1] > 0.15) & (x[:, 1] < 0.8) & (np.abs(x[:, 0] - 0.5) < 0.35)
             & (np.abs(x[:, 2] - 0.5) < 0.35))
    p_ex = mod.exact_pressure(x[:, 1], rho0=cfg["rho0"], g=cfg["g"], H=cfg["H"])
    assert inner.sum() > 20
    assert np.abs(st.p[:nf] - p_ex)[inner].max() < 0.02 * cfg["rho0"] * cfg["g"] * cfg["H"]


def test_front_is_the_connected_body_not_a_droplet():
    dx = 0.1
    g = (np.arange(10) + 0.5) * dx
    body = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    droplet = np.array([[3.0, 0.05]])
    assert math.isclose(dam_break.front(np.vstack([body, droplet]), dx), body[:, 0].max())


def test_front_error_is_relative_to_martin_moyce_up_to_T3():
    Tr, Zr = dam_break.martin_moyce()
    T = np.concatenate(([0.0], Tr))          # the experiment itself (its own T): no error
    exact = np.concatenate(([1.0], Zr))
    e = dam_break.front_error(T, exact)
    assert e["n_points"] == int((Tr <= 3.0).sum()) == 4
    assert e["rms_rel"] < 1e-12 and e["max_rel"] < 1e-12
    e = dam_break.front_error(T, 1.1 * exact)   # 10 % ahead everywhere
    assert abs(e["rms_rel"] - 0.1) < 1e-12 and abs(e["max_rel"] - 0.1) < 1e-12
    # a run that ends early is measured on the points it reached only
    assert dam_break.front_error(T[T <= 1.5], exact[T <= 1.5])["n_points"] == 2


def test_dam_break_pipeline(tmp_path):
    from sphsim.cli import main
    out = tmp_path / "db"
    assert main(["run", "dam_break", "--nx", "8", "--t-end", "0.06", "--out", str(out),
                 "--quiet"]) == 0
    stats = dam_break.write_validation(out)
    assert (out / "front.csv").exists() and (out / "dam_break_front.png").exists()
    T, Z, H = np.loadtxt(out / "front.csv", delimiter=",", skiprows=2, unpack=True)
    assert Z[0] < 1.05 and np.all(np.diff(Z) > -0.05)  # the surge moves out, not back
    assert Z[-1] > 1.3  # by T ≈ 2 the front has left the column's foot
    assert stats["n_points"] >= 1 and np.isfinite(stats["rms_rel"])
    assert stats["unhealthy"] is None          # density within the health check's bound
    rows = dam_break.validate(out)
    assert "deviates" not in rows[0]["value"]
    # a run that went past the bound (validated with on_blowup = "warn") says so and fails
    note = dam_break._unhealthy({"t": 0.0918, "max_dev": 0.5})
    assert "from t = 0.0918 s" in note and "up to 50%" in note


def _run(case, **over):
    """Build ``case`` with ``over`` and step it to its t_end with the runner's integrator
    (shifting included where the case has it); returns (module, cfg, setup, state)."""
    mod, cfg = configure(case, overrides=over)
    s = mod.build(cfg)
    sim = s.simulation()
    sim.run()
    sim.integrator.sync(s.state)
    return mod, cfg, s, s.state


def _frame(st):
    return {"kind": st.kind, "position": st.x, "mass": st.m, "density": st.rho,
            "velocity": st.u, "time": st.time}


def _inside(st, setup):
    lo, hi = setup.domain
    x = st.x[:st.n_fluid]
    return bool(np.all((np.isnan(lo) | (x >= lo)) & (np.isnan(hi) | (x <= hi))))


def test_cavity3d_smoke_vortex_turns_with_the_lid():
    from sphsim.cases import cavity3d
    mod, cfg, s, st = _run("cavity3d", nx=8, t_end=0.5)
    nf = st.n_fluid
    assert np.all(np.isfinite(st.x)) and np.all(np.isfinite(st.u)) and np.all(np.isfinite(st.rho))
    assert _inside(st, s)
    x, u, m = st.x[:nf] - 0.5, st.u[:nf], st.m[:nf]
    # angular momentum about the cube's axis parallel to z: the lid (+x at y = 1) turns the
    # fluid clockwise, L_z = Σ m (x v − y u) < 0, and clearly so: compare with Σ m |r||u|
    Lz = np.sum(m * (x[:, 0] * u[:, 1] - x[:, 1] * u[:, 0]))
    assert Lz < -0.3 * np.sum(m * np.linalg.norm(x[:, :2], axis=1) * np.linalg.norm(u, axis=1))
    (xc, yc), sense = cavity3d.primary_vortex(_frame(st), h=s.model.h, kernel=cfg["kernel"])
    assert sense == -1 and yc > 0.5  # still near the lid at t = 0.5
    assert np.abs(u[:, 2]).max() < np.abs(u[:, 0]).max()  # the lid drives x, not z


def test_taylor_green3d_reference_solves_navier_stokes():
    """The exact fields satisfy ∂u/∂t + u·∇u = −∇p/ρ0 + ν∇²u and ∇·u = 0 (central
    differences at random points), and their kinetic energy decays at the stated rate."""
    from sphsim.cases import taylor_green3d as tg
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (20, 3))
    re, t, e = 50.0, 0.3, 1e-4
    for flow in ("abc", "tg2d"):
        u, p = tg.exact(x, t, re, flow)
        dudt = (tg.exact(x, t + e, re, flow)[0] - tg.exact(x, t - e, re, flow)[0]) / (2 * e)
        grad_u = np.zeros((len(x), 3, 3))   # [a, i, j] = ∂u_i/∂x_j
        grad_p = np.zeros((len(x), 3))
        lap_u = np.zeros((len(x), 3))
        for j in range(3):
            d = np.zeros(3)
            d[j] = e
            up, pp = tg.exact(x + d, t, re, flow)
            um, pm = tg.exact(x - d, t, re, flow)
            grad_u[:, :, j] = (up - um) / (2 * e)
            grad_p[:, j] = (pp - pm) / (2 * e)
            lap_u += (up - 2 * u + um) / e ** 2
        residual = dudt + np.einsum("aj,aij->ai", u, grad_u) + grad_p - lap_u / re
        assert np.abs(residual).max() < 1e-3 * np.abs(dudt).max(), flow
        assert np.abs(np.einsum("aii->a", grad_u)).max() < 1e-6, flow
        g = (np.arange(16) + 0.5) / 16
        X = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        ke = [np.sum(tg.exact(X, tt, re, flow)[0] ** 2) for tt in (0.0, t)]
        assert math.isclose(ke[1] / ke[0], tg.kinetic_energy_ratio(t, re, flow), rel_tol=1e-9)
    assert tg.exact(x, 0, re, "abc")[0][:, 2].std() > 0.1  # the ABC flow is truly 3D


def test_taylor_green3d_smoke_decays_near_the_exact_rate():
    from sphsim.cases import taylor_green3d as tg
    ke = lambda st: 0.5 * np.sum(st.m * np.sum(st.u ** 2, 1))
    mod, cfg = configure("taylor_green3d", overrides={"nx": 12})
    ke0 = ke(mod.build(cfg).state)
    mod, cfg, s, st = _run("taylor_green3d", nx=12, t_end=0.4)
    assert np.all(np.isfinite(st.u)) and np.all((st.x >= 0) & (st.x < 1))
    rate = -math.log(ke(st) / ke0) / st.time
    # measured −3.3 % at nx = 12 (+4 % at nx = 16 over t ≤ 1); without shifting +30 %
    assert abs(rate / tg.decay_rate(cfg["re"], cfg["flow"]) - 1) < 0.10


def test_dam_break3d_smoke_follows_the_2d_front():
    """The extruded column (walls, or periodic z sides) surges like the 2D one at the same nx."""
    fronts = {}
    for case, over in (("dam_break", {}), ("dam_break3d", {"depth": 0.5}),
                       ("dam_break3d_periodic", {"depth": 1.0, "z_sides": "periodic"})):
        mod, cfg, s, st = _run(case.removesuffix("_periodic"), nx=8, t_end=0.05, **over)
        nf = st.n_fluid
        assert np.all(np.isfinite(st.x)) and np.all(np.isfinite(st.rho)), case
        assert _inside(st, s), case
        fronts[case] = dam_break.front(st.x[:nf], s.model.dx) / cfg["a"]
    assert fronts["dam_break"] > 1.2  # T = 0.93: the front has left the column's foot (1 − dx/2a at T = 0)
    # measured +2.5 % at nx = 8 (the 3D kernel and the z walls at 4 particles' depth)
    assert abs(fronts["dam_break3d"] / fronts["dam_break"] - 1) < 0.05, fronts
    # periodic z: the 3D run of a z-independent flow is the 2D one (measured +0.03 %)
    assert abs(fronts["dam_break3d_periodic"] / fronts["dam_break"] - 1) < 0.01, fronts


def test_dam_break3d_periodic_depth_must_hold_the_search_radius():
    import pytest
    from sphsim.config import ConfigError
    mod, cfg = configure("dam_break3d", overrides={"nx": 8, "depth": 0.5, "z_sides": "periodic"})
    with pytest.raises(ConfigError, match="depth"):
        mod.build(cfg)
