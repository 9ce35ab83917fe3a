"""The lid-driven cavity's references — the converged centrelines, Ghia et al.'s (1982) table —
and the primary score of a run against the converged solution.

The reference is the steady incompressible solution of the unit-square cavity (lid speed
U = 1 in +x on y = 1, ν = 1/Re, units of U and L), computed by
``validation/reference/cavity_fd.py``: streamfunction–vorticity, second-order central
differences, Thom's wall vorticity, the steady discrete equations solved by Newton's method
on 128², 256² and 512² grids, Richardson-extrapolated (order 2, the order observed) from the
two finest. The package holds both centrelines, u(y) on x = ½ and v(x) on y = ½, at every
node y = k/256 (``sphsim/data/cavity_fd_re<Re>_profile.csv``, each headed by how it was
made), for Re = 100, 400 and 1000. Botella & Peyret's (1998) spectral centreline extrema
are matched to within 3·10⁻⁷ (Re = 100) and 1·10⁻⁵ (Re = 1000) in value
(docs/cavity_reference.md).

Between the nodes the profiles are interpolated by the local cubic through the four nearest
nodes (Lagrange; the end intervals use the four end nodes). Its error is at most
(9/16)/24 h⁴ max|f''''| inside and h⁴ max|f''''|/24 in the end intervals, h = 1/256.
Estimated from the profiles (max |f''''| from their fourth differences; or the error of
predicting every other node from the 1/128 nodes, scaled by 2⁻⁴) it is at most 2·10⁻⁷ U at
Re = 100, 2.3·10⁻⁶ at Re = 400 and 1.3·10⁻⁵ at Re = 1000 (u under the lid, where the
boundary layer is thinnest): a hundred times below the scores it serves (10⁻³ and up).
The reference's own error (Richardson from 128 and 256 against Richardson from 256 and 512,
an upper estimate) is at most 2.4·10⁻⁶, 3.7·10⁻⁵ and 8.9·10⁻⁵ U at Re = 100, 400, 1000.

The primary score (:func:`fluid_score`) compares the fluid particles themselves with the
reference, with no interpolation of the particle field: every fluid particle within 0.75 dx
of a centreline carries its own velocity component, and its error is that minus the
reference at the particle's own position along the line. The errors are binned by dx along
the line and averaged over all the particles and frames that fall in each bin; the RMS and
the max of |mean| over the occupied bins are the score, for u and for v.
"""
from __future__ import annotations

import csv
from functools import lru_cache
from importlib import resources

import numpy as np

from ..state import Kind


def ghia(re: float):
    """Ghia et al. (1982) centrelines at ``re`` ∈ {100, 400, 1000}: ((y, u), (x, v))."""
    key = f"Re{int(re)}"
    out = []
    for name, coord in (("ghia1982_u_vertical_centreline.csv", "y"),
                        ("ghia1982_v_horizontal_centreline.csv", "x")):
        text = resources.files("sphsim.data").joinpath(name).read_text()
        rows = [r for r in csv.DictReader(line for line in text.splitlines()
                                          if not line.startswith("#"))]
        if key not in rows[0]:
            raise ValueError(f"Ghia et al. tabulate Re = 100, 400, 1000, not {re:g}")
        c = np.array([float(r[coord]) for r in rows])
        v = np.array([float(r[key]) for r in rows])
        o = np.argsort(c)
        out.append((c[o], v[o]))
    return tuple(out)


def converged(re: float):
    """The converged incompressible solution at Ghia's interior points, or None where none
    is packaged: ((y, u), (x, v)) from ``sphsim/data/cavity_fd_re<Re>.csv``, computed by
    ``validation/reference/cavity_fd.py`` (second-order finite differences on grids up to
    256² or 512², Richardson-extrapolated; the file's header says which). A second
    reference beside Ghia's: it measures how far Ghia's 129² grid is from the solution of
    the same problem (Re = 100: RMS 0.0025 U in u, 0.0051 U in v over the 15 + 15 points), so a run's error
    against Ghia can be read as the run's own error or the reference's."""
    f = resources.files("sphsim.data").joinpath(f"cavity_fd_re{int(re)}.csv")
    if float(re) != int(re) or not f.is_file():
        return None
    rows = list(csv.DictReader(line for line in f.read_text().splitlines()
                               if not line.startswith("#")))
    out = []
    for comp in "uv":
        r = [x for x in rows if x["component"] == comp]
        out.append((np.array([float(x["s"]) for x in r]),
                    np.array([float(x["converged"]) for x in r])))
    return tuple(out)


def _against(s_pts, values, ref_s, ref_v):
    """RMS and max of values − reference at the reference's points (matched by coordinate)."""
    idx = [int(np.argmin(np.abs(s_pts - s))) for s in ref_s]
    if not np.allclose(s_pts[idx], ref_s, atol=1e-4):
        raise ValueError("converged reference not at Ghia's points")
    e = values[idx] - ref_v
    return float(np.sqrt(np.mean(e ** 2))), float(np.abs(e).max())

REYNOLDS = (100, 400, 1000)
BAND = 0.75            # half-width of the centreline band, in units of dx


