"""The lid-driven cavity at CI size: a coarse run (nx = 20) through the whole pipeline.

What a developed cavity flow must show even at this resolution: one primary vortex, turning
clockwise (the lid's sense, lid moving in +x at y = 1), its centre near Ghia et al.'s
(0.617, 0.734) at Re = 100; no fluid particle leaves the cavity; and the validation step
(centrelines against Ghia, CSV and PNG) runs end to end on the result. The accuracy itself
(RMS errors at nx = 50 and 100) is measured by ``sphsim validate cavity``, not here.
"""
import csv

import numpy as np
import pytest

from sphsim.cases import cavity
from sphsim.io import open_result
from sphsim.runner import run_case
from sphsim.state import Kind


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cavity") / "re100_nx20"
    run_case("cavity", out, overrides={"nx": 20, "re": 100.0, "output_interval": 0.5},
             t_end=4.0, overwrite=True, progress=False)
    return out


def test_primary_vortex_clockwise_near_ghia_centre(coarse_run):
    res = open_result(coarse_run)
    h = float(res.attrs["h"])
    kernel = res.attrs["config"]["kernel"]
    last = res.frame(res.n_frames - 1)
    assert last["time"] >= 4.0 - 1e-9
    # developed: the vortex has settled over the last frames
    for i in range(res.n_frames - 3, res.n_frames):
        (xc, yc), sense = cavity.primary_vortex(res.frame(i), h=h, kernel=kernel)
        assert sense == -1  # clockwise, as the lid drives it
        assert abs(xc - 0.6) < 0.1 and abs(yc - 0.75) < 0.07, (xc, yc)


def test_no_particle_leaves_the_cavity(coarse_run):
    res = open_result(coarse_run)
    for i in range(res.n_frames):
        f = res.frame(i)
        x = f["position"][f["kind"] == Kind.FLUID]
        assert np.all(np.isfinite(x))
        assert x.min() > 0.0 and x.max() < 1.0, (f["time"], x.min(), x.max())


def _farthest_past_the_walls(out):
    """The largest distance any fluid particle of any frame lies beyond the wall lines of
    the unit square (negative: every particle inside, by that much at least)."""
    res = open_result(out)
    worst = -np.inf
    for i in range(res.n_frames):
        f = res.frame(i)
        x = f["position"][f["kind"] == Kind.FLUID]
        worst = max(worst, float(np.max(np.concatenate([-x.ravel(), x.ravel() - 1.0]))))
    return worst


def test_the_backstop_holds_the_fluid_inside_at_h_2dx(tmp_path):
    """At h = 2 dx (the default) the Adami walls alone let the fluid past the wall line at
    the stagnation corner under the lid's downstream end; with the Lennard-Jones backstop
    (the default) every fluid particle of every frame stays inside. Frames every 0.05 s
    to t = 2, nx = 20."""
    dx = 1.0 / 20
    past = {}
    for backstop in (True, False):
        out = tmp_path / f"backstop_{backstop}"
        run_case("cavity", out, overrides={"nx": 20, "output_interval": 0.05,
                                           "wall_backstop": backstop},
                 t_end=2.0, overwrite=True, progress=False)
        past[backstop] = _farthest_past_the_walls(out) / dx
    assert past[True] < 0.0, past
    assert past[False] > 0.0, past


def test_validation_writes_centrelines_and_plot(coarse_run, capsys):
    c = cavity.write_validation(coarse_run, re=100.0)
    assert "RMS error" in capsys.readouterr().out
    with open(coarse_run / "centreline.csv") as f:
        rows = list(csv.reader(line for line in f if not line.startswith("#")))
    assert rows[0] == ["s", "u_at_x0.5_y=s", "v_at_y0.5_x=s", "u_fluid_only",
                       "v_fluid_only"] and len(rows) == 102
    vals = np.array(rows[1:], dtype=float)
    assert np.all(np.isfinite(vals))
    assert vals[:, 1].min() < -0.1  # the return flow under the vortex centre
    png = coarse_run / "cavity_re100.png"
    assert png.exists() and png.stat().st_size > 10_000
    # a coarse, short run is far from the nx = 50 targets but must be in their neighbourhood
    assert c["rms_u"] < 0.1 and c["rms_v"] < 0.05
    assert c["fluid_only"]["rms_u"] < 0.1 and c["fluid_only"]["rms_v"] < 0.05
    # at the lid the walls (at U) pull the estimate up to the boundary condition
    assert c["u_line"][-1] > c["fluid_only"]["u_line"][-1]


