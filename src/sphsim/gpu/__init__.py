"""The WCSPH step on a CUDA device (numba-cuda): the same physics as the CPU path.

:class:`~sphsim.gpu.stepper.DeviceStepper` is an integrator with the interface of
:class:`~sphsim.integrators.StormerVerlet` (``initialize``, ``step``, ``sync``): a
:class:`~sphsim.simulation.Simulation` steps with it unchanged. The particle arrays live on
the device between output frames; ``sync`` (before a frame, a checkpoint or a probe such as
a stop criterion) copies them back into the host :class:`~sphsim.state.ParticleState`.

What runs on the device: the neighbour search (cell binning, a counting sort, a Verlet list
with skin, rebuilt on the CPU path's criterion), the fused density / force sweep and the
Adami wall state (kernels that call the scalar pair terms of :mod:`sphsim.forces`,
:mod:`sphsim.kernels` and :mod:`sphsim.eos` — one source for both targets), the Tait law,
the Störmer–Verlet drifts and kick (§3), particle shifting, the cell-order sort of the
fluid, and the health check (:class:`~sphsim.gpu.health.DeviceHealthCheck`).

``numba-cuda`` is an optional dependency (``pip install sphsim[gpu]``); nothing here is
imported by the CPU path. :func:`require` raises a one-line
:class:`~sphsim.config.ConfigError` where there is no numba-cuda, driver or device.
Setting ``NUMBA_ENABLE_CUDASIM=1`` runs every kernel in numba-cuda's simulator (on the CPU,
slowly): how the tests check the device path on machines without a GPU.
"""
from __future__ import annotations

from ..config import ConfigError

__all__ = ["require", "device_name", "DeviceStepper", "DeviceHealthCheck", "PRECISIONS"]

PRECISIONS = ("float64", "float32")


def _cuda():
    try:
        import numba_cuda  # noqa: F401  (not numba's deprecated built-in CUDA target)
        from numba import cuda
    except ImportError:
        raise ConfigError("--device cuda needs numba-cuda: pip install 'sphsim[gpu]'") from None
    return cuda


def simulated() -> bool:
    """Whether numba-cuda runs kernels in its simulator (NUMBA_ENABLE_CUDASIM=1)."""
    from numba import config
    return bool(getattr(config, "ENABLE_CUDASIM", 0))


def require():
    """numba.cuda, with a usable device (or the simulator); ConfigError otherwise."""
    cuda = _cuda()
    if simulated():
        return cuda
    try:
        ok = cuda.is_available()
    except Exception as e:  # (a broken driver install raises from the binding layer)
        raise ConfigError(f"--device cuda: the CUDA driver cannot be used ({e})") from None
    if not ok:
        raise ConfigError("--device cuda: no CUDA device or driver found (numba-cuda sees "
                          "none; NUMBA_ENABLE_CUDASIM=1 runs the simulator instead)")
    return cuda


def device_name() -> str:
    """The device's name (``simulator`` under NUMBA_ENABLE_CUDASIM)."""
    cuda = require()
    if simulated():
        return "numba-cuda simulator"
    d = cuda.get_current_device()
    name = d.name.decode() if isinstance(d.name, bytes) else str(d.name)
    return f"{name} (compute capability {d.compute_capability[0]}.{d.compute_capability[1]})"


def __getattr__(name):
    # (lazy: importing sphsim.gpu does not import numba.cuda until a class is used)
    if name == "DeviceStepper":
        from .stepper import DeviceStepper
        return DeviceStepper
    if name == "DeviceHealthCheck":
        from .health import DeviceHealthCheck
        return DeviceHealthCheck
    raise AttributeError(name)
