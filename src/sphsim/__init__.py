"""sphsim — weakly compressible SPH (Violeau's scheme), validated against published data.

Modules follow the method's sections (``docs/method.md``, §1–§5): :mod:`kernels` (§1),
:mod:`walls` (§2), :mod:`integrators` (§3), :mod:`operators` (§4), :mod:`model` and
:mod:`forces` (§5). A problem is a :class:`~sphsim.case.Case` (:mod:`sphsim.case`): a
built-in case, a case file (:mod:`sphsim.casefile`) or a Python module of one's own.
"""
__version__ = "0.1.0"

from . import compilation as _compilation  # noqa: E402,F401  (before anything compiles)
