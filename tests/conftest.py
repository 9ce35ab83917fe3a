"""Shared test fixtures, and the order in which the test files run.

``numba_threads_1``: run a test module's Numba sweeps on one thread (opt in with
``pytestmark = pytest.mark.usefixtures("numba_threads_1")``). The property tests make thousands
of calls on a few dozen particles; each parallel region then costs a thread wake-up and a
barrier, which on a shared 2-core machine is milliseconds instead of microseconds. Results do
not depend on the thread count (each row is summed by one thread in a fixed order), and the
tests that check exactly that set the thread count themselves.
"""
import numba
import pytest


@pytest.fixture(scope="module")
def numba_threads_1():
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(previous)


# The slowest test files first. Most of their time is Numba compiling the sweep variants they
# need; `make test` runs two pytest-xdist workers with `--dist loadfile` (a file to a worker,
# handed out in collection order), so a slow file collected late runs alone at the end while
# the other worker idles. Started first, the slow files overlap each other and the quick ones
# fill the gaps.
SLOW_FIRST = ("test_pair_once.py", "test_gpu.py", "test_solver.py",
              "test_3d_and_free_surface.py", "test_mpi.py", "test_casefile.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(SLOW_FIRST)))  # stable
