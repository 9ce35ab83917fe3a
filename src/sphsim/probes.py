"""Probes: measurements a run writes as time series, each at its own interval.

- :class:`PointProbe` — pressure, velocity or density at a point, Shepard-interpolated from
  the fluid: A(p) = Σ_b V_b A_b w(p − x_b) / Σ_b V_b w(p − x_b) (J^γ, §4.2);
- :class:`GaugeProbe` — the free-surface elevation on a vertical line (at x in 2D, at (x, z)
  in 3D): the highest point of the line where the fluid's kernel-weighted volume fraction
  Σ_b V_b w(p − x_b) is at least ½ (a full support inside the fluid gives 1, the surface ½);
- :class:`ForceProbe` — the force the fluid exerts on a solid (and, in 2D, its moment about
  the solid's centroid): minus the sum, over fluid particles a and that solid's particles b,
  of m_a times the pair accelerations of §5 and §2 — pressure (where the wall model puts walls
  in the pressure force), viscous and Lennard-Jones — with the same pair terms as the solver;
- :class:`EnergyProbe` — the fluid's kinetic energy and mass.

:class:`ProbeSet` schedules them on a :class:`~sphsim.simulation.Simulation`, writes
``DIR/probes/<name>.csv`` (columns ``step, time, ...``; a line per sample, flushed) and, at
the end, ``DIR/probes/<name>.png``. A resumed run first drops the rows after the checkpoint's
step, then appends: the file is the one an uninterrupted run writes.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numba import njit

from .config import ConfigError
from .forces import particle_factors
from .pairs import pressure_pair, viscous_pair, wall_pair
from .kernels import eval_fr
from .neighbors import min_image

__all__ = ["Probe", "PointProbe", "GaugeProbe", "ForceProbe", "EnergyProbe", "ProbeSet",
           "probes_from_document", "read_probe"]


class Probe:
    """A named measurement sampled every ``every`` seconds of simulated time."""

    kind = "probe"

    def __init__(self, name: str, every: float):
        self.name = name
        self.every = float(every)

    def columns(self, dim: int) -> list[str]:
        raise NotImplementedError

    def sample(self, sim) -> list[float]:
        raise NotImplementedError

    def describe(self) -> str:
        return f"{self.name} ({self.kind}, every {self.every:g} s)"


def near(x, at, radius: float, box, axes=None) -> np.ndarray:
    """The rows of ``x`` (M, d) closer than ``radius`` to the point ``at`` measured along
    ``axes`` (default all; a gauge's line: the axes across it), the minimum image on
    periodic axes. Each row's test is its own, so a rank selects its share of the rows one
    process selects (:mod:`sphsim.parallel.probes`)."""
    axes = range(x.shape[1]) if axes is None else axes
    r2 = np.zeros(x.shape[0])
    for c, p in zip(axes, at):
        dx = x[:, c] - p
        L = float(box[c]) if box is not None else 0.0
        if L > 0.0:
            dx = dx - L * np.round(dx / L)
        r2 += dx * dx
    return np.nonzero(r2 < radius * radius)[0]


class PointProbe(Probe):
    """Shepard-interpolated fluid values at ``at`` (see the module docstring).

    The sums run over the fluid particles within the search radius of the point, in row
    order (:meth:`subset`, :meth:`evaluate`): the particles beyond the kernel's support add
    nothing, and the value is then the same whichever process holds the rest of the fluid."""

    kind = "point"
    FIELDS = ("pressure", "velocity", "density")

    def __init__(self, name, at, *, fields=("pressure", "velocity"), every):
        super().__init__(name, every)
        self.at = np.asarray(at, dtype=float)
        bad = [f for f in fields if f not in self.FIELDS]
        if bad:
            raise ConfigError(f"probe '{name}': unknown field '{bad[0]}' (known: "
                              f"{', '.join(self.FIELDS)})")
        self.fields = tuple(fields)

    def columns(self, dim):
        cols = []
        for f in self.fields:
            cols += [f"u_{c}" for c in "xyz"[:dim]] if f == "velocity" else [f]
        return cols

    def subset(self, st, n: int, md) -> dict:
        """The arrays :meth:`evaluate` reads, of the fluid rows among the first ``n`` near
        the point (their rows under ``"rows"``)."""
        idx = near(st.x[:n], self.at, md.search_radius, md.box)
        return {"rows": idx, "x": st.x[idx], "m": st.m[idx], "rho": st.rho[idx],
                "pressure": st.p[idx], "velocity": st.u[idx]}

    def evaluate(self, sub: dict, md) -> list[float]:
        """The probe's values from the particles of :meth:`subset` (in row order)."""
        from .operators import interpolate
        out = []
        for f in self.fields:
            A = sub["rho"] if f == "density" else sub[f]
            v = interpolate(self.at[None, :], sub["x"], sub["m"], sub["rho"], A, md.h,
                            md.kernel, md.box)[0]
            out += list(np.atleast_1d(v))
        return out

    def sample(self, sim):
        st, md = sim.state, sim.model
        sim.integrator.sync(st)      # pressure consistent with the density
        return self.evaluate(self.subset(st, st.n_fluid, md), md)


class GaugeProbe(Probe):
    """Free-surface elevation on the vertical line through ``at`` (see the module docstring).
    ``axis``: the vertical axis (the one gravity is along; default y).

    The line's points run from h below the lowest fluid particle to 2h above the highest,
    every dx/4; the volume fraction sums over the fluid particles within the search radius
    of the line, in row order (:meth:`subset`)."""

    kind = "gauge"

    def __init__(self, name, at, *, every, axis: int = 1):
        super().__init__(name, every)
        self.at = np.atleast_1d(np.asarray(at, dtype=float))
        self.axis = int(axis)

    def columns(self, dim):
        return ["elevation"]

    def _across(self, dim):
        return [c for c in range(dim) if c != self.axis]

    def subset(self, st, n: int, md) -> dict:
        """The fluid rows among the first ``n`` near the line (``"rows"``, ``"x"``, ``"m"``,
        ``"rho"``) and the extent (lowest, highest) of all of them along the vertical."""
        x = st.x[:n]
        idx = near(x, self.at, md.search_radius, md.box, self._across(st.dim))
        ext = ((float(x[:, self.axis].min()), float(x[:, self.axis].max())) if n else
               (math.inf, -math.inf))
        return {"rows": idx, "x": x[idx], "m": st.m[idx], "rho": st.rho[idx], "extent": ext}

    def evaluate(self, sub: dict, md) -> list[float]:
        """The elevation from :meth:`subset`'s particles (in row order) and extent."""
        from .operators import shepard
        bottom, top = sub["extent"]
        if not bottom <= top:            # (no fluid)
            return [math.nan]
        x, m, rho = sub["x"], sub["m"], sub["rho"]
        d = x.shape[1]
        s = np.arange(bottom - md.h, top + 2 * md.h, 0.25 * md.dx)
        pts = np.zeros((s.size, d))
        for c, v in zip(self._across(d), self.at):
            pts[:, c] = v
        pts[:, self.axis] = s
        n = x.shape[0]
        X = np.concatenate([x, pts])
        M = np.concatenate([m, np.zeros(len(pts))])
        R = np.concatenate([rho, np.ones(len(pts))])
        frac = shepard(X, M, R, md.h, md.kernel, md.box)[n:]
        wet = np.nonzero(frac >= 0.5)[0]
        if wet.size == 0:
            return [math.nan]
        i = int(wet[-1])
        if i + 1 < s.size:          # linear interpolation of the ½ crossing
            f0, f1 = frac[i], frac[i + 1]
            return [float(s[i] + (f0 - 0.5) / (f0 - f1) * (s[i + 1] - s[i]))]
        return [float(s[i])]

    def sample(self, sim):
        st, md = sim.state, sim.model
        return self.evaluate(self.subset(st, st.n_fluid, md), md)


@njit(cache=True)
def _solid_force_terms(x, u_visc, m, rho, P, R, n_loop, offsets, indices, L, breaks, frcoefs,
                       h, nu, visc_scale, walls_in_pressure, D, r0, in_solid, centre, terms,
                       owner):
    # (a Numba kernel: the pair terms' inputs, flat; 22 arguments by necessity)
    """Each pair of a fluid row a < ``n_loop`` and a particle b of the solid (``in_solid``),
    in the order of a, then of a's neighbour row: its term of the force on the solid (and,
    in 2D, of the moment about ``centre``) into ``terms`` (pairs, d [+ 1]), a into
    ``owner``; returns the number of pairs."""
    d = x.shape[1]
    hinv = 1.0 / h
    frnorm = hinv ** (d + 2)
    k = 0
    dxs = np.empty(d)
    for a in range(n_loop):
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            if not in_solid[b]:
                continue
            r2 = 0.0
            dv = 0.0
            for c in range(d):
                dxs[c] = min_image(x[a, c] - x[b, c], L[c])
                r2 += dxs[c] * dxs[c]
                dv += (u_visc[a, c] - u_visc[b, c]) * dxs[c]
            if r2 <= 0.0:
                continue
            fr = eval_fr(math.sqrt(r2) * hinv, breaks, frcoefs) * frnorm
            coef = 0.0
            if walls_in_pressure:
                coef += pressure_pair(P[a], R[a], P[b], R[b], m[b], fr)
            if nu > 0.0:
                coef += visc_scale * viscous_pair(nu, m[b], rho[a], rho[b], dv, r2, fr, d)
            if D > 0.0:
                coef += wall_pair(r2, r0, D)
            # the force on the solid: minus the fluid particle's, times its mass
            for c in range(d):
                terms[k, c] = m[a] * coef * dxs[c]
            if d == 2:
                rx = x[b, 0] - centre[0]
                ry = x[b, 1] - centre[1]
                terms[k, d] = m[a] * coef * (rx * dxs[1] - ry * dxs[0])
            owner[k] = a
            k += 1
    return k


@njit(cache=True)
def _total(terms, out):
    """out = −Σ terms, row by row in order (the force and moment of the solid)."""
    for k in range(terms.shape[0]):
        for c in range(terms.shape[1]):
            out[c] -= terms[k, c]


class ForceProbe(Probe):
    """Force (and in 2D the moment about its centroid) of the fluid on the solid whose
    particles are ``indices`` (see the module docstring). Per unit depth in 2D.

    The pair terms are summed in one fixed order — by fluid row, then by the row's
    neighbour order (:meth:`pair_terms`, :meth:`total`) — whichever process computes them."""

    kind = "force"

    def __init__(self, name, indices, *, every, solid: str = ""):
        super().__init__(name, every)
        self.indices = np.asarray(indices, dtype=np.int64)
        self.solid = solid or name

    def columns(self, dim):
        return [f"F_{c}" for c in "xyz"[:dim]] + (["M_z"] if dim == 2 else [])

    @staticmethod
    def pair_terms(st, md, n_loop: int, in_solid, centre):
        """(owner rows (pairs,), terms (pairs, d [+ 1])) of the fluid rows < ``n_loop`` and
        the particles ``in_solid`` (a mask of the state's rows), with the model's
        neighbour list and wall state (synchronised)."""
        n, d = st.n, st.dim
        P, R, V, Ri = (np.empty(n) for _ in range(4))
        particle_factors(st.rho, st.m, st.p, float(md.k), P, R, V, Ri)
        nl = md.neighbors
        kern = md.kernel
        npair = int(np.count_nonzero(in_solid[nl.indices[: nl.offsets[n_loop]]]))
        terms = np.empty((npair, d + (d == 2)))
        owner = np.empty(npair, dtype=np.int64)
        k = _solid_force_terms(st.x, md._u_visc, st.m, st.rho, P, R, n_loop, nl.offsets,
                               nl.indices, md.box, kern.breaks, kern.frcoefs, md.h, md.nu,
                               md.visc_scale, bool(md.wall.walls_in_pressure),
                               float(md.lj_D), float(md.lj_r0), in_solid,
                               np.asarray(centre, dtype=float), terms, owner)
        return owner[:k], terms[:k]

    @staticmethod
    def total(terms, dim: int) -> list[float]:
        """The force (and in 2D the moment): minus the sum of the pair terms, in order."""
        out = np.zeros(dim + (dim == 2))
        _total(np.ascontiguousarray(terms), out)
        return [float(v) for v in out]

    def sample(self, sim):
        st, md = sim.state, sim.model
        sim.integrator.sync(st)      # neighbours, wall pressure and ghost velocity
        in_solid = np.zeros(st.n, dtype=np.bool_)
        in_solid[self.indices] = True
        centre = st.x[self.indices].mean(axis=0)
        _, terms = self.pair_terms(st, md, st.n_fluid, in_solid, centre)
        return self.total(terms, st.dim)


class EnergyProbe(Probe):
    """The fluid's kinetic energy ½ Σ m u² and mass Σ m, summed over the fluid in row
    order."""

    kind = "energy"

    def columns(self, dim):
        return ["kinetic_energy", "mass"]

    @staticmethod
    def evaluate(m, u) -> list[float]:
        """[½ Σ m |u|², Σ m] of the fluid's masses ``m`` and velocities ``u`` (all rows)."""
        return [0.5 * float(np.sum(m * np.sum(u * u, axis=1))), float(np.sum(m))]

    def sample(self, sim):
        st = sim.state
        nf = st.n_fluid
        return self.evaluate(st.m[:nf], st.u[:nf])


class ProbeSet:
    """The probes of a run, scheduled on a Simulation and written under ``out_dir``.

    ``resume_step``: the checkpoint's step when resuming (rows after it are dropped and the
    files continued), None for a fresh run (files started anew). ``files=False``: sample on
    the same schedule but write nothing (the ranks other than 0 of a distributed run, where
    sampling is collective, :mod:`sphsim.parallel.probes`)."""

    def __init__(self, probes, out_dir, *, model=None, resume_step: int | None = None,
                 files: bool = True):
        self.probes = list(probes)
        self.dir = Path(out_dir)
        self.write_files = bool(files)
        if self.write_files:
            self.dir.mkdir(parents=True, exist_ok=True)
        self.resume_step = resume_step
        self.files = {}

    def _open(self, p, dim):
        path = self.dir / f"{p.name}.csv"
        header = ",".join(["step", "time"] + p.columns(dim))
        if self.resume_step is not None and path.exists():
            keep = [ln for ln in path.read_text().splitlines()
                    if ln.startswith("#") or ln == header or
                    (ln and ln[0].isdigit() and int(ln.split(",", 1)[0]) <= self.resume_step)]
            tmp = path.with_suffix(".csv.tmp")
            tmp.write_text("\n".join(keep) + "\n")
            os.replace(tmp, path)
            f = open(path, "a")
        else:
            f = open(path, "w")
            f.write(f"# sphsim probe {p.name}: {p.kind}, every {p.every:g} s\n{header}\n")
        self.files[p.name] = f
        return f

    def attach(self, sim) -> None:
        """Schedule every probe (and sample a fresh run's initial state)."""
        from .simulation import EveryTime
        for p in self.probes:
            f = self._open(p, sim.state.dim) if self.write_files else None
            write = self._writer(p, f)
            if self.resume_step is None:
                write(sim)
            sim.add_callback(write, EveryTime(p.every), f"probe {p.name}")

    @staticmethod
    def _writer(p, f):
        def write(sim):
            vals = p.sample(sim)
            if f is None:
                return
            f.write(f"{sim.state.step},{sim.state.time:.10g},"
                    + ",".join(f"{v:.10g}" for v in vals) + "\n")
            f.flush()
        return write

    def close(self, sim=None) -> None:
        """Close the files and plot each probe's series."""
        for f in self.files.values():
            f.close()
        if not self.write_files:
            return
        for p in self.probes:
            try:
                plot_probe(self.dir / f"{p.name}.csv")
            except (ValueError, OSError):
                pass     # a probe with no sample yet has nothing to plot


def read_probe(path) -> tuple[list[str], np.ndarray]:
    """(column names, data (rows, columns)) of a probe CSV file."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln and not ln.startswith("#")]
    cols = lines[0].split(",")
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return cols, data.reshape(-1, len(cols))


def plot_probe(path) -> Path:
    """``<probe>.png`` beside ``path``: each column against time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cols, data = read_probe(path)
    if data.shape[0] == 0:
        raise ValueError("no samples")
    n = len(cols) - 2
    fig, axes = plt.subplots(n, 1, figsize=(7, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i, 0]
        ax.plot(data[:, 1], data[:, i + 2], "-")
        ax.set_ylabel(cols[i + 2])
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"probe {Path(path).stem}")
    fig.tight_layout()
    png = Path(path).with_suffix(".png")
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png


def probes_from_document(entries, r, dim, solids, n_fluid, n_wall, default_every):
    """The probes of a case file's ``[[probe]]`` tables (:mod:`sphsim.casefile`)."""
    out = []
    names = set()
    for i, p in enumerate(entries):
        key = f"probe[{i}]"
        kind = r.string(f"{key}.type", p["type"], ("point", "gauge", "force", "energy"))
        name = r.string(f"{key}.name", p.get("name", f"{kind}{i}"))
        if name in names:
            r.fail(f"{key}.name", f"'{name}' names two probes")
        names.add(name)
        every = r.num(f"{key}.every", p.get("every", default_every), positive=True)
        if kind in ("point", "gauge") and "at" not in p:
            r.fail(f"{key}.at", f"is required for a {kind} probe")
        if kind == "point":
            at = r.vec(f"{key}.at", p["at"], dim)
            try:
                out.append(PointProbe(name, at, fields=p.get("fields", ("pressure",
                                                                       "velocity")),
                                      every=every))
            except ConfigError as e:
                raise ConfigError(f"{r.where(key + '.fields')}: {e}") from None
        elif kind == "gauge":
            out.append(GaugeProbe(name, r.vec(f"{key}.at", p["at"], dim - 1), every=every))
        elif kind == "force":
            sname = r.string(f"{key}.solid", p.get("solid", ""))
            idx = _solid_indices(solids, sname)
            if idx is None:
                r.fail(f"{key}.solid", f"names no solid (solids: "
                                       f"{', '.join(s.name for s in solids) or 'none'})")
            out.append(ForceProbe(name, idx + n_fluid, every=every, solid=sname))
        else:
            out.append(EnergyProbe(name, every))
    return out


def _solid_indices(solids, name):
    """The wall-particle indices (among the walls) of the solid called ``name``."""
    for s in solids:
        if s.name == name:
            return s.indices
    return None
