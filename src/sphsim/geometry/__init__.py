"""Geometry: shapes in 2D and 3D (signed distance functions) and the particles made from them.

Shapes (:mod:`.shapes`, :mod:`.polygon`, :mod:`.mesh`): :class:`Box`, :class:`Circle`,
:class:`Sphere`, :class:`Cylinder`, :class:`Polygon`, :class:`ExtrudedPolygon`,
:class:`HalfSpace`, :class:`Mesh` (a closed STL surface), and their combinations ``a | b``,
``a & b``, ``a - b``, ``~a``. Particles (:mod:`.particles`): :func:`fill` lays fluid on the
cell-centred lattice inside a region; :func:`solid_particles` lays wall layers inside a
solid with their normals and depths (§2).
"""
from .mesh import Mesh
from .particles import fill, layers_thickness, solid_particles
from .polygon import ExtrudedPolygon, Polygon
from .shapes import (Ball, Box, Circle, Complement, Cylinder, Difference, HalfSpace,
                     Intersection, Shape, Sphere, Union, monte_carlo_measure)

__all__ = ["Shape", "Box", "Ball", "Circle", "Sphere", "Cylinder", "Polygon",
           "ExtrudedPolygon", "HalfSpace", "Mesh", "Union", "Intersection", "Difference",
           "Complement", "monte_carlo_measure", "fill", "solid_particles", "layers_thickness"]