def test_frames_are_dense_over_the_averaging_window(coarse_run):
    # every 0.5 s before the last second, every 0.01 s within it (average_interval): the
    # validation's time mean then resolves the acoustic oscillation instead of aliasing it
    res = open_result(coarse_run)
    t = np.asarray(res.times)
    dt = 4.0 / res.attrs["run"]["steps"]   # a frame is written at the first step past its time
    coarse = t[t < 3.0 - 0.005]
    assert np.all(np.abs(np.diff(coarse) - 0.5) <= dt + 1e-12), coarse
    w = cavity.window_frames(res)
    tw = t[w]
    assert abs(tw[0] - 3.0) <= dt and abs(tw[-1] - 4.0) <= dt, (tw[0], tw[-1])
    assert len(w) == 101
    assert np.all(np.abs(np.diff(tw) - 0.01) <= dt + 1e-12)
    # with average_interval = 0 the run keeps output_interval alone
    assert cavity.final_output({"average_interval": 0.0, "average_window": 1.0,
                                "output_interval": 0.5}) is None


def test_every_time_with_a_fine_window_counts_both_schedules():
    from types import SimpleNamespace
    from sphsim.simulation import EveryTime
    sched = EveryTime(0.5, fine=(3.0, 0.1))
    sim = SimpleNamespace(state=SimpleNamespace(time=0.0))
    sched.start(sim)
    due = []
    for i in range(1, 4001):   # steps of 1 ms to t = 4
        sim.state.time = i * 1e-3
        if sched.due(sim):
            due.append(round(sim.state.time, 6))
    assert due == [0.5, 1.0, 1.5, 2.0, 2.5] + [round(3.0 + 0.1 * k, 6) for k in range(11)]


class _Sim:
    def __init__(self, t, ke):
        from types import SimpleNamespace
        self.state = SimpleNamespace(time=t, ke=ke)


def test_steady_criterion_needs_the_whole_window_flat(monkeypatch):
    # a drifting kinetic energy that returns by chance to its value one window back is not
    # steady (Re = 1000, nx = 50 stopped so at t = 26.6 while still spinning up)
    monkeypatch.setattr(cavity, "kinetic_energy", lambda s: s.ke)
    crit = cavity.SteadyKE(window=1.0, tol=1e-4)
    wobble = [1.0, 1.01, 1.02, 1.01, 1.0]  # KE(t) == KE(t - 1) at t = 1.0
    assert all(crit(_Sim(0.25 * i, k)) is None for i, k in enumerate(wobble))
    crit = cavity.SteadyKE(window=1.0, tol=1e-4)
    flat = [1.2, 1.0, 1.0, 1.0, 1.0, 1.0]
    out = [crit(_Sim(0.25 * i, k)) for i, k in enumerate(flat)]
    assert out[:5] == [None] * 5 and out[5].startswith("steady")


def _natural_spline(xk, yk, xq):
    """Natural cubic spline through (xk, yk) (increasing xk), evaluated at xq."""
    n, h = len(xk), np.diff(xk)
    A, b = np.zeros((n, n)), np.zeros(n)
    A[0, 0] = A[-1, -1] = 1.0
    for i in range(1, n - 1):
        A[i, i - 1], A[i, i], A[i, i + 1] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
        b[i] = 3 * ((yk[i + 1] - yk[i]) / h[i] - (yk[i] - yk[i - 1]) / h[i - 1])
    c = np.linalg.solve(A, b)
    i = np.clip(np.searchsorted(xk, xq) - 1, 0, n - 2)
    t = xq - xk[i]
    slope = (yk[i + 1] - yk[i]) / h[i] - h[i] * (2 * c[i] + c[i + 1]) / 3
    return yk[i] + slope * t + c[i] * t ** 2 + (c[i + 1] - c[i]) / (3 * h[i]) * t ** 3


def test_ghia_re400_v_at_x09063_disagrees_with_ghias_own_profile():
    """The Re = 400 target's one outlier is in the reference itself: a spline through
    Ghia's other 16 v points predicts −0.376 at x = 0.9063, where Ghia print −0.23827 (the
    simulation: −0.370). The same leave-one-out test reproduces Ghia's value at that point
    to 0.0003 at Re = 100 and 0.013 at Re = 1000 (docs/cavity_validation.md)."""
    miss = {}
    for re in (100, 400, 1000):
        _, (x, v) = cavity.ghia(re)
        k = np.isclose(x, 0.9063)
        assert k.sum() == 1
        miss[re] = float(_natural_spline(x[~k], v[~k], x[k])[0] - v[k][0])
    assert abs(miss[100]) < 0.001 and abs(miss[1000]) < 0.02, miss
    assert miss[400] < -0.13, miss     # −0.376 against −0.238


