"""The converged cavity reference (sphsim/data/cavity_fd_re*.csv) and the primary score.

The reference files are what their script computes (the finite-difference solver re-run on
coarse grids lands on them within its own remainder, at second order); the full profiles and
the Ghia-point files agree; the score (:func:`cavity_reference.fluid_score`) equals a plain
independent implementation on a real run, vanishes on the reference itself and returns a
known offset.
"""
import csv
import importlib
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from sphsim.cases import cavity_reference as cr
from sphsim.io import open_result
from sphsim.runner import run_case

REPO = Path(__file__).resolve().parents[1]


def _fd_script():
    """validation/reference/cavity_fd.py, the finite-difference solver (needs SciPy)."""
    # an importable module (not exec'd from a spec): Numba's cache=True finds its functions
    # again by module name in the next process
    sys.path.insert(0, str(REPO / "validation" / "reference"))
    try:
        return importlib.import_module("cavity_fd")
    finally:
        sys.path.pop(0)


def _csv(name):
    text = resources.files("sphsim.data").joinpath(name).read_text()
    head = [line for line in text.splitlines() if line.startswith("#")]
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    return head, rows


def _ghia(re):
    out = {}
    for name, comp, coord in (("ghia1982_u_vertical_centreline.csv", "u", "y"),
                              ("ghia1982_v_horizontal_centreline.csv", "v", "x")):
        _, rows = _csv(name)
        out[comp] = {float(r[coord]): float(r[f"Re{re}"]) for r in rows}
    return out


def test_converged_reference_is_at_ghias_points_and_reproducible():
    """The packaged converged solution at Re = 100 is what its script computes: the
    script's 64² and 128² grids (Newton), Richardson-extrapolated at order 2, land on the
    profile within the 128² → 256² step's own remainder (1e-4; the 256 → 512 one is 4×
    smaller), and the two grids' errors against it fall by 4 (second order); the 128²
    solution is a steady state of the time-dependent equations, evaluated by the loops of
    an independent kernel (its max |dω/dt| is round-off) — a file that was edited, or a
    solver that changed, fails."""
    fd = _fd_script()
    psi, om = fd.steady(64, 100.0, tol=1e-9, log=lambda s: None)
    lines = {64: fd.centrelines(psi)}
    psi, om = fd.steady(128, 100.0, fd.refine(psi), om0=fd.refine(om), tol=1e-9,
                        log=lambda s: None)
    lines[128] = fd.centrelines(psi)
    rate = np.zeros_like(om)
    om2 = om.copy()
    fd.wall_vorticity(psi, om2, 1 / 128, 1.0)
    assert np.array_equal(om2[1:-1, :], om[1:-1, :]) and np.array_equal(om2[:, 1:-1],
                                                                        om[:, 1:-1])
    assert fd.vorticity_rate(psi, om2, 1 / 128, 0.01, rate) < 1e-8
    lap = (psi[2:, 1:-1] + psi[:-2, 1:-1] + psi[1:-1, 2:] + psi[1:-1, :-2]
           - 4 * psi[1:-1, 1:-1]) * 128 ** 2
    assert np.abs(lap + om[1:-1, 1:-1]).max() < 1e-8
    ghia = _ghia(100)
    for comp, (s_ref, ref) in zip((0, 1), cr.profile(100)):
        assert len(s_ref) == 257 and np.allclose(np.diff(s_ref), 1 / 256, rtol=0, atol=1e-8)
        # every one of Ghia's points is a node of the reference
        pts = np.array(sorted(ghia["uv"[comp]]))
        assert np.abs(np.rint(pts * 128) / 128 - pts).max() < 6e-4
        f = {n: lines[n][comp] for n in lines}
        ref64 = ref[::4]                                  # the reference at the 64² nodes
        e64, e128 = f[64] - ref64, f[128][::2] - ref64
        ext = f[128][::2] + (f[128][::2] - f[64]) / 3
        assert np.max(np.abs(ext - ref64)) < 1e-4, np.max(np.abs(ext - ref64))
        ratio = np.sqrt(np.mean(e64 ** 2) / np.mean(e128 ** 2))
        assert 3.5 < ratio < 4.5, ratio


