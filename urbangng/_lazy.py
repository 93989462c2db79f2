"""Lazy public names of a package (PEP 562), and the old paths of modules that moved.

Each public name is imported from its module on first use, so ``import urbangng``
(and ``urbangng --help``) loads none of numpy, scipy or geopandas until a name
that needs them is used.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.util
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
    An old module whose names went to several modules (its new paths given as a
    tuple) is a module of its own that finds each name in them, in order.
    """

    def __init__(self, moved: Mapping[str, str | tuple[str, ...]]) -> None:
        self.moved = dict(moved)
        self._specs: dict[str, Any] = {}  # old path -> the spec of the module at its new path

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.moved:
            return None
        new = self.moved[fullname]
        # Its file, so that ``python -m`` with the old path shows the right program name.
        origin = importlib.util.find_spec(new).origin if isinstance(new, str) else None
        return importlib.machinery.ModuleSpec(fullname, self, origin=origin)

    def _warn(self, old: str) -> tuple[str, ...]:
        new = self.moved[old]
        names = (new,) if isinstance(new, str) else new
        warnings.warn(f"{old} moved to {' and '.join(names)}: import it from there ({old} goes in the next "
                      "release)", DeprecationWarning, stacklevel=3)
        return names

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> Any:
        names = self._warn(spec.name)
        if not isinstance(self.moved[spec.name], str):
            return _forwarding_module(spec.name, names)
        module = importlib.import_module(names[0])
        self._specs[spec.name] = module.__spec__
        return module

    def exec_module(self, module: Any) -> None:
        """Nothing to run: the module ran under its new name. It gets the spec of its new path back.

        The import system gave it this finder's spec (``__spec__`` is always
        set); with its own, ``importlib.reload`` finds its code again.
        """
        real = self._specs.get(module.__spec__.name)
        if real is not None:
            module.__spec__ = real

    def get_code(self, fullname: str) -> Any:
        """The code of the module at the new path (``python -m urbangng.cli`` runs it)."""
        names = self._warn(fullname)
        spec = importlib.util.find_spec(names[0])
        return spec.loader.get_code(spec.name)


def _forwarding_module(name: str, modules: tuple[str, ...]) -> Any:
    """A module ``name`` whose attributes are those of ``modules``, looked up in order on first use."""
    import types

    module = types.ModuleType(name, f"Moved: its names are in {', '.join(modules)}.")

    def __getattr__(attr: str) -> Any:
        for source in modules:
            found = importlib.import_module(source)
            if hasattr(found, attr):
                return getattr(found, attr)
        raise AttributeError(f"module {name!r} has no attribute {attr!r} (it moved to {', '.join(modules)})")

    module.__getattr__ = __getattr__  # type: ignore[method-assign]
    return module


def moved_modules(moved: Mapping[str, str | tuple[str, ...]]) -> None:
    """Let every old module path of ``moved`` (old name -> new name or names) import the module at its new path."""
    if not any(isinstance(f, _MovedModules) for f in sys.meta_path):
        sys.meta_path.append(_MovedModules(moved))
