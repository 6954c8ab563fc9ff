"""Exceptions raised by flapmav_env.

Every error the package raises on bad input derives from :class:`FlapMAVError`
and also from the builtin a caller would expect (``ValueError`` for values
out of range or wrong shapes, ``TypeError`` for wrong types or dtypes), so both
``except FlapMAVError`` and ``except ValueError`` work. The native module never
raises ``pyo3_runtime.PanicException``: an internal failure surfaces as
:class:`SimulationError`.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import ParamSpec, TypeVar

__all__ = [
    "ConcurrentUseError",
    "DTypeError",
    "FlapMAVError",
    "InvalidConfigError",
    "InvalidInputError",
    "InvalidParameterError",
    "ShapeError",
    "SimulationError",
]


class FlapMAVError(Exception):
    """Base class of every flapmav_env exception."""


class InvalidParameterError(FlapMAVError, ValueError):
    """A vehicle parameter is outside its allowed range (the message names field and range)."""


class InvalidInputError(FlapMAVError, ValueError):
    """A control input, state or action is outside its allowed range or not finite."""


class InvalidConfigError(FlapMAVError, ValueError):
    """An option (fidelity, steps per beat, thread count, ...) is invalid."""


class ShapeError(FlapMAVError, ValueError):
    """An array argument has the wrong shape."""


class DTypeError(FlapMAVError, TypeError):
    """An argument has the wrong type or dtype."""


class ConcurrentUseError(FlapMAVError, RuntimeError):
    """A native object (a ``Batch``, an env's core, a ``ControllerBank``) was called from a
    second thread while another call on it ran with the GIL released: use one object per
    thread."""


class SimulationError(FlapMAVError, RuntimeError):
    """An internal failure of the simulator (a bug: please report it)."""


_P = ParamSpec("_P")
_R = TypeVar("_R")
_PROCESSING = re.compile(r"while processing '(\w+)'")


def named_argument_types(f: Callable[_P, _R]) -> Callable[_P, _R]:
    """`f` (a native function) with pyo3's argument-conversion ``TypeError`` re-raised as
    :class:`DTypeError` naming the argument (pyo3 names it only in the exception's note),
    and its ``OverflowError`` (an int too large for a float) as :class:`InvalidInputError`."""

    @functools.wraps(f)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        try:
            return f(*args, **kwargs)
        except (TypeError, OverflowError) as e:
            if isinstance(e, FlapMAVError):
                raise
            arg = next(
                (m.group(1) for n in getattr(e, "__notes__", ()) if (m := _PROCESSING.search(n))), None
            )
            if arg is None:
                raise
            if isinstance(e, OverflowError):
                # An int beyond the float range (10**400) for a float argument.
                raise InvalidInputError(f"`{arg}` of {f.__name__}() is out of range: {e}") from e
            raise DTypeError(
                f"`{arg}` of {f.__name__}() has the wrong type: {e} (see help({f.__name__}))"
            ) from e

    # Pickled by reference to the package's name, not the native module's (whose
    # attribute of that name is the unwrapped function).
    wrapper.__module__ = "flapmav_env"
    return wrapper
