"""Run PySPH 1.0b2's own lid-driven cavity to its end and save its last frames' particles.

    benchmarks/pysph-env/bin/python benchmarks/vs_pysph/pysph_cavity_frames.py OUT.npz \
        --window W [--final-pfreq N] [PySPH options, e.g. --nx 50 --re 100 --tf 10
        --pfreq 220 --openmp]

Driven by ``benchmarks/vs_pysph_cavity_accuracy.py``. The example
(``pysph.examples.cavity``: transport-velocity scheme, quintic spline, h = dx, c0 = 10 U)
runs unchanged with the options given; its post-processing is not run (it needs matplotlib,
which the PySPH environment does not have). OUT.npz gets, for every output frame in the last
``W`` of simulated time, the fluid and solid particles' ``x``, ``y``, ``u``, ``v``, ``m``,
``rho`` and ``kind`` (0 fluid, 1 solid) in ``frame<i>_<name>``, with ``t``, ``h``,
``run_seconds``. ``--final-pfreq N``: over that last window, a frame every N steps instead
of every ``--pfreq`` (a post-step callback sets the solver's print frequency), as sphsim's
cavity writes its averaging window densely.
"""
import sys
import time

import numpy as np
from pysph.examples.cavity import LidDrivenCavity

out = sys.argv[1]
args = sys.argv[2:]
k = args.index("--window")
window = float(args[k + 1])
del args[k:k + 2]
final_pfreq = None
if "--final-pfreq" in args:
    k = args.index("--final-pfreq")
    final_pfreq = int(args[k + 1])
    del args[k:k + 2]
app = LidDrivenCavity()
t0 = time.perf_counter()
app.setup(args)
if final_pfreq:
    t_from = float(app.solver.tf) - window


    def densify(solver):
        if solver.t >= t_from - 0.5 * solver.dt and solver.pfreq != final_pfreq:
            solver.set_print_freq(final_pfreq)


    app.solver.add_post_step_callback(densify)
app.solve()
secs = time.perf_counter() - t0
frames = []
for name in app.output_files:   # read as plain npz, as the dam-break driver does
    with np.load(name, allow_pickle=True) as f:
        frames.append((float(f["solver_data"].item()["t"]), f["particles"].item()))
t_end = frames[-1][0]
dt = float(app.dt)
keep = [(t, p) for t, p in frames if t >= t_end - window - 0.5 * dt]
data = {"t": np.array([t for t, _ in keep]), "h": float(app.dx), "run_seconds": secs}
for i, (t, parts) in enumerate(keep):
    cols = {c: [] for c in ("x", "y", "u", "v", "m", "rho", "kind")}
    for kind, arr in ((0, "fluid"), (1, "solid")):
        a = parts[arr]["arrays"]
        for c in ("x", "y", "u", "v", "m", "rho"):
            cols[c].append(np.asarray(a[c], float))
        cols["kind"].append(np.full(len(a["x"]), kind))
    for c, v in cols.items():
        data[f"frame{i}_{c}"] = np.concatenate(v)
np.savez(out, **data)
