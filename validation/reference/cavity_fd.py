"""The converged lid-driven cavity: steady incompressible flow by finite differences.

An independent reference for sphsim's cavity (and a check of Ghia, Ghia & Shin 1982, whose
table is printed to five digits from a 129 × 129 grid): streamfunction–vorticity,
second-order central differences on N × N uniform grids, Thom's wall vorticity, u = ψ_y,
v = −ψ_x, lid speed U = 1 on y = 1, ν = 1/Re. The discrete steady equations at the (N−1)²
interior nodes,

    ∇²ψ + ω = 0,     ν ∇²ω − u ω_x − v ω_y = 0     (5-point ∇², central first derivatives),

with ω on the walls from Thom's formula (ω_wall = −2 (ψ_adjacent + h U_wall) / h², ψ = 0
there) are solved by Newton's method: the Jacobian is assembled exactly (sparse, 2 unknowns
a node) and each step is a sparse LU solve (SuperLU, COLAMD ordering). Each grid starts from
the next coarser grid's solution (bilinear), the coarsest from a continuation in Re; Newton
stops when both residuals are below ``--tol`` (1e-9; max |dω/dt| of the time-dependent
equations, in units of U and L). The solution is that of a march of the vorticity equation
to its steady state (the previous version of this script), without the march.

The centreline velocities (u(y) at x = ½, v(x) at y = ½, central differences of ψ at the
nodes) from three grids N, 2N, 4N give the observed order of convergence at the coarsest
grid's nodes, and are Richardson-extrapolated at the scheme's order 2 from the two finest at
the finer-but-one grid's nodes (spacing 1/256 for grids 128, 256, 512; every one of Ghia's
points, x = i/128, is a node). The extrema of the extrapolated profiles (cubic spline) are
printed beside Botella & Peyret (1998), Computers & Fluids 27:421 (Chebyshev collocation).

SciPy (sparse LU) besides NumPy and Numba; not part of the package. From the repository
root (grids 128, 256, 512: 2.3 to 3 min of CPU per Re, 1.9 GB; the 512² grid is most of it):

    PYTHONPATH=src .venv/bin/python validation/reference/cavity_fd.py --re 1000
    PYTHONPATH=src .venv/bin/python validation/reference/cavity_fd.py --re 1000 --report-only

writes ``src/sphsim/data/cavity_fd_re<Re>.csv`` (at Ghia's interior points, Ghia beside)
and ``src/sphsim/data/cavity_fd_re<Re>_profile.csv`` (both centrelines at every node of the
finer-but-one grid), each headed by how it was made; ``--report-only`` prints the orders,
extrema and errors again from the profile file.
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

# sphsim before Numba compiles anything (it sets the vector width); its interpolation
from sphsim.cases.cavity_reference import cubic
from numba import njit  # noqa: E402

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "src" / "sphsim" / "data"   # the package's reference data

# Botella & Peyret (1998), Computers & Fluids 27:421-433, Chebyshev collocation: the
# centreline extrema (value, position) of u(y) on x = ½ and v(x) on y = ½
BOTELLA_PEYRET = {
    100: {"u_min": (-0.2140424, 0.4581), "v_max": (0.1795728, 0.2370),
          "v_min": (-0.2538030, 0.8104)},
    1000: {"u_min": (-0.3885698, 0.1717), "v_max": (0.3769447, 0.1578),
           "v_min": (-0.5270771, 0.9092)},
}


def log_print(s: str) -> None:
    print(s, flush=True)


# ---------------------------------------------------------------- the discrete equations

def fields(x: np.ndarray, n: int, lid: float = 1.0):
    """ψ and ω on all (n+1)² nodes from the unknowns x (ψ, ω interleaved at each interior
    node, node (i, j) → 2 ((i−1)(n−1) + j−1)); wall ω by Thom, corners 0 (unused)."""
    m, h = n - 1, 1.0 / n
    psi = np.zeros((n + 1, n + 1))
    om = np.zeros((n + 1, n + 1))
    psi[1:-1, 1:-1] = x[0::2].reshape(m, m)
    om[1:-1, 1:-1] = x[1::2].reshape(m, m)
    om[1:-1, 0] = -2.0 * psi[1:-1, 1] / h ** 2
    om[1:-1, n] = -2.0 * (psi[1:-1, n - 1] + h * lid) / h ** 2
    om[0, 1:-1] = -2.0 * psi[1, 1:-1] / h ** 2
    om[n, 1:-1] = -2.0 * psi[n - 1, 1:-1] / h ** 2
    return psi, om


def unknowns(psi: np.ndarray, om: np.ndarray) -> np.ndarray:
    """The inverse of :func:`fields` on the interior nodes."""
    x = np.empty(2 * (psi.shape[0] - 2) ** 2)
    x[0::2] = psi[1:-1, 1:-1].ravel()
    x[1::2] = om[1:-1, 1:-1].ravel()
    return x


def residual(x: np.ndarray, n: int, nu: float):
    """The two residuals (interleaved like x) and u, v, ω_x, ω_y at the interior nodes."""
    h = 1.0 / n
    psi, om = fields(x, n)
    c = np.s_[1:-1, 1:-1]

    def lap(a):
        return (a[2:, 1:-1] + a[:-2, 1:-1] + a[1:-1, 2:] + a[1:-1, :-2] - 4.0 * a[c]) / h ** 2

    u = (psi[1:-1, 2:] - psi[1:-1, :-2]) / (2 * h)
    v = -(psi[2:, 1:-1] - psi[:-2, 1:-1]) / (2 * h)
    wx = (om[2:, 1:-1] - om[:-2, 1:-1]) / (2 * h)
    wy = (om[1:-1, 2:] - om[1:-1, :-2]) / (2 * h)
    f = np.empty_like(x)
    f[0::2] = (lap(psi) + om[c]).ravel()
    f[1::2] = (nu * lap(om) - u * wx - v * wy).ravel()
    return f, (u, v, wx, wy)


def jacobian(n: int, nu: float, aux) -> sp.csc_matrix:
    """∂residual/∂x, exact (sparse CSC). A wall neighbour's ω is Thom's −2 ψ_c / h² of the
    node itself, so it adds to the node's own ∂/∂ψ."""
    m, h = n - 1, 1.0 / n
    h2 = h * h
    u, v, wx, wy = aux
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    node = i * m + j
    rows, cols, vals = [], [], []

    def add(r, c, val, mask=None):
        val = np.broadcast_to(val, r.shape)
        if mask is not None:
            r, c, val = r[mask], c[mask], val[mask]
        rows.append(r.ravel())
        cols.append(c.ravel())
        vals.append(np.asarray(val, dtype=float).ravel())

    p, w = 2 * node, 2 * node + 1
    add(p, p, -4.0 / h2)
    add(p, w, 1.0)
    add(w, w, -4.0 * nu / h2)
    own_psi = np.zeros((m, m))
    for di, dj, d_om, d_psi in ((1, 0, nu / h2 - u / (2 * h), wy / (2 * h)),
                                (-1, 0, nu / h2 + u / (2 * h), -wy / (2 * h)),
                                (0, 1, nu / h2 - v / (2 * h), -wx / (2 * h)),
                                (0, -1, nu / h2 + v / (2 * h), wx / (2 * h))):
        ii, jj = i + di, j + dj
        inside = (ii >= 0) & (ii < m) & (jj >= 0) & (jj < m)
        nb = np.clip(ii, 0, m - 1) * m + np.clip(jj, 0, m - 1)
        add(p, 2 * nb, 1.0 / h2, inside)
        add(w, 2 * nb + 1, d_om, inside)
        add(w, 2 * nb, d_psi, inside)
        own_psi += np.where(inside, 0.0, d_om * (-2.0 / h2))
    add(w, p, own_psi)
    size = 2 * m * m
    return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(size, size))


