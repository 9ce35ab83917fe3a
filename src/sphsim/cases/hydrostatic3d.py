"""hydrostatic3d: the hydrostatic tank of :mod:`~sphsim.cases.hydrostatic` in 3D (a W × H × W
box, walls on the four sides and the bottom, free top; gravity in −y); same code paths."""
from . import hydrostatic as _h

NAME = "hydrostatic3d"
DESCRIPTION = "a 3D tank at rest under gravity, free surface (hydrostatic pressure)"
PARAMS = [p if p.name != "nx" else type(p)(**{**p.__dict__, "default": 10})
          for p in _h.PARAMS]
exact_pressure = _h.exact_pressure
validate = _h.validate
VALIDATIONS = {"hydrostatic3d": {"nx": 10, "t_end": 2.0}}


def build(cfg):
    return _h.build(cfg, dim=3)
