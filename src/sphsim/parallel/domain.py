"""A rank's particles: the owned ones and their halo, migration, halo refresh and gathers.

Local layout (one :class:`~sphsim.state.ParticleState`, fluid first as everywhere):

    [ owned fluid | halo fluid | owned walls | halo walls ]

so that ``state.n_fluid`` (owned + halo fluid) is what separates fluid from wall neighbours
in the sweeps, and the sweeps' loops over fluid rows pass over the halo rows at no cost
(their neighbour rows are empty, :mod:`.nlist`). Every particle carries its single-process
row ``row`` (the key the neighbour rows are ordered by, and the row it takes in a gathered
state) and every per-particle ``state.extra`` array (fluid-sized ones — the integrator's
carried rates — for fluid particles only).

Walls are distributed like the fluid: each wall particle is owned by the rank whose cells
hold it at the last rebuild (a wall at rest changes owner only when the cuts move; one of a
moving solid migrates like the fluid) and sent as halo like any particle. Its owner
evaluates its wall state (the Adami extrapolation gathers over the wall particle's fluid
neighbours, which its owner's halo holds) and sends it on.

At each neighbour-list rebuild (the Verlet criterion reduced over all ranks, so every rank
rebuilds when one process would): halos are dropped, the loads that the new owners would
carry are summed, the cuts are moved if the imbalance max/mean exceeds ``threshold`` (and
has grown by 5 % since the last balance), owned particles move to the owners of their cells
(migration, one all-to-all), and the halo is rebuilt (a second all-to-all). Between rebuilds
the halo set is fixed, and :meth:`Domain.refresh` copies the owners' current values of the
fields a sweep reads into the halo rows (point-to-point messages of float64 rows).
"""
from __future__ import annotations

import sys
import time as _time

import numpy as np

from ..state import Kind, ParticleState
from .decomp import Decomposition
from .nlist import global_grid, local_rows

__all__ = ["Domain", "FLUID_EXTRAS"]

CORE = ("x", "u", "m", "rho", "p", "kind")
# state.extra arrays the integrator keeps for fluid particles only (n_fluid rows)
FLUID_EXTRAS = frozenset({"drho_dt", "acc", "u_shift"})
FRAME_FIELDS = ("x", "u", "m", "rho", "p", "kind", "id")


def _cat(packs, name, empty):
    parts = [p[name] for p in packs if p is not None and name in p]
    return np.concatenate(parts) if parts else empty


