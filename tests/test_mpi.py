"""Runs over MPI ranks (sphsim.parallel) against the one-process run.

Each particle's neighbour sums run in the single-process order on every rank (the rows of
sphsim.parallel.nlist), so a run over 2 ranks must equal the 1-rank run bit for bit: the
frames and the final checkpoint (every state array, the integrator's carried rates
included) are compared with exact equality. Needs mpi4py and an mpiexec (the ``mpi``
extra); the decomposition's unit tests below run without them.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sphsim
from sphsim.io import open_result, read_checkpoint
from sphsim.neighbors import _SUB, _grid, find_neighbors, periodic_lengths
from sphsim.parallel import world
from sphsim.parallel.decomp import Decomposition
from sphsim.parallel.nlist import local_rows
from sphsim.runner import resume_case, run_case


def _mpiexec():
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        return None
    cand = Path(sys.executable).parent / "mpiexec"
    return str(cand) if cand.exists() else shutil.which("mpiexec")


MPIEXEC = _mpiexec()
needs_mpi = pytest.mark.skipif(MPIEXEC is None, reason="mpi4py or mpiexec not installed "
                               "(pip install 'sphsim[mpi]')")
SRC = str(Path(sphsim.__file__).resolve().parents[1])


def _mpirun(n, *args, timeout=120):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [MPIEXEC, "-n", str(n), sys.executable, "-m", "sphsim.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


def _same_run(a, b):
    """Frames at the same steps and the checkpoints equal, every array bit for bit."""
    ra, rb = open_result(a), open_result(b)
    assert ra.n_frames == rb.n_frames and ra.n_frames >= 2
    for i in range(ra.n_frames):
        fa, fb = ra.frame(i), rb.frame(i)
        for k in fa:
            assert np.array_equal(np.asarray(fa[k]), np.asarray(fb[k])), (i, k)
    ca, _, _ = read_checkpoint(a)
    cb, _, _ = read_checkpoint(b)
    assert (ca.step, ca.time) == (cb.step, cb.time)
    for k in ("x", "u", "m", "rho", "p", "kind"):
        assert np.array_equal(getattr(ca, k), getattr(cb, k)), k
    assert set(ca.extra) == set(cb.extra)
    for k in ca.extra:
        assert np.array_equal(ca.extra[k], cb.extra[k]), k
    return ca


def _one(case, out, **kw):
    # the gather sweep, as every rank's (the pair-once blocks would follow the decomposition)
    return run_case(case, out, progress=False, threads=1, checkpoint_seconds=None,
                    sweep="gather", **kw)


@needs_mpi
def test_cavity_two_ranks_equal_one_and_resume_on_one(tmp_path):
    """2D, Adami walls, a moving lid, shifting with its stress: 2 ranks = 1 rank bit for bit;
    the checkpoint the 2 ranks wrote resumes on 1 to the end state of an uninterrupted run."""
    _one("cavity", tmp_path / "one", overrides={"nx": 16}, steps=30)
    r = _mpirun(2, "run", "cavity", "--nx", "16", "--steps", "30", "--threads", "1",
                "--out", str(tmp_path / "two"), "--quiet")
    assert r.returncode == 0, r.stderr
    ck = _same_run(tmp_path / "one", tmp_path / "two")
    resume_case(tmp_path / "two", steps=60, progress=False, threads=1,
                checkpoint_seconds=None, sweep="gather")
    _one("cavity", tmp_path / "long", overrides={"nx": 16}, steps=60)
    cr, _, _ = read_checkpoint(tmp_path / "two")
    cl, _, _ = read_checkpoint(tmp_path / "long")
    assert cr.step == 60
    for k in ("x", "u", "rho", "p"):
        assert np.array_equal(getattr(cr, k), getattr(cl, k)), k
    assert cr.m.sum() == ck.m.sum()


@needs_mpi
def test_taylor_green_periodic_two_ranks_equal_one(tmp_path):
    """Doubly periodic, no walls: halos across the periodic faces; mass and momentum as in
    one process (the same bits)."""
    one = _one("taylor_green", tmp_path / "one", overrides={"nx": 16}, steps=40)
    r = _mpirun(2, "run", "taylor_green", "--nx", "16", "--steps", "40", "--threads", "1",
                "--out", str(tmp_path / "two"), "--quiet")
    assert r.returncode == 0, r.stderr
    ck = _same_run(tmp_path / "one", tmp_path / "two")
    st = one.state
    assert np.array_equal((ck.m[:, None] * ck.u).sum(axis=0),
                          (st.m[:, None] * st.u).sum(axis=0))


@needs_mpi
def test_hydrostatic3d_two_ranks_equal_one_and_resume_on_two(tmp_path):
    """3D, walls on five sides, gravity and a free surface; a 1-rank checkpoint resumed on
    2 ranks."""
    _one("hydrostatic3d", tmp_path / "one", overrides={"nx": 6}, steps=40)
    _one("hydrostatic3d", tmp_path / "half", overrides={"nx": 6}, steps=20)
    r = _mpirun(2, "resume", str(tmp_path / "half"), "--steps", "40", "--threads", "1",
                "--quiet")
    assert r.returncode == 0, r.stderr
    ca, _, _ = read_checkpoint(tmp_path / "one")
    cb, _, _ = read_checkpoint(tmp_path / "half")
    for k in ("x", "u", "rho", "p"):
        assert np.array_equal(getattr(ca, k), getattr(cb, k)), k


@needs_mpi
def test_a_failing_rank_ends_the_job(tmp_path):
    """An exception on rank 1 alone aborts every rank with a message, within seconds."""
    code = ("import sys; from sphsim.parallel import model as m, world\n"
            "step = m.DistributedVerlet.step\n"
            "def bad(self, st, dt):\n"
            "    if world().Get_rank() == 1 and st.step == 5: raise RuntimeError('injected')\n"
            "    step(self, st, dt)\n"
            "m.DistributedVerlet.step = bad\n"
            "from sphsim.cli import main\n"
            f"sys.exit(main(['run', 'cavity', '--nx', '16', '--steps', '100000', '--quiet', "
            f"'--threads', '1', '--out', {str(tmp_path / 'x')!r}]))\n")
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-c", code], capture_output=True,
                       text=True, timeout=60, env=env)
    assert r.returncode != 0
    assert "injected" in r.stderr and "rank 1 failed; aborting all ranks" in r.stderr


def test_not_under_mpi_without_a_launcher(monkeypatch):
    """A plain process (no launcher variables) takes the single-process path, without
    importing MPI."""
    for v in ("PMI_SIZE", "PMI_RANK", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "MPI_LOCALNRANKS",
              "SLURM_STEP_NUM_TASKS"):
        monkeypatch.delenv(v, raising=False)
    assert world() is None


@pytest.mark.parametrize("d, box", [(2, None), (2, (1.0, 1.0)), (3, (1.0, 0.0, 1.0))])
def test_local_rows_are_the_single_process_rows(d, box):
    """The rows of a subset of owned particles, among others in a shuffled local order,
    equal find_neighbors' rows of the same particles, entry for entry."""
    rng = np.random.default_rng(7)
    x = rng.random((2000, d))
    L = periodic_lengths(box, d)
    r = 0.09
    nl = find_neighbors(x, r, L)
    perm = rng.permutation(len(x))
    owned = np.arange(0, len(x), 3)
    ln = local_rows(x[perm], perm.astype(np.int64), owned, _grid(x, r, L, _SUB), r, L)
    for i in owned:
        a = perm[i]
        got = perm[ln.indices[ln.offsets[i]:ln.offsets[i + 1]]]
        assert np.array_equal(got, nl.indices[nl.offsets[a]:nl.offsets[a + 1]])
    rest = np.setdiff1d(np.arange(len(x)), owned)
    assert np.all(ln.offsets[rest + 1] == ln.offsets[rest])   # other rows empty


@pytest.mark.parametrize("d, box", [(2, (1.0, 1.0)), (3, (0.0, 0.0, 0.0))])
def test_halo_holds_every_neighbour_and_balance_splits_evenly(d, box):
    """Every pair closer than the radius that crosses ranks is in the halo its owner sends;
    the cuts split the particles into near-equal loads."""
    rng = np.random.default_rng(3)
    x = rng.random((3000, d))
    L = periodic_lengths(box, d)
    r = 0.08
    dec = Decomposition((x.min(0), x.max(0)), r, L, 4)
    dec.balance(dec.histogram(x))
    own = dec.owners(x)
    loads = np.bincount(own, minlength=4)
    assert loads.max() / loads.mean() < 1.15
    sent = set()
    for me in range(4):
        idx = np.nonzero(own == me)[0]
        ranks, rows = dec.halo_pairs(x[idx], me)
        sent |= {(int(k), int(idx[j])) for k, j in zip(ranks, rows)}
    nl = find_neighbors(x, r, L)
    for a in range(len(x)):
        for b in nl.indices[nl.offsets[a]:nl.offsets[a + 1]]:
            if own[a] != own[b]:
                assert (int(own[a]), int(b)) in sent
