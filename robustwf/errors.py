"""Typed errors of robustwf, and the one family of value checks that raise them.

Every error that comes from bad input names the field, what was expected and what was
received, so a user can fix the call without reading the source.

The checks
    :func:`check_finite`, :func:`check_range`, :func:`check_positive` and :func:`check_bounds`
    share one conversion and one interval test, so their strictness is stated in their
    arguments rather than in copies. Every check rejects NaN, infinity, booleans (a bool or a
    boolean array) and values that are not numbers; an interval says which ends it includes
    (``closed``); a positive quantity says whether zero is allowed (``allow_zero``); a pair of
    bounds may be required to lie within an interval (``within``). Each raises ``error``
    (:class:`InputError` by default, or a subclass such as :class:`ConfigError` for case files)
    naming the field, and returns the value as a float (a scalar) or a float array.
    :func:`read_yaml` is the check of a YAML input file: missing, unreadable, not UTF-8 text
    or not YAML, it raises the error naming the file.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "RobustWFError",
    "InputError",
    "ConfigError",
    "DataError",
    "LinkError",
    "ProtocolError",
    "all_finite",
    "check_bounds",
    "check_count",
    "check_finite",
    "check_positive",
    "check_range",
    "read_yaml",
]


class RobustWFError(Exception):
    """Base class of every error robustwf raises on purpose."""


class InputError(RobustWFError, ValueError):
    """A function argument has the wrong shape, type or value.

    Parameters
    ----------
    field
        Name of the offending argument or field.
    expected
        What was expected, in words (``"a finite number in [0, 1]"``).
    received
        What was received (its ``repr`` is shown on one line, shortened).
    """

    def __init__(self, field: str, expected: str, received: Any):
        self.field = field
        self.expected = expected
        self.received = received
        text = re.sub(r"\s*\n\s*", " ", repr(received))
        if len(text) > 200:
            text = text[:197] + "..."
        super().__init__(f"{field}: expected {expected}, received {text}")


class ConfigError(InputError):
    """A configuration file or mapping (case, parameters, layout) is invalid.

    Parameters
    ----------
    field, expected, received
        As for :class:`InputError`.
    """


class DataError(InputError):
    """A data file or dataset lacks a variable, or holds one of the wrong kind.

    Parameters
    ----------
    field, expected, received
        As for :class:`InputError`.
    """


class LinkError(RobustWFError):
    """The controller link cannot be set up (bad address, refused security settings)."""


class ProtocolError(InputError):
    """A message on the controller link does not follow the declared field layout.

    Parameters
    ----------
    field, expected, received
        As for :class:`InputError`.
    """


_CLOSED = ("both", "neither", "left", "right")


def _numbers(field: str, value: Any, expected: str, error: type[InputError]) -> np.ndarray:
    """``value`` as a float array; ``error`` if it holds booleans, complex numbers, anything
    else that is not a number, NaN or inf."""
    import numpy as np

    try:
        raw = np.asarray(value)
        arr = None if raw.dtype.kind in "bc" else np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as err:
        raise error(field, expected, value) from err
    has_bool = arr is None or (isinstance(value, (list, tuple)) and any(
        isinstance(v, (bool, np.bool_)) for v in np.asarray(value, dtype=object).flat))
    if has_bool or not np.all(np.isfinite(arr)):
        raise error(field, expected, value)
    return arr


def _checked(field: str, value: Any, expected: str, error: type[InputError],
             inside: Callable[[np.ndarray], np.ndarray] | None = None) -> float | np.ndarray:
    """``value`` as a float (a scalar) or a float array, every element finite and ``inside``."""
    import numpy as np

    arr = _numbers(field, value, expected, error)
    if inside is not None and not np.all(inside(arr)):
        raise error(field, expected, value)
    return float(arr) if arr.ndim == 0 else arr


def _interval(low: float, high: float, closed: str
              ) -> tuple[str, Callable[[np.ndarray], np.ndarray]]:
    """The interval's text and its membership test."""
    if closed not in _CLOSED:
        raise InputError("closed", f"one of {list(_CLOSED)}", closed)
    left, right = closed in ("both", "left"), closed in ("both", "right")
    text = f"{'[' if left else '('}{low}, {high}{']' if right else ')'}"

    def inside(arr: np.ndarray) -> np.ndarray:
        return (arr >= low if left else arr > low) & (arr <= high if right else arr < high)

    return text, inside


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


#: up to this many values, :func:`all_finite` checks a list (cheaper than two NumPy calls)
_SMALL = 64


def all_finite(values: np.ndarray) -> bool:
    """Whether every value of the float array ``values`` is finite (no NaN or inf): the
    check of values that arrive every time step (set-points, measurements), on a list for
    arrays of a few values, where NumPy's reductions cost more than the loop.

    Parameters
    ----------
    values
        A float array, any shape.
    """
    if values.size <= _SMALL:
        return all(map(math.isfinite, values.ravel().tolist()))
    import numpy as np

    return bool(np.isfinite(values).all())


