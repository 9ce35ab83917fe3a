"""Compile every sphsim.gpu kernel to PTX for compute capability 9.0 (H100) with NVVM, without a GPU:
the check that the device code types and compiles for the real target, which the simulator
(Python) does not make. Needs numba-cuda with the CUDA toolkit wheels (pip install
'sphsim[gpu]'). numba-cuda asks the current device for its compute capability when it compiles
a device function; with no driver that query is answered here with 9.0.

    python tools/gpu_ptx.py
"""
import numpy as np, numba
from numba import cuda
from sphsim.runner import configure
from sphsim.forces import SweepSpec
from sphsim.gpu import sweeps as sw, elementwise as ew, search as se, health as he
T = numba.typeof
import numba.cuda.dispatcher as _d
from types import SimpleNamespace
_d.get_current_device = lambda: SimpleNamespace(compute_capability=(9, 0))  # (no driver here: device functions ask for the target's CC)
def ptx(k, *args):
    sig = tuple(T(a) for a in args)
    p, _ = cuda.compile_ptx(k.py_func, sig, cc=(9, 0))
    return len(p)
n, nf = 100, 60
tot = 0
for d in (2, 3):
  for G in (np.float64, np.float32):
    X = np.zeros((n, d)); Xg = X.astype(G); v = np.zeros(n); vg = v.astype(G)
    I = np.zeros(n, np.int32); NB = np.zeros((8, n), np.int32)
    for case in (["cavity", "dam_break", "poiseuille", "taylor_green"] if d == 2 else ["cavity3d", "hydrostatic3d", "taylor_green3d", "dam_break3d"]):
      mod, cfg = configure(case, overrides={"nx": 16})
      m = mod.build(cfg).model
      for force, drho, gc, stress in ((True, False, True, True), (True, False, False, False), (False, True, False, False)):
        spec = SweepSpec(dim=d, periodic=tuple(bool(x > 0) for x in m.box), walls=True, force=force, drho=drho, grad_c=gc,
            viscous=m.nu > 0, morris=m.viscous == "morris", lj=m.lj_D > 0, walls_in_pressure=bool(m.wall.walls_in_pressure),
            mirror=bool(m.wall.mirror), stress=stress, k_one=m.k == 1.0, delta=m._delta_dc > 0, uniform_mass=True, kernel=m.kernel.name)
        f = sw.make_sweep(spec, m.kernel, body=True)
        tot += ptx(f, Xg, Xg, Xg, vg, vg, vg, vg, vg, vg, nf, I, NB, np.zeros(d), 0.1, 0.1, 1.0, 1.0, 1.0, 0.1,
                   np.zeros((1, d)), np.zeros(1), 0.0, 0.1, np.zeros(d), Xg, np.zeros(d), np.zeros((nf, d)), np.zeros(nf), np.zeros((nf, d)))
      tot += ptx(sw.make_wall_state(m.kernel), X, X, v, v, nf, n, I, NB, np.zeros(d), 0.1, np.zeros(d), np.zeros(4), Xg)
    tot += ptx(sw.factors, v, v, v, 1.0, n, vg, vg, vg, vg)
    tot += ptx(ew.copy2, Xg, X, 0, n) + ptx(ew.copy1, vg, v, 0, n) + ptx(ew.advance2, Xg, X, X, n, 0.1)
  X = np.zeros((n, d)); v = np.zeros(n)
  tot += ptx(sw.tait_fluid, v, v, n, 1.0, 10.0, 7.0, -1.0)
  tot += ptx(ew.drift, X, X, v, v, n, 0.1, np.zeros(d), True) + ptx(ew.advance1, v, v, v, n, 0.1) + ptx(ew.advance2, X, X, X, n, 0.1)
  tot += ptx(ew.add2, X, X, X, n) + ptx(ew.max_speed2, X, n, np.zeros(1)) + ptx(ew.max_displacement2, X, X, np.zeros(d), n, np.zeros(1))
  tot += ptx(ew.shift_velocity, X, n, -1.0, np.zeros(1), X) + ptx(ew.set1, np.zeros(1), 0, 0.0)
  tot += ptx(ew.permute1, v, v, np.zeros(n, np.int32), nf, n) + ptx(ew.permute2, X, X, np.zeros(n, np.int32), nf, n)
  tot += ptx(ew.permute1, np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n, np.int32), nf, n)
  tot += ptx(he._scan, X, X, v, n, 1.0, 0.1, np.zeros(d), np.zeros(d), np.zeros(3, np.int64))
  L3 = np.zeros(3); lo = np.zeros(3); nc = np.ones(3, np.int64); st = np.zeros(10, np.int64)
  tot += ptx(se._bounds, X, n, d, lo, lo) + ptx(se._bin, X, n, d, lo, lo, nc, np.zeros(n, np.int64), np.zeros(9, np.int32))
  for w in (se._COUNT, se._FILL):
    tot += ptx(w, X, n, nf, d, L3, lo, lo, nc, st, np.zeros(n, np.int32), 1.0, np.zeros(n, np.int32), np.zeros((8, n), np.int32), np.zeros(1, np.int64))
tot += ptx(se._scan_chunks, np.zeros(9, np.int32), 9, 2, st, np.zeros(5, np.int64)) + ptx(se._scan_totals, np.zeros(5, np.int64), 5)
tot += ptx(se._scan_add, st, 9, 2, np.zeros(5, np.int64), np.zeros(9, np.int32)) + ptx(se._scatter, np.zeros(n, np.int64), n, st, np.zeros(9, np.int32), np.zeros(n, np.int32))
tot += ptx(se._sort_cells, st, 9, np.zeros(n, np.int32)) + ptx(se._zero_int, np.zeros(9, np.int32), 9)
print("all kernels compiled to PTX, total chars", tot)
