"""Probes over MPI ranks: the samples one process takes, bit for bit, written by rank 0.

A :class:`DistributedProbe` wraps a probe of :mod:`sphsim.probes` so that
:class:`~sphsim.probes.ProbeSet` schedules it on every rank (sampling is collective: the
schedule is one of simulated time, the same on every rank) and rank 0 alone writes its file.
Each kind computes its value from the same numbers in the same order as one process does:

- point and gauge probes: each rank selects its owned fluid particles near the point (or the
  gauge's line) by the probe's own test (:meth:`~sphsim.probes.PointProbe.subset`, a
  per-particle test), rank 0 gathers them into single-process row order and evaluates the
  interpolation there (:meth:`~sphsim.probes.PointProbe.evaluate`); a gauge's vertical
  extent is the min / max over the ranks (exact);
- force probes: the solid's centroid from its particles' positions gathered into the
  solid's order (the moment's centre), then each rank's pair terms of its owned fluid rows
  (:meth:`~sphsim.probes.ForceProbe.pair_terms`: the pair terms of §5 and §2 over the
  single-process neighbour rows), gathered and put into fluid-row order — a stable sort
  keeps each row's neighbour order — and summed in that order on rank 0;
- energy probes: the owned fluid's masses and velocities gathered into row order and
  summed as one process sums them.

Resuming continues the files from the checkpoint's step whatever the number of ranks that
wrote them, as in one process (:class:`~sphsim.probes.ProbeSet`).
"""
from __future__ import annotations

import numpy as np

from ..config import ConfigError
from ..probes import EnergyProbe, ForceProbe, GaugeProbe, PointProbe

__all__ = ["DistributedProbe", "check"]


def _merge(dom, sub: dict):
    """The ranks' pieces ``sub`` (arrays with ``"rows"``, their single-process rows) in row
    order on rank 0 (None elsewhere); a stable sort keeps each rank's order within a row."""
    got = dom.comm.gather(sub, root=0)
    if dom.rank != 0:
        return None
    rows = np.concatenate([g["rows"] for g in got])
    order = np.argsort(rows, kind="stable")
    return {k: np.concatenate([g[k] for g in got])[order] for k in sub
            if isinstance(sub[k], np.ndarray)}


def check(probe) -> None:
    """ConfigError unless ``probe`` is of a kind sampled over ranks (those of
    :mod:`sphsim.probes`; a probe class of a case's own runs in one process)."""
    if not isinstance(probe, (PointProbe, GaugeProbe, ForceProbe, EnergyProbe)):
        raise ConfigError(f"probe '{probe.name}' ({type(probe).__name__}) has no sampling "
                          "over MPI ranks; run it in one process")


class DistributedProbe:
    """A probe of :mod:`sphsim.probes` sampled over the ranks of ``dom`` (a
    :class:`~sphsim.parallel.domain.Domain`): :meth:`sample` returns its values on rank 0,
    None on the other ranks (see the module docstring)."""

    def __init__(self, probe, dom):
        check(probe)
        self.probe = probe
        self.dom = dom
        self.name, self.kind, self.every = probe.name, probe.kind, probe.every
        self._solid_pos = None

    def columns(self, dim):
        return self.probe.columns(dim)

    def describe(self) -> str:
        return self.probe.describe()

    def sample(self, sim):
        p, st, md, dom = self.probe, sim.state, sim.model, self.dom
        if isinstance(p, PointProbe):
            sim.integrator.sync(st)      # pressure consistent with the density
            return self._near(p, st, md)
        if isinstance(p, GaugeProbe):
            return self._near(p, st, md)
        if isinstance(p, ForceProbe):
            sim.integrator.sync(st)      # neighbours, wall pressure and ghost velocity
            return self._force(p, st, md)
        sub = {"rows": dom.row[: dom.nof], "m": st.m[: dom.nof], "u": st.u[: dom.nof]}
        g = _merge(dom, sub)
        return None if g is None else p.evaluate(g["m"], g["u"])

    def _near(self, p, st, md):
        dom = self.dom
        sub = p.subset(st, dom.nof, md)
        sub["rows"] = dom.row[sub["rows"]]
        g = _merge(dom, sub)
        if isinstance(p, GaugeProbe):
            ext = dom.comm.gather(sub["extent"], root=0)
            if g is not None:
                g["extent"] = (min(e[0] for e in ext), max(e[1] for e in ext))
        return None if g is None else p.evaluate(g, md)

    def _force(self, p, st, md):
        dom = self.dom
        if self._solid_pos is None:       # single-process row -> position among indices
            self._solid_pos = np.full(dom.N, -1, dtype=np.int64)
            self._solid_pos[p.indices] = np.arange(p.indices.size)
        k = self._solid_pos[dom.row]
        in_solid = k >= 0
        own = dom.owned_index()
        mine = own[in_solid[own]]
        got = dom.comm.gather((k[mine], st.x[mine]), root=0)
        centre = None
        if dom.rank == 0:
            xs = np.empty((p.indices.size, st.dim))
            for which, x in got:
                xs[which] = x
            centre = xs.mean(axis=0)     # (the solid's particles in their order, as in one
        centre = dom.comm.bcast(centre, root=0)             # process)
        owner, terms = p.pair_terms(st, md, dom.nof, in_solid, centre)
        g = _merge(dom, {"rows": dom.row[owner], "terms": terms})
        return None if g is None else p.total(g["terms"], st.dim)