def newton(n: int, re: float, x: np.ndarray, tol: float, log=log_print, max_iter=30):
    """Newton's method with backtracking on max |residual|; returns x and the step count."""
    nu = 1.0 / re
    f, aux = residual(x, n, nu)
    r = np.abs(f).max()
    t0 = time.perf_counter()
    for it in range(max_iter):
        if r < tol:
            return x, it
        lu = spla.splu(jacobian(n, nu, aux), permc_spec="COLAMD")
        dx = lu.solve(-f)
        del lu
        lam = 1.0
        while True:
            xn = x + lam * dx
            fn, auxn = residual(xn, n, nu)
            rn = np.abs(fn).max()
            if rn < r or lam < 1e-3:
                break
            lam *= 0.5
        x, f, aux, r = xn, fn, auxn, rn
        log(f"    N = {n}, Re = {re:g}: Newton step {it + 1} (λ = {lam:g}), "
            f"max |residual| = {r:.2e} ({time.perf_counter() - t0:.0f} s)")
    raise SystemExit(f"N = {n}, Re = {re:g}: Newton did not converge (max |residual| {r:.2e})")


def steady(n: int, re: float, psi0=None, tol: float = 1e-9, log=log_print, om0=None):
    """The steady discrete solution on an n × n grid: ψ and ω of shape (n+1, n+1).

    Starts from (ψ0, ω0) (ω0 = −∇²ψ0 if omitted); without ψ0, from rest through a
    continuation in Re (100, then steps of at most 2.5×) on the same grid."""
    h = 1.0 / n
    t0 = time.perf_counter()
    if re * h >= 2.0:
        log(f"  N = {n}: cell Reynolds number U h / ν = {re * h:g} ≥ 2 under the lid: "
            f"central differences may wiggle there (the observed order will say)")
    if psi0 is None:
        x = np.zeros(2 * (n - 1) ** 2)
        ladder = [min(re, 100.0)]
        while ladder[-1] < re:
            ladder.append(min(re, 2.5 * ladder[-1]))
        for r in ladder[:-1]:
            x, _ = newton(n, r, x, tol, log)
    else:
        psi = np.asarray(psi0, dtype=float)
        if om0 is None:
            om0 = np.zeros_like(psi)
            om0[1:-1, 1:-1] = -(psi[2:, 1:-1] + psi[:-2, 1:-1] + psi[1:-1, 2:]
                                + psi[1:-1, :-2] - 4.0 * psi[1:-1, 1:-1]) / h ** 2
        x = unknowns(psi, np.asarray(om0, dtype=float))
    x, steps = newton(n, re, x, tol, log)
    log(f"  N = {n}, Re = {re:g}: steady, {steps} Newton steps, "
        f"{time.perf_counter() - t0:.0f} s")
    return fields(x, n)