def check_finite(field: str, value: Any, *, error: type[InputError] = InputError,
                 unit: str = "") -> float | np.ndarray:
    """``value`` as floats, or ``error`` if it holds NaN, infinity or anything but numbers.

    Parameters
    ----------
    field
        Name of the argument, shown in the error.
    value
        A number or array-like of numbers.
    error
        The error class raised (:class:`InputError`, or :class:`ConfigError` for case files).
    unit
        Unit of the value, shown in the error (``"m"``).

    Returns
    -------
    float or numpy.ndarray
        The value: a float for a scalar, else a float array.
    """
    return _checked(field, value, f"finite numbers{_unit(unit)} (no NaN or inf)", error)


def check_range(field: str, value: Any, low: float, high: float, *, closed: str = "both",
                error: type[InputError] = InputError, unit: str = "") -> float | np.ndarray:
    """``value`` as floats, or ``error`` unless every element is a number in the interval.

    Parameters
    ----------
    value
        A number or array-like of numbers; NaN and infinity are rejected.
    low, high
        Bounds of the interval.
    closed
        ``"both"`` for [low, high], ``"neither"`` for (low, high), ``"left"`` for [low, high),
        ``"right"`` for (low, high].
    field, error, unit
        As for :func:`check_finite` (the unit is that of the value and the bounds).

    Returns
    -------
    float or numpy.ndarray
        The value: a float for a scalar, else a float array.
    """
    text, inside = _interval(low, high, closed)
    return _checked(field, value, f"values in {text}{_unit(unit)}", error, inside)


def check_positive(field: str, value: Any, *, allow_zero: bool = False,
                   error: type[InputError] = InputError, unit: str = "") -> float | np.ndarray:
    """``value`` as floats, or ``error`` unless every element is a finite number > 0 (>= 0 with
    ``allow_zero``).

    Parameters
    ----------
    value
        A number or array-like of numbers.
    allow_zero
        Accept zero (a non-negative quantity).
    field, error, unit
        As for :func:`check_finite`.

    Returns
    -------
    float or numpy.ndarray
        The value: a float for a scalar, else a float array.
    """
    kind = "non-negative" if allow_zero else "positive"
    plural = isinstance(value, (list, tuple)) or getattr(value, "ndim", 0) > 0
    expected = (f"{kind} numbers" if plural else f"a {kind} number") + _unit(unit)
    _, inside = _interval(0.0, float("inf"), "left" if allow_zero else "neither")
    return _checked(field, value, expected, error, inside)


def check_bounds(field: str, value: Any, error: type[InputError] = InputError, *,
                 within: tuple[float, float] | None = None, closed: str = "both"
                 ) -> tuple[float, float]:
    """A pair ``(low, high)`` of finite numbers with ``low < high``, or ``error`` naming
    ``field``.

    Parameters
    ----------
    field
        Name of the argument or case key, shown in the error.
    value
        The pair.
    error
        The error class raised (:class:`InputError`, or :class:`ConfigError` for case files).
    within
        An interval ``(a, b)`` that both bounds must lie in; ``None`` for any finite bounds.
    closed
        Which ends of ``within`` a bound may equal, as for :func:`check_range`.

    Returns
    -------
    tuple of float
        ``(low, high)``.
    """
    import numpy as np

    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError) as err:
        raise error(field, "a pair [low, high]", value) from err
    expected = "finite bounds with low < high"
    if within is not None:
        text, inside = _interval(float(within[0]), float(within[1]), closed)
        expected += f" in {text}"
    pair = _numbers(field, list(value), expected, error)
    if not low < high or (within is not None and not np.all(inside(pair))):
        raise error(field, expected, value)
    return low, high


def check_count(field: str, value: Any, low: int = 1, high: int | None = None,
                reason: str = "") -> int:
    """An integer count in ``[low, high]`` as an int (``bool`` is rejected).

    Parameters
    ----------
    field
        Name of the argument or setting, shown in the error.
    value
        The count.
    low
        The smallest count allowed.
    high
        The largest count allowed (a resource limit); ``None`` for no upper limit.
    reason
        Why ``high`` is the limit, shown in the error (``"the machine's 16 cores"``).

    Returns
    -------
    int
        The count.
    """
    import numpy as np

    expected = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"
    if reason:
        expected += f" ({reason})"
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low
            or (high is not None and value > high)):
        raise InputError(field, expected, value)
    return int(value)


def read_yaml(path: Any, field: str, error: type[InputError] = ConfigError) -> Any:
    """The content of a YAML file, or ``error`` naming ``field`` and the file if it is missing,
    a folder, unreadable, not UTF-8 text or not valid YAML.

    Parameters
    ----------
    path
        The file (a path or a string).
    field
        Name of the option or key that gave the file, shown in the error.
    error
        The error class raised (:class:`ConfigError` by default).

    Returns
    -------
    Any
        What ``yaml.safe_load`` returns (``None`` for an empty file).
    """
    from pathlib import Path

    import yaml

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise error(field, "a readable YAML file", f"{path}: {err.strerror or err}") from err
    except UnicodeDecodeError as err:
        raise error(field, "a YAML file of UTF-8 text",
                    f"{path}: byte {err.object[err.start:err.start + 1]!r} at {err.start}"
                    ) from err
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        where = getattr(err, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where else ""
        problem = getattr(err, "problem", None) or type(err).__name__
        raise error(field, "valid YAML", f"{path}: {problem}{at}") from err
