"""Compare two result directories frame by frame and checkpoint by checkpoint.

    python tools/compare_runs.py DIR_A DIR_B

Prints, for each frame both have, the largest relative difference of each field (``=`` where
the arrays are equal bit for bit), then the same for the final checkpoints' state and extra
arrays; exits 1 if anything differs. Used to show that a run over MPI ranks equals the
one-process run (docs/mpi.md).
"""
from __future__ import annotations

import sys

import numpy as np


def _diff(a, b) -> str:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return f"shapes {a.shape} / {b.shape}"
    if np.array_equal(a, b):
        return "="
    if a.dtype.kind not in "fc":
        return "differs"
    scale = max(float(np.max(np.abs(a))), 1e-300)
    return f"{float(np.max(np.abs(a - b))) / scale:.3e}"


def main(argv=None) -> int:
    from sphsim.io import open_result, read_checkpoint
    a, b = (argv or sys.argv[1:])[:2]
    ra, rb = open_result(a), open_result(b)
    same = ra.n_frames == rb.n_frames
    print(f"frames: {ra.n_frames} / {rb.n_frames}")
    for i in range(min(ra.n_frames, rb.n_frames)):
        fa, fb = ra.frame(i), rb.frame(i)
        row = {k: _diff(fa[k], fb[k]) for k in fa}
        same &= all(v == "=" for v in row.values())
        print(f"  frame {i}: " + ", ".join(f"{k} {v}" for k, v in row.items()))
    ca, _, _ = read_checkpoint(a)
    cb, _, _ = read_checkpoint(b)
    row = {k: _diff(getattr(ca, k), getattr(cb, k)) for k in ("x", "u", "m", "rho", "p")}
    row.update({f"extra.{k}": _diff(v, cb.extra[k]) if k in cb.extra else "missing"
                for k, v in ca.extra.items()})
    same &= all(v == "=" for v in row.values()) and ca.step == cb.step
    print(f"checkpoint (step {ca.step} / {cb.step}): "
          + ", ".join(f"{k} {v}" for k, v in row.items()))
    print("identical" if same else "DIFFERENT")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