@lru_cache(maxsize=None)
def _read(re: int):
    f = resources.files("sphsim.data").joinpath(f"cavity_fd_re{re}_profile.csv")
    rows = list(csv.DictReader(line for line in f.read_text().splitlines()
                               if not line.startswith("#")))
    out = []
    for comp in "uv":
        s = np.array([float(r["s"]) for r in rows if r["component"] == comp])
        f_ = np.array([float(r["converged"]) for r in rows if r["component"] == comp])
        k = np.arange(len(s))
        if len(s) < 5 or not np.allclose(s, k / k[-1], rtol=0, atol=1e-8):
            raise ValueError(f"cavity_fd_re{re}_profile.csv: {comp} not on uniform nodes "
                             f"from 0 to 1")
        s.setflags(write=False)
        f_.setflags(write=False)
        out.append((s, f_))
    return tuple(out)


def profile(re: float):
    """The converged centrelines at ``re`` ∈ {100, 400, 1000}: ((y, u), (x, v)), u(y) on
    x = ½ and v(x) on y = ½ at every node k/256, walls included (read-only arrays)."""
    if float(re) not in REYNOLDS:
        raise ValueError(f"the converged cavity reference is packaged at Re = "
                         f"{', '.join(map(str, REYNOLDS))}, not {re:g}")
    return _read(int(re))


def cubic(f_nodes: np.ndarray, s) -> np.ndarray:
    """The local cubic (Lagrange, four nearest nodes) through ``f_nodes`` at the uniform
    nodes k/N of [0, 1] (N = len − 1), evaluated at ``s`` (clipped to [0, 1])."""
    f_nodes = np.asarray(f_nodes, dtype=np.float64)
    n = len(f_nodes) - 1
    t = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0) * n
    k = np.clip(np.floor(t).astype(np.int64) - 1, 0, n - 3)
    t = t - k                                  # in [0, 3]: position among nodes k..k+3
    w0 = -(t - 1) * (t - 2) * (t - 3) / 6
    w1 = t * (t - 2) * (t - 3) / 2
    w2 = -t * (t - 1) * (t - 3) / 2
    w3 = t * (t - 1) * (t - 2) / 6
    return (w0 * f_nodes[k] + w1 * f_nodes[k + 1] + w2 * f_nodes[k + 2]
            + w3 * f_nodes[k + 3])


def u_ref(re: float, y) -> np.ndarray:
    """The converged u on x = ½ at heights ``y`` (local cubic between the nodes)."""
    return cubic(profile(re)[0][1], y)


def v_ref(re: float, x) -> np.ndarray:
    """The converged v on y = ½ at abscissae ``x`` (local cubic between the nodes)."""
    return cubic(profile(re)[1][1], x)


def _bins(s: np.ndarray, err: np.ndarray, nbin: int):
    """Sum and count of ``err`` in the bins [k, k+1)/nbin of [0, 1], by explicit loop
    over the particles (the last bin closed at 1)."""
    total = np.zeros(nbin)
    count = np.zeros(nbin, dtype=np.int64)
    idx = np.minimum((np.clip(s, 0.0, 1.0) * nbin).astype(np.int64), nbin - 1)
    for k, e in zip(idx, err):
        total[k] += e
        count[k] += 1
    return total, count


def fluid_score(frames, re: float, dx: float, *, window_frames: int | None = None,
                band: float = BAND) -> dict:
    """The primary cavity score of ``frames`` (dicts as from ``Result.frame``: position,
    velocity, kind) against the converged reference at ``re``, in units of U.

    For each frame (the last ``window_frames`` of them; all if None): the fluid particles
    (kind 0) with |x − ½| < ``band``·dx give u(y) errors u_p − u_ref(y_p), those with
    |y − ½| < ``band``·dx give v(x) errors v_p − v_ref(x_p). The errors fall into bins of
    width dx along the line (round(1/dx) bins on [0, 1]) and are averaged over every
    particle of every frame in each bin. Returns rms_u, max_u, rms_v, max_v (RMS and max
    |mean error| over the occupied bins), n_frames, and per component ``profiles[c]``: bin
    centres ``s``, mean ``error`` (NaN where empty) and particle ``count`` per bin."""
    frames = list(frames)
    if window_frames is not None:
        if window_frames < 1:
            raise ValueError(f"window_frames must be ≥ 1, got {window_frames}")
        frames = frames[-window_frames:]
    if not frames:
        raise ValueError("fluid_score: no frames")
    nbin = int(round(1.0 / dx))
    (_, u_nodes), (_, v_nodes) = profile(re)
    acc = {c: (np.zeros(nbin), np.zeros(nbin, dtype=np.int64)) for c in "uv"}
    for fr in frames:
        x = np.asarray(fr["position"], dtype=np.float64)
        vel = np.asarray(fr["velocity"], dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 2:
            raise ValueError("fluid_score: 2-D frames only")
        fluid = np.asarray(fr["kind"]) == Kind.FLUID
        for c, across, along, nodes in (("u", 0, 1, u_nodes), ("v", 1, 0, v_nodes)):
            sel = fluid & (np.abs(x[:, across] - 0.5) < band * dx)
            s = x[sel, along]
            err = vel[sel, across] - cubic(nodes, s)    # u is component 0, v is 1
            total, count = _bins(s, err, nbin)
            acc[c][0][:] += total
            acc[c][1][:] += count
    out = {"n_frames": len(frames), "profiles": {}}
    centres = (np.arange(nbin) + 0.5) / nbin
    for c in "uv":
        total, count = acc[c]
        if not count.any():
            raise ValueError(f"fluid_score: no fluid particle within {band:g} dx of the "
                             f"{c} centreline")
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        occ = mean[count > 0]
        out[f"rms_{c}"] = float(np.sqrt(np.mean(occ ** 2)))
        out[f"max_{c}"] = float(np.abs(occ).max())
        out["profiles"][c] = {"s": centres, "error": mean, "count": count}
    return out
