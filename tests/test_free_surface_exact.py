"""Free-surface flows with exact or linear-theory solutions, CI-sized: the elliptical drop
(Monaghan 1994) and the first sloshing mode of a tank."""
import io
import math

import numpy as np
from sphsim.cases import elliptical_drop, standing_wave
from sphsim.runner import configure, run_case


def test_drop_ode_reproduces_monaghans_semi_axes(monkeypatch):
    # Monaghan (1994) quotes a = 0.51427, 1/a = 1.94452 at t = 0.0076: to their last digit
    A, a = elliptical_drop.exact(0.0076)
    assert abs(float(a) - 0.51427) < 5e-6
    assert abs(1.0 / float(a) - 1.94452) < 5e-6
    # and the exact flow conserves the area (semi-axes a and 1/a) and starts at A0
    A0, a0 = elliptical_drop.exact(np.array([0.0]))
    assert A0[0] == 100.0 and a0[0] == 1.0
    # RK4 at the module's step is converged: steps 10x larger move a by < 1e-12 (the
    # error ∝ step⁴: the module's own is 1e4 times smaller still)
    monkeypatch.setattr(elliptical_drop, "_RK4_STEP", 10 * elliptical_drop._RK4_STEP)
    _, a_coarse = elliptical_drop.exact(0.0076)
    assert abs(float(a_coarse) - float(a)) < 1e-12


def test_drop_initial_particles_have_the_unit_discs_moments():
    # the lattice is scaled so that the scored semi-axes start exact (module docstring)
    for nx in (20, 40):
        x, dx = elliptical_drop.disc(nx)
        a, b = elliptical_drop.semi_axes(x, np.full(len(x), dx * dx))
        assert abs(a * b - 1.0) < 1e-12
        assert abs(a - b) < 1e-12   # the lattice is symmetric under x ↔ y
        assert abs(dx * nx - 1.0) < 0.01   # the scale is a small correction


def test_elliptical_drop_nx20_semi_axes_and_area(tmp_path):
    out = tmp_path / "drop"
    run_case("elliptical_drop", out, overrides={"nx": 20}, progress=False)
    rows = elliptical_drop.validate(out, stream=io.StringIO())
    assert len(rows) == 3 and (out / "elliptical_drop.png").exists()
    h = elliptical_drop.history(out)
    assert math.isclose(h["t"][-1], 0.0076, rel_tol=1e-3)
    major, minor = h["b"][-1] / h["b_ex"][-1] - 1, h["a"][-1] / h["a_ex"][-1] - 1
    area = h["a"][-1] * h["b"][-1] - 1
    # the major axis within 1 % at this size
    assert abs(major) <= 0.01
    # area and minor axis: the targets at nx = 40, 0.1 % and 1 %, met already at nx = 20
    # (−0.03 % and −0.09 %) with the renormalised continuity; with the seed's D~, whose
    # truncated sums at the surface see a density change the strain does not make, the
    # area shrinks by 1.07 % here (the last assertion)
    assert abs(area) <= 0.001
    assert abs(minor) <= 0.01
    out = tmp_path / "k_family"
    run_case("elliptical_drop", out, overrides={"nx": 20, "continuity": "k_family"},
             progress=False)
    h = elliptical_drop.history(out)
    assert h["a"][-1] * h["b"][-1] - 1 < -0.005


def test_standing_wave_third_order_period_limits():
    # Tadjbakhsh & Keller's ω = ω0 [1 + (kA)² ω2]: Rayleigh's −1/8 in deep water, no
    # correction at the critical depth kd = 1.058, linear theory at A = 0
    k, A = math.pi, 0.02
    T0, T = standing_wave.period(d=20.0), standing_wave.period(d=20.0, A=A)
    assert math.isclose(T0 / T - 1, -(k * A) ** 2 / 8, rel_tol=1e-12)
    kd = 1.0581
    assert abs(standing_wave.period(d=kd / k, A=A) / standing_wave.period(d=kd / k) - 1) < 1e-7
    assert standing_wave.period(A=0.0) == standing_wave.period()


def test_standing_wave_period_small(tmp_path):
    # 10 particles per depth (dx = 0.05 m), one period of linear theory
    T = standing_wave.period()
    out = tmp_path / "wave"
    run_case("standing_wave", out, overrides={"nx": 10, "t_end": T, "output_interval": 0.02},
             progress=False)
    srf = standing_wave.surface(out)
    cfg = srf["cfg"]
    T = standing_wave.period(A=cfg["A"])    # the third-order theory at this amplitude
    fit = standing_wave.fit_period(srf["t"], srf["mode"], T)
    # the period's sensitivity to the tank length, d ln T / d ln L = ½ (1 + 2kd/sinh 2kd)
    # = 0.64, times a wall position uncertain by half a spacing at each end (δL/L = dx/L =
    # 0.05): 3.2 %, the resolution limit at this size
    k, d, L, dx = math.pi, 0.5, 1.0, 0.05
    tol = 0.5 * (1 + 2 * k * d / math.sinh(2 * k * d)) * dx / L
    assert abs(fit["T"] / T - 1) <= tol
    # and it is the mode that was started, not noise about a tank at rest
    assert 0.5 * cfg["A"] <= fit["amplitude"] <= 1.5 * cfg["A"]


def test_standing_wave_start_is_the_still_lattice_displaced_by_the_mode():
    # linear theory's displacement ξ = A (−sin kX cosh kY, cos kX sinh kY) / sinh kd:
    # divergence-free (every particle keeps its still-water volume dx²), tangent to the
    # walls and the bottom, and equal to the surface elevation A cos kX on the surface
    A, d, L = 0.01, 0.5, 1.0
    k = math.pi / L
    X = np.array([[x, y] for x in np.linspace(0, L, 11) for y in np.linspace(0, d, 6)])
    xi = standing_wave.displacement(X, d=d, A=A, L=L)
    e = 1e-6
    div = sum((standing_wave.displacement(X + e * np.eye(2)[c], d=d, A=A, L=L)[:, c]
               - standing_wave.displacement(X - e * np.eye(2)[c], d=d, A=A, L=L)[:, c])
              / (2 * e) for c in range(2))
    assert np.max(np.abs(div)) <= 1e-8 * A * k
    walls = (X[:, 0] == 0) | (X[:, 0] == L)
    assert np.max(np.abs(xi[walls, 0])) <= 1e-15 and np.max(np.abs(xi[X[:, 1] == 0, 1])) == 0
    top = X[:, 1] == d
    assert np.allclose(xi[top, 1], A * np.cos(k * X[top, 0]), rtol=0, atol=1e-15)
    # the built fluid: equal volumes m/ρ = dx², at rest, the lattice moved by ξ
    nx = 40
    cfg = configure("standing_wave", overrides={"nx": nx})[1]
    setup = standing_wave.build(cfg)
    st, dx = setup.state, d / nx
    nf = st.n_fluid
    assert np.allclose(st.m[:nf] / st.rho[:nf], dx * dx, rtol=1e-14, atol=0)
    assert not np.any(st.u[:nf])
    # the top particle of each column, though the columns lean (ξ_x up to A coth kd =
    # 3.3 dx at the top): one per column, the top row of the still lattice moved by ξ
    A = cfg["A"]
    mk = standing_wave.top_particles(st.x, np.arange(nf), dx)
    X = np.stack([(np.arange(round(L / dx)) + 0.5) * dx, np.full(round(L / dx), d - 0.5 * dx)],
                 axis=1)
    assert np.allclose(st.x[mk], X + standing_wave.displacement(X, d=d, A=A, L=L), rtol=0,
                       atol=1e-12)