# ------------------------------------------- an independent evaluation of the same equations

@njit(cache=True)
def wall_vorticity(psi, om, h, lid):
    """Thom's formula on the four walls (ψ = 0 there; ∂ψ/∂n from the wall's velocity);
    the lid (y = 1, j = N) moves at ``lid`` in +x; the corners are left at 0 (unused)."""
    n = psi.shape[0] - 1
    for i in range(1, n):
        om[i, 0] = -2.0 * psi[i, 1] / (h * h)
        om[i, n] = -2.0 * (psi[i, n - 1] + h * lid) / (h * h)
        om[0, i] = -2.0 * psi[1, i] / (h * h)
        om[n, i] = -2.0 * psi[n - 1, i] / (h * h)


@njit(cache=True)
def vorticity_rate(psi, om, h, nu, rate):
    """dω/dt = −u ω_x − v ω_y + ν ∇²ω at the interior nodes, central differences,
    u = ψ_y, v = −ψ_x (the time-dependent equation whose steady state is solved for).
    Returns max |rate|."""
    n = psi.shape[0] - 1
    r = 0.0
    inv2h = 0.5 / h
    invh2 = 1.0 / (h * h)
    for i in range(1, n):
        for j in range(1, n):
            u = (psi[i, j + 1] - psi[i, j - 1]) * inv2h
            v = -(psi[i + 1, j] - psi[i - 1, j]) * inv2h
            wx = (om[i + 1, j] - om[i - 1, j]) * inv2h
            wy = (om[i, j + 1] - om[i, j - 1]) * inv2h
            lap = (om[i + 1, j] + om[i - 1, j] + om[i, j + 1] + om[i, j - 1]
                   - 4.0 * om[i, j]) * invh2
            q = -u * wx - v * wy + nu * lap
            rate[i, j] = q
            if abs(q) > r:
                r = abs(q)
    return r


# ------------------------------------------------------------------------ post-processing

