"""Parameter constraints as data, declared once beside a function's signature and checked once per call.

As scikit-learn's ``validate_params`` does: a public function declares what
each parameter may be (:class:`Number`, :class:`Choice`, :class:`Flag`,
:class:`Seed`, or a :class:`Rule` of its own), and :func:`constrained` checks
the values before the function runs. The declarations are kept on the function
(:func:`constraints_of`), so the registry of planning uses reads each
parameter's type, range and choices from them instead of restating them, and
:func:`parameter_check` gives the function's check alone (before any data is
read) without a second signature to keep in step.

A declared check runs at the outermost call only: inside a checked call (or
inside :func:`already_checked`), the declared checks of the functions it calls
are skipped, as what they would check came from values checked already.
:meth:`urbangng.GNG2D.fit` checks its parameters at every call all the same: a
planning use trains with counts it works out itself (the Wi-Fi search doubles
from 3), which no outer check has seen.

Examples
--------
>>> from urbangng._support.constraints import Number, constrained
>>> @constrained(n=Number(int, low=3))
... def nodes(points, n):
...     return n
>>> nodes(None, 2)
Traceback (most recent call last):
...
urbangng._errors.ParameterError: n must be an integer >= 3, got 2
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import inspect
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from urbangng._support.validation import check_choice, check_flag, check_integer, check_number, check_seed

__all__ = ["Choice", "Flag", "Number", "Rule", "Seed", "already_checked", "check_arguments", "constrained",
           "constraints_of", "parameter_check"]

F = TypeVar("F", bound=Callable[..., Any])

#: True inside a checked call: the calls it makes skip their checks.
_CHECKED: contextvars.ContextVar[bool] = contextvars.ContextVar("urbangng_checked", default=False)


@dataclass(frozen=True)
class Number:
    """A whole number (``int``) or a finite number (``float``) in a range, or None when ``none``.

    ``words`` are the words it also takes in place of a number (``n_iter="auto"``).
    """

    type: type
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    none: bool = False
    what: str | None = None
    hint: str | None = None
    words: tuple[str, ...] = ()

    def check(self, name: str, value: Any) -> None:
        """Raise ParameterError, naming ``name``, if ``value`` is not such a number (nor one of its words)."""
        if isinstance(value, str) and value in self.words:
            return
        if self.type is int:
            check_integer(name, value, low=self.low, high=self.high, none=self.none, what=self.what, hint=self.hint)
        else:
            check_number(name, value, low=self.low, high=self.high, low_open=self.low_open,
                         high_open=self.high_open, none=self.none, what=self.what)


@dataclass(frozen=True)
class Choice:
    """One of a few values (words), or None when ``none``."""

    values: tuple[Any, ...]
    none: bool = False
    what: str | None = None

    @property
    def type(self) -> type:
        """The values' type (``str`` for words)."""
        return type(self.values[0])

    def check(self, name: str, value: Any) -> None:
        """Raise ParameterError, naming ``name``, if ``value`` is not one of the values."""
        check_choice(name, value, self.values, none=self.none, what=self.what)


@dataclass(frozen=True)
class Flag:
    """True or False (numpy's bools too), or None when ``none``."""

    none: bool = False
    type: type = bool

    def check(self, name: str, value: Any) -> None:
        """Raise ParameterError, naming ``name``, if ``value`` is not a bool."""
        check_flag(name, value, none=self.none)


@dataclass(frozen=True)
class Seed:
    """A random state: a non-negative integer or a numpy Generator, or None when ``none``."""

    none: bool = True

    def check(self, name: str, value: Any) -> None:
        """Raise ParameterError, naming ``name``, if ``value`` is no random state."""
        check_seed(name, value, none=self.none)


@dataclass(frozen=True)
class Rule:
    """A check of one parameter's value that the vocabulary above cannot say (a weight, a layer, a study area).

    ``check(name, value)`` raises an :class:`~urbangng.ParameterError` (or a
    :class:`~urbangng.DataError`) that names the parameter. ``type`` is what
    a form offers for it (``str``: a column name, a file), if anything.
    """

    check: Callable[[str, Any], Any]
    type: type | None = None


