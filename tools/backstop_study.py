"""A Lennard-Jones backstop without the wall lattice's corrugation, for the dam break: the
study behind docs/validation.md's note on the backstop. It runs ``dam_break`` with the
Adami walls' pair backstop off (``wall_backstop = false``) and adds, in this process only,
a repulsion along each wall particle's normal n_w as a function of the fluid particle's
distance to the wall surface, s = n_w·(x_a − x_w) − depth_w (the same for every wall
particle of a flat wall, wherever a lies along it), Shepard-weighted over a's wall
neighbours:

    a_a += Σ_w w_aw D [(s0/s)^12 − (s0/s)^4]/s n_w / Σ_w w_aw        for s < s0,

s0 = dx/2 (where the first fluid row starts), D the backstop's 5 g 2a; then prints the
validation rows:

    PYTHONPATH=src python tools/backstop_study.py NX OUT ['{"nu": 0}']
"""
import json
import math
import sys

import numpy as np
from numba import njit, prange

import sphsim.model as M
from sphsim.kernels import eval_f
from sphsim.runner import run_case
from sphsim.walls import box_wall_geometry


@njit(parallel=True, cache=False)
def normal_backstop(x, offsets, indices, nf, normal, depth, breaks, coefs, h, s0, D, out):
    hinv = 1.0 / h
    for a in prange(nf):
        f0 = f1 = wsum = 0.0
        for j in range(offsets[a], offsets[a + 1]):
            b = indices[j]
            if b < nf:
                continue
            d0, d1 = x[a, 0] - x[b, 0], x[a, 1] - x[b, 1]
            w = eval_f(math.sqrt(d0 * d0 + d1 * d1) * hinv, breaks, coefs)
            if w <= 0.0:
                continue
            wsum += w
            s = d0 * normal[b, 0] + d1 * normal[b, 1] - depth[b]
            if s < s0:
                s = max(s, 0.05 * s0)
                q4 = (s0 / s) ** 4
                c = w * D * (q4 * q4 * q4 - q4) / s
                f0 += c * normal[b, 0]
                f1 += c * normal[b, 1]
        if wsum > 0.0:
            out[a, 0] += f0 / wsum
            out[a, 1] += f1 / wsum


GEOM = {}
orig_acceleration = M.WCSPH.acceleration


def acceleration(self, state, out=None, u_visc=None, grad_c=None, u_shift=None):
    out = orig_acceleration(self, state, out, u_visc, grad_c, u_shift)
    if "normal" not in GEOM:
        GEOM["normal"], GEOM["depth"] = box_wall_geometry(
            state.x, state.kind, [0.0, 0.0], [GEOM["W"], np.inf])
    nl, k = self.neighbors, self.kernel
    normal_backstop(state.x, nl.offsets, nl.indices, state.n_fluid, GEOM["normal"],
                    GEOM["depth"], k.breaks, k.coefs, self.h, 0.5 * self.dx, GEOM["D"], out)
    return out


def main() -> None:
    from sphsim.cases import dam_break
    nx, out = int(sys.argv[1]), sys.argv[2]
    over = {"nx": nx, "t_end": 0.2, "wall_backstop": False,
            **(json.loads(sys.argv[3]) if len(sys.argv) > 3 else {})}
    a = 0.05715   # the case's default column width
    GEOM.update(W=6.0 * a, D=5 * 9.81 * 2 * a)
    M.WCSPH.acceleration = acceleration
    sim = run_case("dam_break", out, overrides=over, overwrite=True, progress=False, threads=1)
    print("stop:", sim.stop_reason, sim.state.time)
    for r in dam_break.validate(out):
        print(r.get("validation"), "|", r.get("value"), "|", r.get("pass"))


if __name__ == "__main__":
    main()