class Domain:
    """The decomposition of one run and this rank's share of its particles.

    ``gstate``: the whole set-up (or checkpointed) state, which every rank holds at start;
    ``model``: its WCSPH (search radius, periodic box); ``threshold``: the load imbalance
    (max/mean particles a rank) that triggers a rebalance."""

    def __init__(self, comm, gstate: ParticleState, model, *, threshold: float = 1.10,
                 stream=None, verbose: bool = True):
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.stream = stream or sys.stderr
        self.verbose = bool(verbose)
        self.N, self.NF, self.dim = gstate.n, gstate.n_fluid, gstate.dim
        self.box = model.box
        self.radius = float(model.search_radius)
        self.threshold = float(threshold)
        self.xkind: dict[str, str] = {}        # per-particle extra -> "all" / "fluid"
        self.replicated: dict = {}
        for k, v in gstate.extra.items():
            if isinstance(v, np.ndarray) and v.ndim >= 1 and (
                    k in FLUID_EXTRAS or v.shape[0] in (self.N, self.NF)):
                self.xkind[k] = "fluid" if (k in FLUID_EXTRAS or v.shape[0] != self.N) \
                    else "all"
            else:
                self.replicated[k] = v
        xref = self._xref(gstate)
        lo, hi = np.nanmin(xref, axis=0), np.nanmax(xref, axis=0)
        self.decomp = Decomposition((lo, hi), self.radius, self.box, self.size)
        self.decomp.balance(self.decomp.histogram(xref))
        loads = np.bincount(self.decomp.owners(xref), minlength=self.size)
        self.imbalance_at_balance = float(loads.max() / loads.mean())
        self.stats = dict(halo_s=0.0, halo_bytes=0, halo_msgs=0, migrate_s=0.0,
                          migrate_bytes=0, rebuild_s=0.0, rebalance_s=0.0, n_rebalance=0,
                          n_rebuild=0, gather_s=0.0)
        self.state = gstate   # replaced below by the local state (same object is not kept)
        own = self.decomp.owners(xref) == self.rank
        rows = np.arange(self.N, dtype=np.int64)
        fl = gstate.kind == Kind.FLUID
        of = self._pack_global(gstate, rows[own & fl], True)
        ow = self._pack_global(gstate, rows[own & ~fl], False)
        self.state = ParticleState(x=np.empty((0, self.dim)), u=np.empty((0, self.dim)),
                                   m=np.empty(0), rho=np.empty(0), p=np.empty(0),
                                   kind=np.empty(0, np.int8), time=gstate.time,
                                   step=gstate.step)
        self._assemble(of, None, ow, None)
        self.loads()

    # -- packs: dicts of per-particle arrays ---------------------------------------------
    @staticmethod
    def _xref(st):
        """The positions the neighbour list was (or will be) built at."""
        x0 = st.extra.get("x_nlist")
        return x0 if x0 is not None and x0.shape == st.x.shape else st.x

    def _pack_global(self, g, idx, fluid):
        p = {k: getattr(g, k)[idx] for k in CORE}
        for k, kind in self.xkind.items():
            if kind == "all" or fluid:
                p[k] = g.extra[k][idx]
        p["row"] = idx.astype(np.int64)
        return p

    def _take(self, idx, fluid, fields=None):
        """A pack of local rows ``idx`` (fluid rows if ``fluid``), all fields or ``fields``."""
        st = self.state
        names = CORE + tuple(self.xkind) if fields is None else fields
        p = {}
        for k in names:
            if k in CORE:
                p[k] = getattr(st, k)[idx]
            elif k in self.xkind and (fluid or self.xkind[k] == "all") and k in st.extra:
                p[k] = st.extra[k][idx]
        p["row"] = self.row[idx]
        return p

    def _classify_new_extras(self):
        st = self.state
        for k, v in st.extra.items():
            if k not in self.xkind and isinstance(v, np.ndarray) and v.ndim >= 1:
                self.xkind[k] = "fluid" if k in FLUID_EXTRAS else "all"

    def _assemble(self, of, hf, ow, hw):
        """Set the local state's arrays to [of | hf | ow | hw] (packs; None = empty)."""
        st = self.state
        d = self.dim
        packs = [of, hf, ow, hw]
        empties = {"x": np.empty((0, d)), "u": np.empty((0, d)), "m": np.empty(0),
                   "rho": np.empty(0), "p": np.empty(0), "kind": np.empty(0, np.int8)}
        for k in CORE:
            setattr(st, k, np.ascontiguousarray(_cat(packs, k, empties[k])))
        self.row = _cat(packs, "row", np.empty(0, np.int64))
        n = lambda p: 0 if p is None else p["x"].shape[0]   # noqa: E731
        self.nof, self.nhf, self.now, self.nhw = n(of), n(hf), n(ow), n(hw)
        for k, kind in self.xkind.items():
            src = [of, hf] if kind == "fluid" else packs
            parts = [p[k] for p in src if p is not None and k in p]
            if parts:
                st.extra[k] = np.ascontiguousarray(np.concatenate(parts))
        st.n_fluid   # (refresh its cached count: kind is a new array)

    @property
    def nfl(self) -> int:
        """Local fluid rows (owned + halo)."""
        return self.nof + self.nhf

    def owned_index(self) -> np.ndarray:
        """Local rows of the owned particles (fluid, then walls)."""
        return np.concatenate([np.arange(self.nof),
                               self.nfl + np.arange(self.now)]).astype(np.int64)

    # -- rebuild: balance, migrate, halo, rows ---------------------------------------------
    def loads(self):
        """Owned particles per rank (a list), and the imbalance max/mean."""
        counts = self.comm.allgather(self.nof + self.now)
        return counts, max(counts) / (sum(counts) / len(counts))

    def rebuild(self, reuse=None):
        """Migrate, rebalance if needed, rebuild the halo and the neighbour rows (collective);
        returns the new NeighborList."""
        from mpi4py import MPI
        t0 = _time.perf_counter()
        self._classify_new_extras()
        of = self._take(np.arange(self.nof), True)
        ow = self._take(self.nfl + np.arange(self.now), False)
        dest_f = self.decomp.owners(of["x_nlist"])
        dest_w = self.decomp.owners(ow["x_nlist"])
        loads = np.bincount(np.concatenate([dest_f, dest_w]), minlength=self.size)
        total = np.empty_like(loads)
        self.comm.Allreduce(loads, total, op=MPI.SUM)
        imb = float(total.max() / total.mean())
        last = self.imbalance_at_balance
        if imb > self.threshold and (last is None or imb > 1.05 * last):
            t1 = _time.perf_counter()
            h = self.decomp.histogram(np.concatenate([of["x_nlist"], ow["x_nlist"]]))
            hist = np.empty_like(h)
            self.comm.Allreduce(h, hist, op=MPI.SUM)
            self.decomp.balance(hist)
            dest_f = self.decomp.owners(of["x_nlist"])
            dest_w = self.decomp.owners(ow["x_nlist"])
            loads = np.bincount(np.concatenate([dest_f, dest_w]), minlength=self.size)
            self.comm.Allreduce(loads, total, op=MPI.SUM)
            after = float(total.max() / total.mean())
            self.imbalance_at_balance = after
            self.stats["n_rebalance"] += 1
            self.stats["rebalance_s"] += _time.perf_counter() - t1
            if self.rank == 0 and self.verbose:
                print(f"sphsim: rebalance at step {self.state.step}: load imbalance "
                      f"(max/mean particles a rank) {imb:.3f} > {self.threshold:.2f}; "
                      f"now {after:.3f}", file=self.stream, flush=True)
        tm = _time.perf_counter()
        of, ow = self._migrate(of, dest_f, ow, dest_w)
        self.stats["migrate_s"] += _time.perf_counter() - tm
        hf, hw = self._build_halo(of, ow)
        self._assemble(of, hf, ow, hw)
        self._halo_offsets()
        owned = self.owned_index()
        x0 = self.state.extra["x_nlist"]
        grid = global_grid(self.comm, x0[owned], self.radius, self.box)
        nl = local_rows(x0, self.row, owned, grid, self.radius, self.box)
        self.stats["rebuild_s"] += _time.perf_counter() - t0
        self.stats["n_rebuild"] += 1
        return nl

    def _exchange(self, packs_out):
        """All-to-all of packs (list indexed by destination rank, None for nothing)."""
        got = self.comm.alltoall(packs_out)
        sent = sum(a.nbytes for r, p in enumerate(packs_out) if p is not None
                   and r != self.rank for q in p for a in q.values())
        return got, sent

    def _migrate(self, of, dest_f, ow, dest_w):
        out = []
        for r in range(self.size):
            if r == self.rank:
                out.append(None)
                continue
            sf, sw = dest_f == r, dest_w == r
            out.append(None if not (sf.any() or sw.any()) else
                       ({k: v[sf] for k, v in of.items()}, {k: v[sw] for k, v in ow.items()}))
        got, sent = self._exchange(out)
        self.stats["migrate_bytes"] += sent
        keep_f, keep_w = dest_f == self.rank, dest_w == self.rank
        fs = [{k: v[keep_f] for k, v in of.items()}] + [g[0] for g in got if g is not None]
        ws = [{k: v[keep_w] for k, v in ow.items()}] + [g[1] for g in got if g is not None]
        return self._merge_sorted(fs), self._merge_sorted(ws)

    @staticmethod
    def _merge_sorted(packs):
        """One pack of several, rows sorted by their single-process row."""
        keys = packs[0].keys()
        p = {k: np.concatenate([q[k] for q in packs]) for k in keys}
        order = np.argsort(p["row"], kind="stable")
        return {k: v[order] for k, v in p.items()}

    def _build_halo(self, of, ow):
        nf = of["x"].shape[0]
        xr = np.concatenate([of["x_nlist"], ow["x_nlist"]])
        ranks, rows = self.decomp.halo_pairs(xr, self.rank)
        out = [None] * self.size
        self.send_f, self.send_w = {}, {}
        for r in np.unique(ranks):
            sel = rows[ranks == r]
            f, w = sel[sel < nf], sel[sel >= nf] - nf
            self.send_f[int(r)], self.send_w[int(r)] = f, w
            out[int(r)] = ({k: v[f] for k, v in of.items()}, {k: v[w] for k, v in ow.items()})
        got, sent = self._exchange(out)
        self.stats["halo_bytes"] += sent
        self.recv_n = {r: (g[0]["x"].shape[0], g[1]["x"].shape[0])
                       for r, g in enumerate(got) if g is not None}
        hf = [g[0] for g in got if g is not None]
        hw = [g[1] for g in got if g is not None]
        cat = lambda ps: ({k: np.concatenate([q[k] for q in ps]) for k in ps[0]}   # noqa: E731
                          if ps else None)
        return cat(hf), cat(hw)

    def _halo_offsets(self):
        """Local rows where each source rank's halo fluid and walls go."""
        self.recv_f, self.recv_w = {}, {}
        of, ow = self.nof, self.nfl + self.now
        for r in sorted(self.recv_n):
            nf, nw = self.recv_n[r]
            self.recv_f[r] = np.arange(of, of + nf)
            self.recv_w[r] = np.arange(ow, ow + nw)
            of += nf
            ow += nw
        # owned wall rows in the new layout
        self.send_w = {r: w + self.nfl for r, w in self.send_w.items()}

    # -- refresh: the owners' values into the halo rows -----------------------------------
    def refresh(self, fluid=(), walls=()):
        """Copy the owners' values of ``fluid`` arrays (rows over the local fluid; halo fluid
        rows written) and ``walls`` arrays (rows over all local particles; halo wall rows
        written) into this rank's halo (collective among neighbours)."""
        from mpi4py import MPI
        if not fluid and not walls:
            return
        t0 = _time.perf_counter()
        comm = self.comm
        reqs, bufs = [], []
        for r in sorted(self.recv_n):
            nf, nw = self.recv_n[r]
            k = sum(a[0].size for a in fluid) * nf + sum(a[0].size for a in walls) * nw
            if k:
                b = np.empty(k)
                bufs.append((r, b))
                reqs.append(comm.Irecv(b, source=r, tag=17))
        sent = 0
        keep = []
        for r in sorted(self.send_f):
            f, w = self.send_f[r], self.send_w[r]
            parts = [a[f].reshape(-1) for a in fluid] + [a[w].reshape(-1) for a in walls]
            b = np.concatenate(parts) if parts else np.empty(0)
            if b.size:
                keep.append(b)
                reqs.append(comm.Isend(b, dest=r, tag=17))
                sent += b.nbytes
        MPI.Request.Waitall(reqs)
        for r, b in bufs:
            o = 0
            for a, rows in [(a, self.recv_f[r]) for a in fluid] + \
                    [(a, self.recv_w[r]) for a in walls]:
                sz = rows.shape[0] * a[0].size
                a[rows] = b[o:o + sz].reshape((rows.shape[0],) + a.shape[1:])
                o += sz
        self.stats["halo_s"] += _time.perf_counter() - t0
        self.stats["halo_bytes"] += sent
        self.stats["halo_msgs"] += len(keep)

    # -- gathers ------------------------------------------------------------------------
    def snapshot(self, fields=None) -> dict:
        """The owned particles' arrays (all fields, or ``fields``), time and step."""
        self._classify_new_extras()
        st = self.state
        return {"f": self._take(np.arange(self.nof), True, fields),
                "w": self._take(self.nfl + np.arange(self.now), False, fields),
                "time": st.time, "step": st.step}

    def gather(self, snap: dict | None = None, fields=None) -> ParticleState | None:
        """The whole state, in the single-process layout, on rank 0 (None elsewhere)."""
        t0 = _time.perf_counter()
        snap = self.snapshot(fields) if snap is None else snap
        got = self.comm.gather((snap["f"], snap["w"]), root=0)
        g = None
        if self.rank == 0:
            N, NF = self.N, self.NF
            fs, ws = [q[0] for q in got], [q[1] for q in got]
            f, w = (self._merge_sorted(fs) if fs else None), self._merge_sorted(ws)
            arr = {}
            for k in f:
                if k == "row":
                    continue
                if k in CORE or self.xkind.get(k) == "all":
                    a = np.empty((N,) + f[k].shape[1:], dtype=f[k].dtype)
                    a[f["row"]] = f[k]
                    a[w["row"]] = w[k]
                else:
                    a = np.empty((NF,) + f[k].shape[1:], dtype=f[k].dtype)
                    a[f["row"]] = f[k]
                arr[k] = a
            extra = {k: v for k, v in arr.items() if k not in CORE}
            extra.update({k: np.copy(v) for k, v in self.replicated.items()})
            g = ParticleState(**{k: arr[k] for k in CORE}, time=snap["time"],
                              step=snap["step"], extra=extra)
        self.stats["gather_s"] += _time.perf_counter() - t0
        return g

    # -- reorder: the single-process cell order of the fluid --------------------------------
    def reorder(self):
        """New single-process rows for the fluid, as
        :meth:`~sphsim.simulation.Simulation.reorder` sorts them (cell order of the current
        positions, by row within a cell); the caller rebuilds the neighbour list."""
        from ..neighbors import _bin
        st = self.state
        x = st.x[: self.nof]
        lo, cell, ncell = global_grid(self.comm, x, self.radius, self.box)
        cid = _bin(np.ascontiguousarray(x), lo, cell, ncell)
        got = self.comm.gather((self.row[: self.nof], cid), root=0)
        parts = None
        if self.rank == 0:
            rows = np.concatenate([g[0] for g in got])
            cids = np.concatenate([g[1] for g in got])
            order = np.lexsort((rows, cids))      # by cell, then by row (a stable sort)
            new = np.empty_like(rows)
            new[order] = np.arange(rows.shape[0])
            cuts = np.cumsum([0] + [g[0].shape[0] for g in got])
            parts = [new[cuts[r]:cuts[r + 1]] for r in range(self.size)]
        new_rows = self.comm.scatter(parts, root=0)
        if "id" not in st.extra:
            st.extra["id"] = self.row.copy()
            self.xkind["id"] = "all"
        self.row = self.row.copy()
        self.row[: self.nof] = new_rows
