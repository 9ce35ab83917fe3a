"""Launch geometry and the block reductions shared by the device kernels.

Every kernel is a grid-stride loop: on a device, one item per thread (blocks of 128
threads, 4 warps); under the simulator, which runs each thread as a Python thread, one
block of 4 threads does all the items.
"""
from __future__ import annotations

from numba import cuda

from . import simulated

SIM = simulated()
TPB = 1 if SIM else 128          # threads per block (a power of two: the reductions)
RED_BLOCKS = 1024                # at most this many blocks in a grid-stride reduction


def blocks(n: int) -> int:
    """Blocks of TPB threads that cover n items (at least one). Every kernel loops over its
    items with a grid stride, so a smaller grid is correct too: the simulator, whose every
    thread is a Python thread, runs one block."""
    if SIM:
        return 1
    return max(1, (int(n) + TPB - 1) // TPB)


@cuda.jit(device=True)
def block_max(sh, v):
    """The maximum of v over the block's threads (shared array ``sh`` of TPB entries);
    every thread must call it. A NaN loses to any number (as fmax), so that a reduction
    over finite data is exact and order-independent."""
    t = cuda.threadIdx.x
    sh[t] = v
    cuda.syncthreads()
    s = TPB // 2
    while s > 0:
        if t < s:
            o = sh[t + s]
            if o > sh[t] or not (sh[t] == sh[t]):
                sh[t] = o
        cuda.syncthreads()
        s //= 2
    r = sh[0]
    cuda.syncthreads()   # (sh is reused by the caller's next reduction)
    return r


@cuda.jit(device=True)
def block_min(sh, v):
    """The minimum of v over the block's threads (as :func:`block_max`)."""
    return -block_max(sh, -v)


def grid_reduce_size(n: int) -> int:
    """Blocks of a grid-stride reduction over n items."""
    return min(RED_BLOCKS, blocks(n))