def constrained(*, data: int = 1, after: Callable[[dict[str, Any]], None] | None = None,
                **constraints: Any) -> Callable[[F], F]:
    """Declare the constraints of a function's parameters, and check them when it is called.

    Parameters
    ----------
    data : int
        How many leading parameters are the data (a layer, a mesh): they are
        checked by the function itself, and :func:`parameter_check` leaves
        them out.
    after : callable, optional
        ``after(values)``: the checks that involve several parameters (the
        node count with GNG2D's parameters, a memory estimate), run after
        the single ones, with every parameter by name (``**kwargs`` under its
        own name).
    **constraints
        Parameter name -> :class:`Number`, :class:`Choice`, :class:`Flag`,
        :class:`Seed` or :class:`Rule`, in the order they are checked.
    """
    def decorate(function: F) -> F:
        signature = inspect.signature(function)
        unknown = set(constraints) - set(signature.parameters)
        if unknown:
            raise TypeError(f"{function.__qualname__} has no parameters {sorted(unknown)}")

        @functools.wraps(function)
        def checked(*args: Any, **kwargs: Any) -> Any:
            if _CHECKED.get():
                return function(*args, **kwargs)
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            _check(checked, dict(list(bound.arguments.items())[data:]))
            with already_checked():
                return function(*args, **kwargs)

        checked.__constraints__ = dict(constraints)  # type: ignore[attr-defined]
        checked.__after_checks__ = after  # type: ignore[attr-defined]
        checked.__data_parameters__ = data  # type: ignore[attr-defined]
        return checked  # type: ignore[return-value]

    return decorate


def constraints_of(function: Callable[..., Any]) -> Mapping[str, Any]:
    """The declared constraints of ``function``'s parameters (empty when it declares none).

    A class declares its ``__init__``'s as scikit-learn's estimators do, in ``_parameter_constraints``.
    """
    return getattr(function, "__constraints__", None) or getattr(function, "_parameter_constraints", {})


def _check(function: Callable[..., Any], values: dict[str, Any]) -> None:
    """Check ``values`` (parameter name -> value, the data left out) by ``function``'s declarations."""
    for name, parameter in inspect.signature(function).parameters.items():
        if parameter.kind is parameter.VAR_KEYWORD:
            values.setdefault(name, {})
    for name, constraint in constraints_of(function).items():
        constraint.check(name, values.get(name))
    after = getattr(function, "__after_checks__", None)
    if after is not None:
        after(values)


def check_arguments(function: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
    """Check the parameters (after the data) that ``function`` would be called with, by its declarations.

    ``args`` and ``kwargs`` are the parameters after the data, as the
    function takes them; a parameter not given has its default.
    """
    skip = getattr(function, "__data_parameters__", 1)
    signature = inspect.signature(function)
    rest = signature.replace(parameters=list(signature.parameters.values())[skip:])
    bound = rest.bind(*args, **kwargs)
    bound.apply_defaults()
    _check(function, dict(bound.arguments))


def parameter_check(function: Callable[..., Any], name: str, doc: str | None = None) -> Callable[..., None]:
    """The check of ``function``'s parameters alone (all but its data), to run before any data is read.

    The check takes the function's own keywords, with its signature (so a
    form, a test or a face can introspect it) and raises what a call would.
    """
    skip = getattr(function, "__data_parameters__", 1)
    signature = inspect.signature(function)
    rest = signature.replace(parameters=list(signature.parameters.values())[skip:])

    def check(*args: Any, **kwargs: Any) -> None:
        try:
            rest.bind(*args, **kwargs)
        except TypeError as exc:  # a call of the wrong shape, named as Python names a function's
            raise TypeError(f"{name}() {exc}") from None
        check_arguments(function, *args, **kwargs)

    check.__name__ = check.__qualname__ = name
    check.__module__ = function.__module__
    check.__signature__ = signature.replace(  # type: ignore[attr-defined]
        parameters=list(signature.parameters.values())[skip:], return_annotation=None)
    check.__doc__ = doc or (f"Check every parameter of :func:`{function.__name__}` without its data.\n\n"
                     f"Takes its keywords (all but the data), so a caller can check them before it reads "
                     f"any data; the constraints are those :func:`{function.__name__}` declares.\n\n"
                     "Raises\n------\nParameterError\n    Naming the parameter, its value and what it must be.\n")
    return check


@contextlib.contextmanager
def already_checked() -> Iterator[None]:
    """Inside the block, calls skip their parameter checks: the caller has checked them (or is a checked call)."""
    token = _CHECKED.set(True)
    try:
        yield
    finally:
        _CHECKED.reset(token)
