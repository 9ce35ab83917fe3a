"""§2: the Lennard-Jones backstop of a wall, along the wall's normal.

The seed's repulsion acts along each fluid–wall pair, f = D [(r0/r)^12 − (r0/r)^4] x_aw/r²
(:func:`sphsim.pairs.wall_pair`). Summed over a lattice of wall particles, it is not the same
at every point along the wall: a fluid particle that slides along the wall closer than the
wall spacing rides over the lattice's bumps, and the bumps, pushing it up and back, drag on
it. Where the wall pressure holds the fluid off the wall, as in the interior of a tank, no
particle comes that close; where it does not (at a free-surface contact line: a dam break's
surge tip, its column's edge against the wall), the drag slows the flow.

``backstop = "normal"`` (:class:`~sphsim.model.WCSPH`) makes the same repulsion a function
of the fluid particle's distance to the wall surface. Each wall particle w carries the
unit normal n_w of the surface it lies behind and its depth d_w under it
(``state.extra['wall_normal']``, ``['wall_depth']``, :func:`sphsim.walls.box_wall_geometry`
for a box), so that s_aw = n_w·x_aw − d_w is a's distance to that surface; then

    a_a += Σ_w w_aw φ(s_aw) n_w / Σ_w w_aw,   φ(s) = D [(s0/s)^12 − (s0/s)^4] / s for s < s0,

over a's wall neighbours (w the kernel, s0 the distance at which the first fluid row
starts, half a fluid spacing). Behind a flat wall every wall particle gives a the same s
and n, so the force is φ(s) n exactly, wherever a lies along the wall: no bumps, no drag.
At a corner it blends the two faces' normals by their kernel weights. s is floored at
s0/20, so that a particle that has reached the wall line is pushed back by a bounded
force. One gather over each fluid row's wall neighbours, after the force sweep.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernels import eval_f_select
from .neighbors import min_image

__all__ = ["normal_backstop"]

S_FLOOR = 0.05   # s is floored at S_FLOOR × s0 (see the module docstring)


# (14 arguments: the flat arrays and scalars of one gather, as the sweeps take theirs)
@njit(cache=True, parallel=True)
def normal_backstop(x, offsets, indices, tasks, n_fluid, normal, depth, L, breaks, coefs,
                    h, s0, D, out):
    """Add the normal backstop (module docstring) to ``out`` (n_fluid, d) for every fluid
    row of the CSR list (``offsets``, ``indices``; its rows in the ranges ``tasks``),
    over the row's wall neighbours (b ≥ n_fluid)."""
    d = x.shape[1]
    hinv = 1.0 / h
    sf = S_FLOOR * s0
    for t in prange(tasks.shape[0] - 1):
        f = np.empty(d)
        sep = np.empty(d)
        for a in range(tasks[t], tasks[t + 1]):
            wsum = 0.0
            for k in range(d):
                f[k] = 0.0
            for j in range(offsets[a], offsets[a + 1]):
                b = indices[j]
                if b < n_fluid:
                    continue
                r2 = 0.0
                s = -depth[b]
                for k in range(d):
                    sep[k] = min_image(x[a, k] - x[b, k], L[k])
                    r2 += sep[k] * sep[k]
                    s += sep[k] * normal[b, k]
                w = eval_f_select(np.sqrt(r2) * hinv, breaks, coefs)
                wsum += w
                if s < s0:
                    s = max(s, sf)
                    q4 = (s0 / s) ** 4
                    c = w * D * (q4 * q4 * q4 - q4) / s
                    for k in range(d):
                        f[k] += c * normal[b, k]
            if wsum > 0.0:
                for k in range(d):
                    out[a, k] += f[k] / wsum
