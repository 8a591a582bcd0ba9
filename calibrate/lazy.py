"""Package namespaces whose names load on first use (PEP 562).

``import calibrate.arm.pipeline`` runs every ``__init__`` above it; with eager imports there, the
arm command paid for the hand's tracker, the inverse kinematics, the batch's process pools and
the simulator before reading a file (0.1-0.2 s of a 0.5 s process start, issue 14). A package
names its exports in a table instead, and each loads from its module when it is first asked for
(``calibrate.calibrate_arm``, ``from calibrate.arm import validate``, ``from calibrate import *``).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types


def namespace(package: str, table: dict[str, list[str]], subpackages: tuple[str, ...] = ()):
    """``(__getattr__, __dir__, __all__)`` for ``package`` exporting ``table``: relative module -> names.

    ``subpackages`` are modules the package also answers for by name (``calibrate.arm``).
    """
    where = {name: module for module, names in table.items() for name in names}

    def __getattr__(name: str):
        if name in subpackages:
            return importlib.import_module(f"{package}.{name}")
        module = where.get(name)
        if module is None:
            if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
                return importlib.import_module(f"{package}.{name}")     # a submodule, as an attribute (loaded now)
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)          # asked once: a plain attribute from then on
        return value

    def __dir__():
        return sorted(set(vars(sys.modules[package])) | set(where) | set(subpackages))

    sys.modules[package].__class__ = _guarded(package, where)
    return __getattr__, __dir__, sorted(where)


def _guarded(package: str, where: dict[str, str]) -> type:
    """A module class that keeps an exported name from being shadowed by a submodule of that name.

    Importing ``calibrate.arm.validate`` sets the package's attribute ``validate`` to the module;
    the package exports the function ``validate`` of that module (as the eager ``from .validate
    import validate`` did, which rebound the name), so that attribute is not stored and the name
    keeps resolving to the function.
    """

    class Namespace(types.ModuleType):
        def __setattr__(self, name, value):
            if name in where and isinstance(value, types.ModuleType) and value.__name__ == f"{package}.{name}":
                return
            super().__setattr__(name, value)

    return Namespace


def submodule_getattr(package: str):
    """A ``__getattr__`` for a package that imports its names eagerly: its submodules by attribute, loaded on
    first use (``calibrate.io.svg`` without importing it first, as when the whole package was loaded eagerly)."""

    def __getattr__(name: str):
        if not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
