"""Shared test fixtures.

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