@pytest.mark.parametrize("re", cr.REYNOLDS)
def test_profiles_agree_with_the_ghia_point_files(re):
    """cavity_fd_re<Re>.csv (Ghia's points, the lead's format) is the profile file at those
    points, to the 6 printed decimals; both name the same grids (at least 128, 256, 512) and
    the Ghia column is Ghia's table; the walls carry their boundary values."""
    head_p, prof = _csv(f"cavity_fd_re{re}_profile.csv")
    head_g, pts = _csv(f"cavity_fd_re{re}.csv")
    assert head_p[0].split("grids")[1].split("]")[0] == head_g[0].split("grids")[1].split("]")[0]
    grids = [int(g) for g in head_p[0].split("grids [")[1].split("]")[0].split(",")]
    assert grids[0] >= 128 and grids[1] == 2 * grids[0] and grids[2] == 2 * grids[1]
    assert any("--re " + str(re) in line for line in head_p)
    by_s = {(r["component"], round(float(r["s"]), 6)): r for r in prof}
    ghia = _ghia(re)
    g1, g2 = f"N{grids[1]}", f"N{grids[2]}"
    assert len(pts) == 30
    for r in pts:
        s = float(r["s"])
        k = round(s * grids[1])
        assert abs(k / grids[1] - s) < 6e-4
        p = by_s[(r["component"], round(k / grids[1], 6))]
        for key in ("converged", g1, g2):
            assert abs(float(r[key]) - float(p[key])) <= 6e-7, (re, s, key)
        if r["observed_order"] != "nan":
            assert abs(float(r["observed_order"]) - float(p["observed_order"])) <= 6e-5
        assert float(r["ghia"]) == ghia[r["component"]][s]
    (y, u), (x, v) = cr.profile(re)
    assert (u[0], u[-1], v[0], v[-1]) == (0.0, 1.0, 0.0, 0.0)
    conv = np.array([float(r["converged"]) for r in prof])
    assert np.array_equal(np.concatenate([u, v]), conv)


def test_cubic_is_exact_on_cubics_and_at_the_nodes():
    """The local cubic reproduces any cubic to round-off (every interval, ends included) and
    returns the node values at the nodes."""
    s_nodes = np.arange(257) / 256
    c = (0.3, -1.2, 2.5, -0.7)
    f = np.polyval(c, s_nodes)
    s = np.linspace(0, 1, 2001)
    assert np.abs(cr.cubic(f, s) - np.polyval(c, s)).max() < 1e-13
    assert np.array_equal(cr.cubic(f, s_nodes), f)
    (y, u), _ = cr.profile(1000)
    assert np.array_equal(cr.u_ref(1000, y), u)


@pytest.mark.parametrize("re", cr.REYNOLDS)
def test_cubic_interpolation_error_is_as_documented(re):
    """The local cubic through every other node (h = 1/128) predicts the rest to e; at the
    packaged spacing (h⁴: e / 16) that is within the module's stated bound, 1.3e-5 U."""
    for s, f in cr.profile(re):
        e = np.abs(cr.cubic(f[::2], s[1::2]) - f[1::2]).max()
        assert 0 < e / 16 < 1.3e-5, (re, e / 16)


def _independent_score(frames, re, dx):
    """The primary score by another route: bins by np.digitize, sums by np.bincount, the
    reference at each particle by its own cubic fit (np.polyfit through the four nearest
    nodes)."""
    nbin = int(round(1 / dx))
    edges = np.arange(1, nbin) / nbin
    out = {}
    for comp, (s_nodes, f_nodes) in zip("uv", cr.profile(re)):
        across = 0 if comp == "u" else 1
        tot, cnt = np.zeros(nbin), np.zeros(nbin)
        for fr in frames:
            pos, vel, kind = fr["position"], fr["velocity"], fr["kind"]
            sel = (kind == 0) & (np.abs(pos[:, across] - 0.5) < 0.75 * dx)
            s = pos[sel, 1 - across]
            refv = []
            for si in s:
                k0 = min(max(int(np.searchsorted(s_nodes, si)) - 2, 0), len(s_nodes) - 4)
                sl = slice(k0, k0 + 4)
                refv.append(np.polyval(np.polyfit(s_nodes[sl] - si, f_nodes[sl], 3), 0.0))
            err = vel[sel, across] - np.array(refv)
            b = np.digitize(s, edges)
            tot += np.bincount(b, weights=err, minlength=nbin)
            cnt += np.bincount(b, minlength=nbin)
        out[f"count_{comp}"] = cnt
        mean = tot[cnt > 0] / cnt[cnt > 0]
        out[f"rms_{comp}"] = np.sqrt(np.mean(mean ** 2))
        out[f"max_{comp}"] = np.abs(mean).max()
    return out


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cavity_ref") / "nx20"
    run_case("cavity", out, overrides={"nx": 20, "output_interval": 0.1}, t_end=0.5,
             overwrite=True, progress=False)
    return open_result(out)


