"""Distributed-memory runs over MPI ranks (optional extra ``mpi``: mpi4py and an MPI library).

``mpiexec -n N sphsim run CASE --out DIR`` runs one simulation over N processes: the
particles are split into subdomains of the neighbour-search cells (:mod:`.decomp`), each rank
steps the fluid it owns with the very sweeps of the single-process path over a local state
of its owned particles and a halo copied from its neighbours (:mod:`.domain`,
:mod:`.model`), and rank 0 gathers each frame and checkpoint into the single-process layout
(:mod:`.driver`), so the result and the checkpoint are those of a one-process run: a
checkpoint written by N ranks resumes on any number.

:func:`world` says whether this process is one of several MPI ranks; it imports mpi4py only
when an MPI launcher's environment is present, so a plain run never loads MPI.
"""
from __future__ import annotations

import os

__all__ = ["world", "is_root"]

# the variables MPICH's Hydra, Open MPI, PMIx and Slurm's srun set in each rank's environment
_LAUNCHER_VARS = ("PMI_SIZE", "PMI_RANK", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK",
                  "MPI_LOCALNRANKS", "SLURM_STEP_NUM_TASKS")


def world():
    """COMM_WORLD if this process runs under MPI with more than one rank, else None
    (mpi4py absent, no launcher, or a single rank: the single-process path runs)."""
    if not any(v in os.environ for v in _LAUNCHER_VARS):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        return None
    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


def is_root() -> bool:
    """True unless this process is a rank other than 0 of a multi-rank run."""
    comm = world()
    return comm is None or comm.Get_rank() == 0