def refine(a: np.ndarray) -> np.ndarray:
    """A nodal field on the grid of half the spacing (bilinear): a starting guess only."""
    n = a.shape[0] - 1
    x = np.linspace(0, 1, n + 1)
    xf = np.linspace(0, 1, 2 * n + 1)
    tmp = np.array([np.interp(xf, x, row) for row in a])
    return np.array([np.interp(xf, x, col) for col in tmp.T]).T


def centrelines(psi: np.ndarray):
    """u(y) at x = ½ and v(x) at y = ½ at the nodes (central differences of ψ)."""
    n = psi.shape[0] - 1
    h = 1.0 / n
    m = n // 2
    u = np.empty(n + 1)
    v = np.empty(n + 1)
    u[1:-1] = (psi[m, 2:] - psi[m, :-2]) / (2 * h)
    v[1:-1] = -(psi[2:, m] - psi[:-2, m]) / (2 * h)
    u[0], u[-1] = 0.0, 1.0
    v[0], v[-1] = 0.0, 0.0
    return u, v


def solve_grids(re: float, grids, tol: float, log=log_print):
    """Centrelines on each grid (each started from the last), and the seconds each took."""
    lines, secs, state = {}, {}, None
    for n in grids:
        t0 = time.perf_counter()
        psi0, om0 = (None, None) if state is None else (refine(state[0]), refine(state[1]))
        state = steady(n, re, psi0, tol=tol, log=log, om0=om0)
        lines[n] = centrelines(state[0])
        secs[n] = time.perf_counter() - t0
    return lines, secs


