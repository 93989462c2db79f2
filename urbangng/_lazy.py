"""Lazy public names of a package (PEP 562), and the old paths of modules that moved.

Each public name is imported from its module on first use, so ``import urbangng``
(and ``urbangng --help``) loads none of numpy, scipy or geopandas until a name
that needs them is used.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import sys
import warnings
from collections.abc import Callable, Mapping
from typing import Any


def lazy_names(package: str, names: Mapping[str, str], namespace: dict[str, Any]
               ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package``, whose public ``names`` live in the modules given.

    A name that is a submodule of the package (``"metrics": "urbangng.metrics"``)
    is the module itself. Each name is looked up once, then kept in ``namespace``.
    """
    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        imported = importlib.import_module(module)
        value = imported if module == f"{package}.{name}" else getattr(imported, name)
        namespace[name] = value  # found once; later lookups do not come here
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(namespace.get("__all__", ())))

    return __getattr__, __dir__


class _MovedModules:
    """Finds a module under the name it had before it moved, and gives the module it now is.

    A meta path finder and its loader (duck-typed: ``importlib.abc`` costs
    ``urbangng --help`` a tenth of its time).

    ``import urbangng.export`` then binds the very module object of
    ``urbangng.output.export`` (one module, not a copy: a name set on one is
    set on the other), after a :class:`DeprecationWarning` naming the new path.
    """

    def __init__(self, moved: Mapping[str, str]) -> None:
        self.moved = dict(moved)

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.moved:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> Any:
        new = self.moved[spec.name]
        warnings.warn(f"{spec.name} moved to {new}: import it from there ({spec.name} goes in the next release)",
                      DeprecationWarning, stacklevel=2)
        return importlib.import_module(new)  # keeps its own __name__ and __spec__: the import system leaves them

    def exec_module(self, module: Any) -> None:
        """Nothing to run: the module was run under its new name."""


def moved_modules(moved: Mapping[str, str]) -> None:
    """Let every old module path of ``moved`` (old name -> new name) import the module at its new path."""
    if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
        sys.meta_path.append(_MovedModules(moved))