def test_ghia_deviates_from_the_converged_solution():
    """Ghia's 129² table is itself 0.0025 U (u) and 0.0051 U (v) RMS from the converged
    solution at its own points at Re = 100 (the script's own 128² grid: 0.0005 / 0.0006) —
    the size of the literature column's own error; at
    Re = 400 its v at x = 0.9063 is −0.238 where the solution is −0.390 (the leave-one-out
    spline above: −0.376), 0.0032 RMS over the other 14 points."""
    (yc, uc), (xc, vc) = cavity.converged(100)
    (yg, ug), (xg, vg) = cavity.ghia(100)
    du = ug[1:-1] - uc
    dv = vg[1:-1] - vc
    assert 0.002 < np.sqrt(np.mean(du ** 2)) < 0.003
    assert 0.0045 < np.sqrt(np.mean(dv ** 2)) < 0.0055
    assert dv[np.argmin(vc)] > 0.007            # Ghia's v minimum is 0.008 too shallow
    (_, _), (xc, vc) = cavity.converged(400)
    (_, _), (xg, vg) = cavity.ghia(400)
    dv = vg[1:-1] - vc
    k = np.isclose(xc, 0.9063)
    assert vc[k][0] < -0.38 and dv[k][0] > 0.14
    assert np.sqrt(np.mean(dv[~k] ** 2)) < 0.004


def test_observed_order_from_the_coarser_runs_kept_rows(tmp_path):
    """The nx = 100 row reads the nx = 50 run's kept primary score beside it and reports
    p = log2(e_50 / e_100) for u and v; without a coarser run's rows, nothing."""
    import json
    from sphsim.validation import ROWS_FILE
    cfg = {"nx": 100, "wall": "adami", "t_end": 10.0}
    here = tmp_path / "cavity_re100_nx100"
    assert cavity._observed_order(here, 100.0, cfg, {"rms_u": 0.001, "rms_v": 0.002}) == ""
    (tmp_path / "cavity_re100").mkdir()
    (tmp_path / "cavity_re100" / ROWS_FILE).write_text(json.dumps(
        {"rows": [{"rms_u": 0.004, "rms_v": 0.004}]}))
    got = cavity._observed_order(here, 100.0, cfg, {"rms_u": 0.001, "rms_v": 0.002})
    assert got == "; observed order 2.00 / 1.00 from nx = 50"
    assert cavity._observed_order(here, 400.0, cfg, {"rms_u": 0.001, "rms_v": 0.002}) == ""


def test_corner_sound_speed_from_the_stokes_corner_flow():
    """The corner pressure behind the sound speed: Taylor's scraper in a 90° corner,
    ψ = r f(θ), f = A sin θ + C θ sin θ + D θ cos θ, satisfies the walls' conditions
    (f(0) = 0, f'(0) = −U on the moving wall, f = f' = 0 on the fixed one), and its
    pressure μ |f' + f'''| / r peaks at 2.54 μ U / r, 3.59 μ U / dx at r = dx/√2."""
    U, mu = 1.0, 1.0
    D = U / (np.pi ** 2 / 4 - 1)
    C = np.pi / 2 * D
    A = -np.pi / 2 * C
    th = np.linspace(0.0, np.pi / 2, 20001)
    f = A * np.sin(th) + C * th * np.sin(th) + D * th * np.cos(th)
    df = np.gradient(f, th, edge_order=2)
    d3f = np.gradient(np.gradient(df, th, edge_order=2), th, edge_order=2)
    assert abs(f[0]) < 1e-12 and abs(f[-1]) < 1e-12
    assert df[0] == pytest.approx(-U, abs=1e-6) and abs(df[-1]) < 1e-6
    peak = np.max(np.abs(df + d3f)[100:-100]) * mu          # × U / r
    assert peak == pytest.approx(2.54, abs=0.005)
    dx = 0.005
    c0 = cavity.corner_sound_speed(0.01, U, dx)              # Re = 100, nx = 200
    p_nearest = peak * 0.01 * U / (dx / np.sqrt(2))
    assert p_nearest / c0 ** 2 == pytest.approx(cavity.CORNER_DENSITY, rel=0.01)


@pytest.mark.parametrize("re,nx,c0", [(100, 50, 10.0), (100, 200, 15.47), (1000, 200, 10.0)])
def test_cavity_sound_speed_is_10U_or_the_corners(re, nx, c0):
    from sphsim.runner import configure
    mod, cfg = configure("cavity", overrides={"nx": nx, "re": float(re)})
    s = mod.build(cfg)
    assert s.model.eos.c0 == pytest.approx(c0, abs=0.005)
