"""What the driver (:mod:`sphsim.runner`) swaps in to run a case on the device.

:func:`device_parts` returns the :class:`~sphsim.gpu.stepper.DeviceStepper` that replaces
the CPU integrator, the health check that scans the device state, and the Simulation
settings that go with them: no CPU thread tuning (the step does not use the CPU's
threads), and the cell-order sort done by the stepper on the device instead of by the
Simulation on the host. The case's stop criteria read the host state, so each is wrapped
to sync it first (they run on a schedule of simulated time, not every step).
"""
from __future__ import annotations

import functools

from ..config import ConfigError
from . import PRECISIONS, require

__all__ = ["DEVICES", "device_parts", "device_simulation", "check_device"]

DEVICES = ("cpu", "cuda")


def check_device(device: str, precision: str) -> None:
    """ConfigError for an unknown device or precision, float32 on the CPU, or a device that
    cannot be used (no numba-cuda, driver or GPU)."""
    if device not in DEVICES:
        raise ConfigError(f"--device must be one of {', '.join(DEVICES)}, got {device!r}")
    if precision not in PRECISIONS:
        raise ConfigError(f"--precision must be one of {', '.join(PRECISIONS)}, got "
                          f"{precision!r}")
    if device == "cpu" and precision != "float64":
        raise ConfigError("--precision float32 is a device option: give --device cuda")
    if device == "cuda":
        require()   # (before anything is written: no device is a bad input, exit 2)


def device_parts(setup, cfg: dict, shifting, precision: str = "float64"):
    """(integrator, health-check factory, Simulation keyword settings) of a device run of
    ``setup``; rewraps ``setup.stop_criteria`` to read a synced host state."""
    from .health import DeviceHealthCheck
    from .stepper import DeviceStepper
    stepper = DeviceStepper(setup.model, shifting, cfg.get("density_filter", 0),
                            precision=precision, reorder_every=cfg.get("reorder_every", 500))
    setup.stop_criteria = [(stepper.probe(crit), sched) for crit, sched in setup.stop_criteria]
    return (stepper, functools.partial(DeviceHealthCheck, stepper),
            {"threads": None, "reorder_every": 0})


def device_simulation(setup, steps, precision: str = "float64"):
    """(Simulation stepping ``setup`` on the device, health-check factory). Solids that
    move, or change their velocity, and probes are refused in one line: they run on the
    CPU (a constant surface velocity, such as the cavity's lid, is in the state already)."""
    from ..motion import Constant
    from ..simulation import Simulation
    for mo in setup.motions:
        if mo.displace or not isinstance(mo.law, Constant):
            raise ConfigError(f"the solid '{mo.name}' moves; moving solids run on the CPU "
                              "(--device cpu) for now")
    if setup.probes:
        raise ConfigError("this case has probes; probes run on the CPU (--device cpu) for now")
    cfg = {"density_filter": setup.density_filter_every, "reorder_every": setup.reorder_every}
    integ, checker, kw = device_parts(setup, cfg, setup.shifting, precision)
    sim = Simulation(setup.model, setup.state, dt=setup.dt, t_end=setup.t_end, steps=steps,
                     integrator=integ, **kw)
    for crit, sched in setup.stop_criteria:
        sim.add_callback(crit, sched)
    return sim, checker