def combine(lines: dict, grids):
    """Per component: s on the finer-but-one grid, the three grids' values there (NaN
    where not a node of the coarsest), the observed order (NaN likewise) and the order-2
    Richardson extrapolation of the two finest."""
    g0, g1, g2 = grids
    out = {}
    for comp in (0, 1):
        s = np.arange(g1 + 1) / g1
        f0 = np.full(g1 + 1, np.nan)
        f0[::g1 // g0] = lines[g0][comp]
        f1 = lines[g1][comp]
        f2 = lines[g2][comp][::g2 // g1]
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.log(np.abs((f1 - f0) / (f2 - f1))) / np.log(g2 / g1)
        p[[0, -1]] = np.nan                                  # boundary values: exact
        ext = f2 + (f2 - f1) / ((g2 / g1) ** 2 - 1)
        out["uv"[comp]] = dict(s=s, f0=f0, f1=f1, f2=f2, p=p, ext=ext)
    return out


def extremum(s, f, kind: str):
    """The extremum (value, position) of the cubic spline (not-a-knot) through (s, f)."""
    from scipy.interpolate import CubicSpline
    cs = CubicSpline(s, f)
    k = int(np.argmin(f) if kind == "min" else np.argmax(f))
    roots = cs.derivative().roots()
    roots = roots[(roots > s[max(k - 1, 0)]) & (roots < s[min(k + 1, len(s) - 1)])]
    cand = np.concatenate([roots, [s[k]]])
    vals = cs(cand)
    best = int(np.argmin(vals) if kind == "min" else np.argmax(vals))
    return float(vals[best]), float(cand[best])


def ghia_points(re: int):
    """Ghia's centreline tables at ``re`` from the package's copy: ((y, u), (x, v))."""
    out = []
    for name, coord in (("ghia1982_u_vertical_centreline.csv", "y"),
                        ("ghia1982_v_horizontal_centreline.csv", "x")):
        with open(DATA / name) as fh:
            rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
        c = np.array([float(r[coord]) for r in rows])
        o = np.argsort(c)
        out.append((c[o], np.array([float(r[f"Re{re}"]) for r in rows])[o]))
    return tuple(out)


def header(re, grids, tol, secs, what):
    """The # lines that say how a file was made."""
    orders = what.pop("orders")
    return (f"# lid-driven cavity Re = {re}: streamfunction-vorticity, 2nd-order central "
            f"differences, Thom's wall vorticity, U = 1, L = 1; steady discrete equations solved "
            f"by Newton (sparse LU) to max |residual| < {tol:g}, grids {list(grids)} "
            f"({', '.join(f'{n}: {secs[n]:.0f} s' for n in grids)} wall clock, one process on a "
            f"shared 2-core machine)\n"
            f"# converged = Richardson extrapolation (order 2) of N{grids[1]} and N{grids[2]}; "
            f"observed_order = log2((N{grids[1]} - N{grids[0]}) / (N{grids[2]} - N{grids[1]})) "
            f"at the nodes of N{grids[0]} (nan elsewhere); {orders}\n"
            f"# {what['rows']}\n"
            f"# computed by: python validation/reference/cavity_fd.py --re {re} --grids "
            f"{' '.join(map(str, grids))} --tol {tol:g} (sphsim repository)\n")


def write_files(re, grids, tol, secs, comb, out_dir: Path):
    """cavity_fd_re<Re>_profile.csv (every node of the finer-but-one grid) and
    cavity_fd_re<Re>.csv (Ghia's interior points, Ghia's value beside)."""
    g0, g1, g2 = grids
    p = np.concatenate([comb[c]["p"] for c in "uv"])
    orders = (f"observed orders at interior points: median {np.nanmedian(p):.3f}, "
              f"range {np.nanmin(p):.3f} to {np.nanmax(p):.3f}")
    prof = out_dir / f"cavity_fd_re{re}_profile.csv"
    with open(prof, "w", newline="") as fh:
        fh.write(header(re, grids, tol, secs, {"orders": orders, "rows": (
            f"rows: u(y) on x = 1/2 (component u, s = y) and v(x) on y = 1/2 (component v, "
            f"s = x) at every node s = k/{g1}, walls included (boundary values)")}))
        w = csv.writer(fh)
        w.writerow(["component", "s", "converged", f"N{g0}", f"N{g1}", f"N{g2}",
                    "observed_order"])
        for c in "uv":
            d = comb[c]
            for k in range(len(d["s"])):
                w.writerow([c, f"{d['s'][k]:.8f}"] + [
                    f"{d[key][k]:.9f}" for key in ("ext", "f0", "f1", "f2")]
                    + [f"{d['p'][k]:.4f}"])
    (yg, ug), (xg, vg) = ghia_points(re)
    pts = out_dir / f"cavity_fd_re{re}.csv"
    with open(pts, "w", newline="") as fh:
        fh.write(header(re, grids, tol, secs, {"orders": orders, "rows": (
            "rows: Ghia's interior points (x = i/128, printed by Ghia to 4 decimals); "
            "ghia = Ghia, Ghia & Shin (1982) at the same point")}))
        w = csv.writer(fh)
        w.writerow(["component", "s", "converged", f"N{g1}", f"N{g2}", "observed_order",
                    "ghia"])
        for c, s_pts, ref in (("u", yg, ug), ("v", xg, vg)):
            d = comb[c]
            for s, g in zip(s_pts[1:-1], ref[1:-1]):
                k = int(np.rint(s * g1))
                if abs(k / g1 - s) > 6e-4:
                    raise SystemExit(f"Ghia's point {s} is not a node of N = {g1}")
                w.writerow([c] + [f"{x:.6f}" for x in (s, d["ext"][k], d["f1"][k], d["f2"][k],
                                                      d["p"][k], g)])
    return prof, pts


def report(re, grids, comb):
    """Prints the observed orders, the extrema against Botella & Peyret, and Ghia's
    deviation from the extrapolated solution at Ghia's points."""
    for c in "uv":
        p = comb[c]["p"]
        print(f"  {c}: observed order at the {np.isfinite(p).sum()} interior nodes of "
              f"N = {grids[0]}: median {np.nanmedian(p):.3f}, 10-90 % "
              f"{np.nanpercentile(p, 10):.3f}-{np.nanpercentile(p, 90):.3f}, "
              f"range {np.nanmin(p):.3f}-{np.nanmax(p):.3f}")
        d = comb[c]
        two = d["f1"] + (d["f1"] - d["f0"]) / 3          # order 2 from the two coarsest
        print(f"     Richardson from N{grids[0]}, N{grids[1]} minus from N{grids[1]}, "
              f"N{grids[2]}: max {np.nanmax(np.abs(two - d['ext'])):.1e} (an upper estimate "
              f"of the latter's error)")
    print(f"  extrema (cubic spline through the extrapolated profile, s = k/{grids[1]}):")
    bp = BOTELLA_PEYRET.get(re, {})
    for key, c, kind in (("u_min", "u", "min"), ("v_max", "v", "max"), ("v_min", "v", "min")):
        d = comb[c]
        val, pos = extremum(d["s"], d["ext"], kind)
        on = {n: extremum(np.arange(len(f)) / (len(f) - 1), f, kind)[0]
              for n, f in ((grids[1], d["f1"]), (grids[2], d["f2"]))}
        line = (f"    {key}: {val:+.7f} at {pos:.5f} (N{grids[1]} {on[grids[1]]:+.7f}, "
                f"N{grids[2]} {on[grids[2]]:+.7f})")
        if key in bp:
            line += (f"; Botella & Peyret {bp[key][0]:+.7f} at {bp[key][1]:.4f}: "
                     f"difference {val - bp[key][0]:+.2e} at {pos - bp[key][1]:+.5f}")
        print(line)
    for c in "uv":
        f = comb[c]["ext"]
        e = np.abs(cubic(f[::2], comb[c]["s"][1::2]) - f[1::2]).max()
        print(f"  {c}: the package's local cubic through every other node misses the rest "
              f"by up to {e:.2e}; at the full spacing (h⁴): about {e / 16:.1e}")
    (yg, ug), (xg, vg) = ghia_points(re)
    for c, s_pts, ref in (("u", yg, ug), ("v", xg, vg)):
        d = comb[c]
        k = np.rint(s_pts[1:-1] * grids[1]).astype(int)
        dev = ref[1:-1] - d["ext"][k]
        print(f"  Ghia − extrapolated ({c}): RMS {np.sqrt(np.mean(dev ** 2)):.4f}, "
              f"max {np.abs(dev).max():.4f}")


def read_profile(path: Path):
    """The grids and the per-component columns of a profile file (for ``--report-only``)."""
    with open(path) as fh:
        text = fh.read().splitlines()
    head = next(line for line in text if "grids [" in line)
    grids = [int(g) for g in head.split("grids [")[1].split("]")[0].split(",")]
    rows = list(csv.DictReader(line for line in text if not line.startswith("#")))
    comb = {}
    for c in "uv":
        r = [x for x in rows if x["component"] == c]
        col = {key: np.array([float(x[name]) for x in r]) for key, name in
               (("s", "s"), ("ext", "converged"), ("f0", f"N{grids[0]}"),
                ("f1", f"N{grids[1]}"), ("f2", f"N{grids[2]}"), ("p", "observed_order"))}
        comb[c] = col
    return grids, comb


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--re", type=int, default=100)
    ap.add_argument("--grids", type=int, nargs=3, default=(128, 256, 512),
                    help="three grids, each twice the last, all multiples of 128 "
                         "(default 128 256 512)")
    ap.add_argument("--tol", type=float, default=1e-9,
                    help="Newton stops when max |residual| is below (default 1e-9)")
    ap.add_argument("--out-dir", type=Path, default=DATA,
                    help="where the two CSV files go (default: the package's data)")
    ap.add_argument("--report-only", action="store_true",
                    help="print the report from the profile file already in --out-dir")
    a = ap.parse_args(argv)
    if a.report_only:
        grids, comb = read_profile(a.out_dir / f"cavity_fd_re{a.re}_profile.csv")
        print(f"Re = {a.re}, grids {grids} (from the profile file, 9 decimals):")
        report(a.re, grids, comb)
        return 0
    g = list(a.grids)
    if any(n2 != 2 * n1 for n1, n2 in zip(g, g[1:])) or g[0] % 64:
        ap.error("--grids: three grids, each twice the last, the first a multiple of 64")
    t0 = time.perf_counter()
    lines, secs = solve_grids(float(a.re), g, a.tol)
    comb = combine(lines, g)
    prof, pts = write_files(a.re, g, a.tol, secs, comb, a.out_dir)
    print(f"\nRe = {a.re}, grids {g} ({time.perf_counter() - t0:.0f} s); wrote {prof} and {pts}")
    report(a.re, g, comb)
    return 0


if __name__ == "__main__":
    sys.exit(main())
