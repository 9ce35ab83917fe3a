"""Solids over MPI ranks: prescribed motions placed on each rank's rows, and the leak check.

A moving solid (:class:`~sphsim.motion.SolidMotion`) names its wall particles by their
single-process rows, which are the walls' global ids (the fluid comes first and only the
fluid is ever reordered). :class:`LocalMotions` finds, after each rebuild of the local
layout, which local rows — owned walls and halo walls alike — hold particles of each solid,
and places them from the motion law at the times the integrator asks (mid-step and end of
step, §3). Every rank evaluates the law itself, so a halo wall is placed exactly as its
owner places it and needs no message; each particle gets the very values one process gives
it (:meth:`~sphsim.motion.SolidMotion.apply` with ``rows``), so a run with moving solids
stays the one-process run bit for bit.

:class:`DistributedLeakCheck` is :class:`~sphsim.monitors.LeakCheck` over the owned fluid of
every rank: the deepest fluid particle inside a solid (the lowest single-process row among
equals, as ``argmax`` picks it in one process) is the one reported, on every rank alike.
"""
from __future__ import annotations

import numpy as np

from ..config import ConfigError

__all__ = ["LocalMotions", "DistributedLeakCheck"]


class LocalMotions:
    """The motions of a run over the local rows of the domain ``dom``
    (:class:`~sphsim.parallel.domain.Domain`); each motion must be bound to the whole
    set-up state already (:meth:`~sphsim.motion.SolidMotion.bind`)."""

    def __init__(self, dom, motions):
        self.dom = dom
        self.motions = list(motions)
        self._pos = []          # per motion: wall id - NF -> position among its indices
        for mo in self.motions:
            w = mo.indices - dom.NF
            if w.size and (w.min() < 0 or w.max() >= dom.N - dom.NF):
                raise ConfigError(f"the motion of '{mo.name}' names particles that are not "
                                  "wall particles")
            pos = np.full(dom.N - dom.NF, -1, dtype=np.int64)
            pos[w] = np.arange(w.size)
            self._pos.append(pos)
        self._row = None
        self._sel = []

    def _selection(self):
        """Per motion (local rows, positions among its indices), for the current layout."""
        dom = self.dom
        if self._row is not dom.row:          # (a rebuild or a reorder replaced the rows)
            nfl = dom.nfl
            wall_ids = dom.row[nfl:] - dom.NF
            self._sel = []
            for pos in self._pos:
                k = pos[wall_ids]
                keep = np.nonzero(k >= 0)[0]
                self._sel.append((nfl + keep, k[keep]))
            self._row = dom.row
        return self._sel

    def place(self, state, t: float) -> None:
        """Every solid's local particles at time ``t``: positions and velocities."""
        for mo, (rows, which) in zip(self.motions, self._selection()):
            mo.apply(state, t, rows=rows, which=which)


class DistributedLeakCheck:
    """:class:`~sphsim.monitors.LeakCheck` over the ranks (see the module docstring):
    ``solids`` the case's, ``health`` the run's :class:`~sphsim.monitors.HealthCheck`."""

    def __init__(self, dom, solids, health):
        self.dom = dom
        self.solids = list(solids)
        self.health = health

    def _deepest(self, st, solid):
        """(depth, row, id) of the deepest owned fluid particle past the solid's margin."""
        dom = self.dom
        x = st.x[: dom.nof]
        xs = x if solid.motion is None else solid.motion.to_body(x, st.time)
        depth = -solid.shape.sdf(xs)
        if not depth.size:
            return None
        dmax = float(depth.max())
        if not dmax > solid.margin:
            return None
        at = np.nonzero(depth == dmax)[0]
        a = int(at[np.argmin(dom.row[at])])
        ids = st.extra.get("id")
        return (dmax, int(dom.row[a]), int(ids[a]) if ids is not None else int(dom.row[a]))

    def __call__(self, sim):
        st = sim.state
        h = self.health
        for solid in self.solids:
            found = [f for f in self.dom.comm.allgather(self._deepest(st, solid)) if f]
            if not found:
                continue
            depth, _, pid = min(found, key=lambda f: (-f[0], f[1]))
            msg = (f"step {st.step}, t = {st.time:.6g}: particle {pid}: fluid particle "
                   f"{depth:.3g} inside solid '{solid.name}' (through its wall)")
            if h.action == "warn":
                if solid.name not in h._warned:
                    h._warned.add(solid.name)
                    if self.dom.rank == 0:
                        print(f"sphsim: warning: {msg}", file=h.stream)
                continue
            h.problem = msg
            return f"blow-up: {msg}"
        return None
