"""What one core of this machine can do, measured: the limits a sweep's pair rate is read against.

A sweep's time per pair is set by some mix of arithmetic (the kernel, a square root, a few
divisions, tens of multiply-adds), loads of the neighbour's fields (gathered through the
neighbour list, mostly from cache: the particles are sorted by cell) and the loop's own
overhead. Each figure below isolates one of those on one core, compiled by Numba exactly as
sphsim's sweeps are (``fastmath`` limited to reassociation where a sum is reduced):

- ``add latency``: a chain of dependent float64 additions, ns per addition. An Intel core
  since Skylake adds in 4 cycles, so 4 / latency is the clock the chain ran at (GHz).
- ``vector flop/s``: four degree-16 Horner polynomials of each element of an array in L1
  (independent elements, so the compiler vectorises across them, and four independent
  chains, so the additions' latency is hidden): 131 flops per element, no fused
  multiply-add (sphsim compiles without contraction).
- ``sqrt + div``: ``1 / sqrt(x)`` of each element of an array in L1, as Numba compiles it
  (scalar: its square root keeps NumPy's semantics), ns each: a sweep takes one square
  root and one or two divisions per pair.
- ``triad``: STREAM's a = b + s·c over arrays far larger than the caches, GB/s counted as
  STREAM counts (24 bytes an element).
- ``chase N``: a random cyclic permutation of N bytes followed pointer by pointer: the
  latency of one load that misses every cache smaller than N (L1 32–48 KiB, L2 1–2 MiB,
  L3 tens of MiB on the machines here).
- ``×2 threads``: the flop and triad loops on every thread at once, each thread its own
  copy of the work, as the aggregate rate over the one-thread rate: about 2 where the two
  threads have a core each, about 1 where they share one core's units (hyperthreads of one
  core presented as two) or a shared resource such as the memory bus limits them.
- ``gather N``: the sum of x[idx[i]] over 4,096 random independent indices (int32, as a
  neighbour list holds them, the list itself in L1) into N bytes, repeated: ns per
  element when the core can overlap the misses, the situation of a neighbour gather —
  compiled as the sweeps are (reassociated, vectorised: the vector gather instruction of
  AVX2 / AVX-512) and as a scalar loop (``scalar``: one load an element). Where the
  vector form is the slower, the core's gather instruction is slow (on Intel cores from
  Skylake to Ice Lake, the microcode that mitigates Gather Data Sampling makes it several
  times slower).

Every figure is the best of ``--repeat`` timings (wall clock) after one warm call.
``python benchmarks/bench_machine.py [--quick] [--repeat 5]``
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import sphsim  # noqa: F401  (first: compiles as sphsim does, sphsim.compilation)
import numba
from numba import njit, prange

_FM = {"reassoc"}


@njit(cache=True)
def _add_chain(n, c):
    s = 0.0
    for _ in range(n):
        s = s + c
    return s


@njit(cache=True)
def _horner(x, y, reps):
    for _ in range(reps):
        for i in range(x.shape[0]):
            t = x[i]
            v0 = v1 = v2 = v3 = 1.0
            for _k in range(16):     # four independent chains: latency hidden
                v0 = v0 * t + 0.5
                v1 = v1 * t + 0.25
                v2 = v2 * t + 0.125
                v3 = v3 * t + 0.0625
            y[i] = (v0 + v1) + (v2 + v3)


@njit(cache=True, parallel=True)
def _horner_threads(x, y, reps):
    """_horner on each row of x, one row a thread: the same work on every core at once."""
    for r in prange(x.shape[0]):
        _horner(x[r], y[r], reps)


@njit(cache=True, parallel=True)
def _triad_threads(a, b, c, s):
    for r in prange(a.shape[0]):
        _triad(a[r], b[r], c[r], s)


@njit(cache=True)
def _rsqrt(x, y, reps):
    for _ in range(reps):
        for i in range(x.shape[0]):
            y[i] = 1.0 / np.sqrt(x[i])


@njit(cache=True)
def _triad(a, b, c, s):
    for i in range(a.shape[0]):
        a[i] = b[i] + s * c[i]


@njit(cache=True)
def _chase(nxt, steps):
    j = 0
    for _ in range(steps):
        j = nxt[j]
    return j


@njit(cache=True, fastmath=_FM)
def _gather(x, idx, reps):
    s = 0.0
    for _ in range(reps):
        for i in range(idx.shape[0]):
            s += x[idx[i]]
    return s


@njit(cache=True)
def _gather_scalar(x, idx, reps):
    """_gather as four independent in-order sums (no reassociation, so no vector gather
    instruction: one scalar load an element, the additions' latency hidden)."""
    s0 = s1 = s2 = s3 = 0.0
    for _ in range(reps):
        for i in range(0, idx.shape[0] - 3, 4):
            s0 += x[idx[i]]
            s1 += x[idx[i + 1]]
            s2 += x[idx[i + 2]]
            s3 += x[idx[i + 3]]
    return (s0 + s1) + (s2 + s3)


def _best(fn, repeat):
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _cycle(n_bytes, rng):
    """A single random cycle through n_bytes / 8 int64 slots (Sattolo's shuffle order)."""
    n = max(n_bytes // 8, 2)
    order = rng.permutation(n)
    nxt = np.empty(n, np.int64)
    nxt[order[:-1]] = order[1:]
    nxt[order[-1]] = order[0]
    return nxt


def measure(quick: bool = False, repeat: int = 5) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    n = 10**7 if quick else 10**8
    t = _best(lambda: _add_chain(n, 1e-9), repeat)
    ns = t / n * 1e9
    rows.append({"figure": "add latency", "value": ns, "unit": "ns",
                 "note": f"{4.0 / ns:.2f} GHz at 4 cycles an addition"})
    x = rng.uniform(0.5, 1.0, 2048)
    y = np.empty_like(x)
    reps = 2000 if quick else 20000
    t = _best(lambda: _horner(x, y, reps), repeat)
    flops = 131 * x.size * reps / t / 1e9
    rows.append({"figure": "vector flop/s", "value": flops,
                 "unit": "Gflop/s", "note": "4 × degree-16 Horner, 2,048 doubles in L1"})
    t = _best(lambda: _rsqrt(x, y, reps), repeat)
    rows.append({"figure": "sqrt + div", "value": t / (x.size * reps) * 1e9, "unit": "ns",
                 "note": "1/sqrt(x), per element"})
    nt = numba.get_num_threads()
    if nt > 1:
        xs, ys = np.tile(x, (nt, 1)), np.empty((nt, x.size))
        t2 = _best(lambda: _horner_threads(xs, ys, reps), repeat)
        rows.append({"figure": f"flop ×{nt} threads", "value": 131 * xs.size * reps / t2 / 1e9 / flops,
                     "unit": "×", "note": "aggregate over one thread"})
    m = 2**22 if quick else 2**24
    a, b, c = np.zeros(m), rng.random(m), rng.random(m)
    t = _best(lambda: _triad(a, b, c, 3.0), repeat)
    bandwidth = 24 * m / t / 1e9
    rows.append({"figure": "triad", "value": bandwidth, "unit": "GB/s",
                 "note": f"3 arrays of {8 * m >> 20} MiB"})
    if nt > 1:
        a2, b2, c2 = (np.tile(v[: m // nt], (nt, 1)) for v in (a, b, c))
        t2 = _best(lambda: _triad_threads(a2, b2, c2, 3.0), repeat)
        rows.append({"figure": f"triad ×{nt} threads", "value": 24 * a2.size / t2 / 1e9 / bandwidth,
                     "unit": "×",
                     "note": "aggregate over one thread"})
    sizes = [2**14, 2**19, 2**24] + ([] if quick else [2**29])
    for nb in sizes:
        nxt = _cycle(nb, rng)
        steps = 2 * 10**6 if quick else 10**7
        t = _best(lambda: _chase(nxt, steps), max(2, repeat // 2))
        rows.append({"figure": f"chase {_size(nb)}", "value": t / steps * 1e9, "unit": "ns",
                     "note": "dependent loads, per load"})
    for nb in sizes:
        xs = rng.random(nb // 8)
        idx = rng.integers(0, xs.size, 4096).astype(np.int32)   # 16 KiB: in L1
        reps = 250 if quick else 2500
        t = _best(lambda: _gather(xs, idx, reps), max(2, repeat // 2))
        rows.append({"figure": f"gather {_size(nb)}", "value": t / (idx.size * reps) * 1e9,
                     "unit": "ns", "note": "independent random loads, vectorised, per element"})
        t = _best(lambda: _gather_scalar(xs, idx, reps), max(2, repeat // 2))
        rows.append({"figure": f"gather {_size(nb)} scalar",
                     "value": t / (idx.size * reps) * 1e9,
                     "unit": "ns", "note": "independent random loads, scalar, per element"})
    return rows


def _size(nb):
    return f"{nb >> 20} MiB" if nb >= 2**20 else f"{nb >> 10} KiB"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args(argv)
    rows = measure(a.quick, a.repeat)
    print(f"{'figure':<16}{'value':>10}  unit     note")
    for r in rows:
        print(f"{r['figure']:<16}{r['value']:>10.3g}  {r['unit']:<8} {r['note']}")
    return {"rows": rows}


if __name__ == "__main__":
    main()
