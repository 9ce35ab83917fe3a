"""The health check of :class:`sphsim.monitors.HealthCheck` on the device state.

:class:`DeviceHealthCheck` finds the first problem in the CPU check's order — a non-finite
position, velocity or density; else a density deviation beyond the limit; else a fluid
particle outside the domain — by an atomic minimum of the failing particle index per kind
(three integers read back per check; the failing particle's row is read back only on a
problem). A passing check copies the device state into a device snapshot (no host
transfer), so that a blow-up hands the driver the last good state, as on the CPU.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from numba import cuda

from ..monitors import _DENSITY, _NONFINITE, _OK, _OUTSIDE, HealthCheck
from .launch import TPB, blocks

__all__ = ["DeviceHealthCheck"]

# the device arrays a snapshot holds (those a step advances or a reorder permutes)
_SNAP = ("x", "u", "m", "rho", "p", "drho", "acc", "du", "x0", "ids")


@cuda.jit
def _scan(x, u, rho, n, rho0, max_dev, lo, hi, first):
    for a in range(cuda.grid(1), n, cuda.gridsize(1)):
        bad = not math.isfinite(rho[a])
        out = False
        for c in range(x.shape[1]):
            v = x[a, c]
            if not (math.isfinite(v) and math.isfinite(u[a, c])):
                bad = True
            if v < lo[c] or v > hi[c]:
                out = True
        if bad:
            cuda.atomic.min(first, 0, a)
        if abs(rho[a] / rho0 - 1.0) > max_dev:
            cuda.atomic.min(first, 1, a)
        if out:
            cuda.atomic.min(first, 2, a)


def _classify(first, n, x, u, rho, lo, hi):
    """(code, particle, axis or −1, value) as :func:`sphsim.monitors.scan` returns it, from
    the first failing index of each kind and the failing row (x, u, rho of that particle)."""
    if first[0] < n:
        for c in range(x.shape[0]):
            if not (np.isfinite(x[c]) and np.isfinite(u[c])):
                return _NONFINITE, int(first[0]), c, x[c] if not np.isfinite(x[c]) else u[c]
        return _NONFINITE, int(first[0]), -1, rho
    if first[1] < n:
        return _DENSITY, int(first[1]), -1, rho
    for c in range(x.shape[0]):
        if x[c] < lo[c] or x[c] > hi[c]:
            return _OUTSIDE, int(first[2]), c, x[c]
    return _OK, -1, -1, 0.0


class DeviceHealthCheck(HealthCheck):
    """:class:`~sphsim.monitors.HealthCheck` for a run stepped by a
    :class:`~sphsim.gpu.stepper.DeviceStepper` (the same arguments, and the stepper)."""

    def __init__(self, stepper, **kw):
        super().__init__(**kw)
        self.stepper = stepper
        self._bounds_dev = None

    def scan_device(self, st):
        """(code, particle in the output order, axis, value) of the device state's first
        problem, or (_OK, −1, −1, 0)."""
        s = self.stepper
        if self._bounds_dev is None:
            lo, hi = self._bounds(st.dim)
            self._bounds_dev = (lo, hi, cuda.to_device(lo), cuda.to_device(hi))
        lo, hi, lo_d, hi_d = self._bounds_dev
        n = s.nf
        first = cuda.to_device(np.full(3, n, dtype=np.int64))
        _scan[blocks(n), TPB](s.x, s.u, s.rho, n, self.rho0, self.max_dev, lo_d, hi_d, first)
        f = first.copy_to_host()
        if f.min() >= n:
            return _OK, -1, -1, 0.0
        a = int(f[0] if f[0] < n else f[1] if f[1] < n else f[2])
        code, a, c, value = _classify(f, n, s.x[a].copy_to_host(), s.u[a].copy_to_host(),
                                      float(s.rho[a:a + 1].copy_to_host()[0]), lo, hi)
        a = int(s.ids[a:a + 1].copy_to_host()[0])
        return code, a, c, value

    def __call__(self, sim):
        st = sim.state
        code, a, c, value = self.scan_device(st)
        if code == _OK:
            self._snapshot(st)
            return None
        msg = self.describe(SimpleNamespace(step=st.step, time=st.time, extra={}), code, a,
                            c, value)
        if self.action == "warn" and code != _NONFINITE:
            if code not in self._warned:
                self._warned.add(code)
                print(f"sphsim: warning: {msg}", file=self.stream)
            return None
        self.problem = msg
        self.last_good = self._restore(st)
        return f"blow-up: {msg}"

    def _snapshot(self, st) -> None:
        """Copy the device state into the snapshot buffers (device to device)."""
        s = self.stepper
        snap = self._snap
        if snap is None or any(snap[k] is not None and snap[k].shape != getattr(s, k).shape
                               for k in _SNAP if getattr(s, k) is not None):
            snap = self._snap = {k: (None if getattr(s, k) is None else
                                     cuda.device_array_like(getattr(s, k))) for k in _SNAP}
        for k in _SNAP:
            src = getattr(s, k)
            if src is not None:
                if snap[k] is None:
                    snap[k] = cuda.device_array_like(src)
                snap[k].copy_to_device(src)
        self._snap_time = (st.time, st.step)

    _snap = None

    def _restore(self, st):
        """Put the last good state back on the device and return it as a host state."""
        s = self.stepper
        if self._snap is None:       # the very first check failed: the set-up state
            good = self.last_good
            s.upload(good)
            return good
        for k in _SNAP:
            if self._snap[k] is not None:
                getattr(s, k).copy_to_device(self._snap[k])
        if s.ug is None:
            s.xg, s.rhog, s.mg = s.x, s.rho, s.m
        good = st.copy()
        good.time, good.step = self._snap_time
        s._build()
        s.sync(good)
        return good
