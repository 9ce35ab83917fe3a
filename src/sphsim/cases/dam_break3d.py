"""dam_break3d: the dam break of :mod:`~sphsim.cases.dam_break` in 3D, on the same code paths.

The 2D column (width a, height 2a) extruded in z over ``depth`` × a, in a tank
``tank_width`` × a wide and ``tank_height`` × a high (open top), gravity in −y. The z sides
are walls of the chosen model (``z_sides=walls``: a real tank) or periodic
(``z_sides=periodic``: a z-independent flow between two free-slip walls, by symmetry; the
depth must then exceed twice the search radius, 4.4 h). The flow does not depend on z in
either case (the walls hold no-slip at ν = 10⁻⁶ m²/s, which hardly matters over T ≤ 3), so
the surge front Z/a(T) is compared with Martin & Moyce (1952) exactly as in 2D
(:func:`~sphsim.cases.dam_break.write_validation`; the front is the largest x of the fluid
connected to the column's foot, links shorter than 1.5 dx).

Defaults sized to run: nx = 10, depth 0.5 a (5 particles), tank 5a × 2.5a (the front
reaches Z ≈ 4a at T ≈ 3, the water never rises above 2a before it hits the far wall):
1,000 fluid + 11,000 Adami wall particles, about 1,100 steps to t = 0.2 (T = 3.7), under a
minute on one core. LJ walls (spacing dx/2) need eight times as many wall particles.

Measured (adami walls, fourtakas δ-SPH, depth 0.5 a, z walls): nx = 16 (4,096 fluid +
26,172 wall particles, 1,805 steps to t = 0.2, about 5 minutes on one shared core): front
RMS / max relative error 12.9 / 14.8 % for T ≤ 3 against Martin & Moyce, the 2D run's
13.0 / 14.8 % at nx = 20 (see :mod:`~sphsim.cases.dam_break` for why the simulated front is
ahead). Without the Lennard-Jones backstop of the Adami walls (``wall_backstop``, see
:mod:`~sphsim.cases.dam_break`) 2 particles crossed a z wall's first layer by t = 0.2; with
it (the default) none, front 12.3 / 14.8 %.
"""
from __future__ import annotations

from dataclasses import replace

from ..config import Param
from . import dam_break as _d

NAME = "dam_break3d"
DESCRIPTION = "3D dam break (the 2D column extruded in z), surge front vs Martin & Moyce"
# backstop: the pair form — with the normal form the surge's impact on the far wall (at
# t = 0.2, the end of the validation run) leaves particles in the corners with the z walls
# 10.4 % light (nx = 16), past the health check's bound; its front 1.1 % against 1.3 %
_DEFAULTS_3D = {"nx": 10, "tank_width": 5.0, "backstop": "pair"}
PARAMS = [replace(p, default=_DEFAULTS_3D.get(p.name, p.default)) for p in _d.PARAMS] + [
    Param("depth", 0.5, "float", "a", "extent of the column and tank in z, in units of a",
          lo=0, lo_open=True, hi=50.0),
    Param("tank_height", 2.5, "float", "a", "height of the tank walls (open top)", lo=2.0,
          hi=50.0),
    Param("z_sides", "walls", "str", "", "the z sides: walls (the wall model) or periodic",
          choices=("walls", "periodic")),
]
martin_moyce = _d.martin_moyce
front = _d.front
write_validation = _d.write_validation
validate = _d.validate
VALIDATIONS = {"dam_break3d_adami": {"nx": 16, "wall": "adami", "t_end": 0.2}}
VALIDATION_RUN = _d.VALIDATION_RUN


def build(cfg):
    return _d.build(cfg, dim=3)
