"""Compile every sphsim.gpu kernel to PTX for compute capability 9.0 (H100) with NVVM, without
a GPU: the check that the device code types and compiles for the real target, which the
simulator (Python) does not make. Needs numba-cuda with the CUDA toolkit wheels
(pip install 'sphsim[gpu]'). numba-cuda asks the current device for its compute capability
when it compiles a device function; with no driver, that query is answered here with 9.0.

    python tools/gpu_ptx.py
"""
from types import SimpleNamespace

import numba
import numba.cuda.dispatcher as _dispatcher
import numpy as np
from numba import cuda

from sphsim.forces import SweepSpec
from sphsim.gpu import elementwise as ew, health as he, search as se, sweeps as sw
from sphsim.runner import configure

_dispatcher.get_current_device = lambda: SimpleNamespace(compute_capability=(9, 0))
CASES = {2: ["cavity", "dam_break", "poiseuille", "taylor_green"],
         3: ["cavity3d", "hydrostatic3d", "taylor_green3d", "dam_break3d"]}
N, NF = 100, 60


def ptx(kernel, *args) -> int:
    """Compile ``kernel`` for the types of ``args``; the PTX's length."""
    sig = tuple(numba.typeof(a) for a in args)
    return len(cuda.compile_ptx(kernel.py_func, sig, cc=(9, 0))[0])


def sweeps(d, G) -> int:
    X, v = np.zeros((N, d), G), np.zeros(N, G)
    I, NB, z = np.zeros(N, np.int32), np.zeros((8, N), np.int32), np.zeros(d)
    tot = 0
    for case in CASES[d]:
        mod, cfg = configure(case, overrides={"nx": 16})
        m = mod.build(cfg).model
        for force, drho, grad_c, stress in ((True, False, True, True),
                                            (True, False, False, False),
                                            (False, True, False, False)):
            spec = SweepSpec(
                dim=d, periodic=tuple(bool(x > 0) for x in m.box), walls=True, force=force,
                drho=drho, grad_c=grad_c, viscous=m.nu > 0, morris=m.viscous == "morris",
                lj=m.lj_D > 0, walls_in_pressure=bool(m.wall.walls_in_pressure),
                mirror=bool(m.wall.mirror), stress=stress, k_one=m.k == 1.0,
                delta=m._delta_dc > 0, uniform_mass=True, kernel=m.kernel.name)
            f = sw.make_sweep(spec, m.kernel, body=True)
            tot += ptx(f, X, X, X, v, v, v, v, v, v, NF, I, NB, z, 0.1, 0.1, 1.0, 1.0, 1.0,
                       0.1, np.zeros((1, d)), np.zeros(1), 0.0, 0.1, z, X, z,
                       np.zeros((NF, d)), np.zeros(NF), np.zeros((NF, d)))
        x64, v64 = np.zeros((N, d)), np.zeros(N)
        for lj in (False, True):
            tot += ptx(sw.make_wall_state(m.kernel, lj), x64, x64, v64, v64, v64, NF, N, I,
                       NB, z, 0.1, z, np.zeros(4), X, v64, True)
    x64, v64 = np.zeros((N, d)), np.zeros(N)
    tot += ptx(sw.factors, v64, v64, v64, 1.0, N, v, v, v, v)
    tot += ptx(ew.copy2, X, x64, 0, N) + ptx(ew.copy1, v, v64, 0, N)
    tot += ptx(ew.advance2, X, x64, x64, N, 0.1)
    return tot


def elementwise(d) -> int:
    X, v, z, o = np.zeros((N, d)), np.zeros(N), np.zeros(d), np.zeros(N, np.int32)
    s1 = np.zeros(1)
    return (ptx(sw.tait_fluid, v, v, N, 1.0, 10.0, 7.0, -1.0)
            + ptx(ew.drift, X, X, v, v, N, 0.1, z, True) + ptx(ew.advance1, v, v, v, N, 0.1)
            + ptx(ew.advance2, X, X, X, N, 0.1) + ptx(ew.add2, X, X, X, N)
            + ptx(ew.max_speed2, X, N, s1) + ptx(ew.max_displacement2, X, X, z, N, s1)
            + ptx(ew.shift_velocity, X, N, -1.0, s1, X) + ptx(ew.set1, s1, 0, 0.0)
            + ptx(ew.permute1, v, v, o, NF, N) + ptx(ew.permute2, X, X, o, NF, N)
            + ptx(ew.permute1, np.zeros(N, np.int64), np.zeros(N, np.int64), o, NF, N)
            + ptx(he._scan, X, X, v, N, 1.0, 0.1, z, z, np.zeros(3, np.int64)))


def search(d) -> int:
    X, g3, nc = np.zeros((N, d)), np.zeros(3), np.ones(3, np.int64)
    st, o = np.zeros(10, np.int64), np.zeros(N, np.int32)
    tot = ptx(se._bounds, X, N, d, g3, g3)
    tot += ptx(se._bin, X, N, d, g3, g3, nc, np.zeros(N, np.int64), np.zeros(9, np.int32))
    for walk in (se._COUNT, se._FILL):
        tot += ptx(walk, X, N, NF, d, g3, g3, g3, nc, st, o, 1.0, o,
                   np.zeros((8, N), np.int32), np.zeros(1, np.int64))
    return tot


def scan() -> int:
    st, t, c = np.zeros(10, np.int64), np.zeros(5, np.int64), np.zeros(9, np.int32)
    return (ptx(se._scan_chunks, c, 9, 2, st, t) + ptx(se._scan_totals, t, 5)
            + ptx(se._scan_add, st, 9, 2, t, c)
            + ptx(se._scatter, np.zeros(N, np.int64), N, st, c, np.zeros(N, np.int32))
            + ptx(se._sort_cells, st, 9, np.zeros(N, np.int32)) + ptx(se._zero_int, c, 9))


def main() -> int:
    tot = scan()
    for d in (2, 3):
        tot += elementwise(d) + search(d)
        for G in (np.float64, np.float32):
            tot += sweeps(d, G)
    print(f"every kernel compiled to PTX for sm_90 ({tot} characters)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