def test_score_of_a_run_equals_an_independent_implementation(tiny_run):
    res = tiny_run
    frames = [res.frame(i) for i in range(res.n_frames)]
    dx = float(res.attrs["dx"])
    assert len(frames) >= 5
    got = cr.fluid_score(frames, 100, dx)
    ref = _independent_score(frames, 100, dx)
    for key in ("rms_u", "max_u", "rms_v", "max_v"):
        assert abs(got[key] - ref[key]) < 1e-12, (key, got[key], ref[key])
        assert got[key] > 1e-3            # a young flow at nx = 20 is far from steady
        assert np.array_equal(got["profiles"][key[-1]]["count"], ref[f"count_{key[-1]}"])
    # nx = 20: the columns x = 0.475 and 0.525 are in the band, 2 particles a bin at t = 0
    assert np.all(cr.fluid_score(frames[:1], 100, dx)["profiles"]["u"]["count"] == 2)
    last2 = cr.fluid_score(frames, 100, dx, window_frames=2)
    ref2 = _independent_score(frames[-2:], 100, dx)
    assert abs(last2["rms_u"] - ref2["rms_u"]) < 1e-12 and last2["n_frames"] == 2


def _synthetic(re, dx, rng, offset=(0.0, 0.0), interp="cubic"):
    """A frame whose fluid particles in both bands carry the reference (by the package's
    cubic, or linear between the nodes) plus ``offset``; fluid distractors outside both
    bands and wall particles inside the u band carry nonsense."""
    n = 400
    (y, u), (x, v) = cr.profile(re)
    f = {"cubic": cr.cubic, "linear": lambda nodes, s: np.interp(s, y, nodes)}[interp]
    s_u, s_v = rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    off = rng.uniform(-0.749, 0.749, (2, n)) * dx
    pos = np.concatenate([np.c_[0.5 + off[0], s_u], np.c_[s_v, 0.5 + off[1]],
                          0.5 + rng.choice([-1, 1], (n, 2)) * rng.uniform(0.76 * dx, 0.45,
                                                                         (n, 2)),
                          np.c_[0.5 + off[0][:50], s_u[:50]]])
    band = pos[:2 * n]         # both components right: a particle can be in both bands
    vel = np.concatenate([np.c_[f(u, band[:, 1]) + offset[0], f(v, band[:, 0]) + offset[1]],
                          rng.normal(size=(n + 50, 2)) + 5])
    kind = np.r_[np.zeros(3 * n, dtype=np.int8), np.ones(50, dtype=np.int8)]
    return {"position": pos, "velocity": vel, "kind": kind}


@pytest.mark.parametrize("re", cr.REYNOLDS)
def test_reference_scores_zero_and_an_offset_scores_itself(re):
    rng = np.random.default_rng(re)
    dx = 0.02
    sc = cr.fluid_score([_synthetic(re, dx, rng) for _ in range(3)], re, dx)
    assert max(sc[k] for k in ("rms_u", "max_u", "rms_v", "max_v")) < 1e-14
    # the reference by linear interpolation: the score is the interpolants' difference,
    # within linear's error bound h² max|f''| / 8 (h = 1/256, f'' from second differences)
    sc = cr.fluid_score([_synthetic(re, dx, rng, interp="linear")], re, dx)
    for comp, (_, f) in zip("uv", cr.profile(re)):
        bound = np.abs(np.diff(f, 2)).max() / 8 * 1.1      # 10 %: f'' between the nodes
        assert 0 < sc[f"max_{comp}"] < bound, (comp, sc[f"max_{comp}"], bound)
    d = (0.0123, -0.0456)
    frames = [_synthetic(re, dx, rng, offset=d), _synthetic(re, dx, rng, offset=d)]
    sc = cr.fluid_score(frames, re, dx)
    for comp, delta in zip("uv", d):
        assert abs(sc[f"rms_{comp}"] - abs(delta)) < 1e-13
        assert abs(sc[f"max_{comp}"] - abs(delta)) < 1e-13
        assert np.all(sc["profiles"][comp]["count"] > 0)
    frames[1] = _synthetic(re, dx, rng, offset=(3 * d[0], 3 * d[1]))
    sc = cr.fluid_score(frames, re, dx, window_frames=1)
    assert abs(sc["rms_u"] - 3 * abs(d[0])) < 1e-13 and sc["n_frames"] == 1


def test_bad_input():
    with pytest.raises(ValueError):
        cr.profile(250)
    with pytest.raises(ValueError):
        cr.fluid_score([], 100, 0.05)
