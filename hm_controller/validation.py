"""Input validation shared by every public entry point.

Every check raises :class:`ParameterError` (a :class:`ValueError`) whose message names the
parameter, the expected range and the value given, e.g.
``"alpha_h must lie in [0, 1], got 1.3"``.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

__all__ = [
    "ParameterError",
    "check_real",
    "check_finite",
    "check_range",
    "check_positive",
    "check_nonnegative",
    "check_int_range",
    "check_array",
    "number_argument",
]


class ParameterError(ValueError):
    """A parameter or input lies outside its admissible range."""


def _fmt(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _brief(value, limit: int = 60) -> str:
    """``repr(value)``, shortened for a message (a 400-digit integer says nothing more)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _real(value) -> float:
    """``value`` as a float if it is a real number: ints, floats and numpy numbers, not booleans,
    strings or anything else ``float()`` would convert (``float(True) == 1.0``, ``float("0.3")``).

    Raises ``TypeError`` for a non-number and ``OverflowError`` for an int beyond the float range.
    """
    if type(value) is float:          # the common case, first (this runs several times per step)
        return value
    if isinstance(value, (bool, np.bool_, str, bytes)) or not isinstance(value, (int, float, np.number)):
        if not (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"):
            raise TypeError("not a real number")
    return float(value)


def check_real(name: str, value) -> float:
    """Return ``value`` as float, raising unless it is a real number or +-inf (not NaN, not a
    boolean or a string): for bounds, where an infinity switches the bound off."""
    try:
        x = _real(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a real number or +-inf, got {_brief(value)}") from None
    if math.isnan(x):
        raise ParameterError(f"{name} must be a real number or +-inf, got nan")
    return x


def check_finite(name: str, value) -> float:
    """Return ``value`` as float, raising if it is not a finite real number (booleans and
    strings are not numbers)."""
    try:
        x = _real(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a finite real number, got {_brief(value)}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be a finite real number, got {_fmt(x)}")
    return x


def check_range(name: str, value, lo: float, hi: float, *, lo_open: bool = False,
                hi_open: bool = False) -> float:
    """Return ``value`` as float, raising unless it is a real number with
    ``lo (<|<=) value (<|<=) hi``."""
    try:
        x = _real(value)
    except (TypeError, ValueError, OverflowError):
        x, shown = math.nan, _brief(value)
    else:
        if ((lo < x if lo_open else lo <= x) and (x < hi if hi_open else x <= hi)
                and x - x == 0.0):     # finite (inf - inf and nan - nan are nan)
            return x
        shown = _fmt(x)
    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    lo_s = "-inf" if lo == -math.inf else _fmt(lo)
    hi_s = "inf" if hi == math.inf else _fmt(hi)
    raise ParameterError(f"{name} must lie in {lb}{lo_s}, {hi_s}{rb}, got {shown}")


def check_positive(name: str, value) -> float:
    """Return ``value`` as float, raising unless it is finite and > 0."""
    return check_range(name, value, 0.0, math.inf, lo_open=True, hi_open=True)


def check_nonnegative(name: str, value) -> float:
    """Return ``value`` as float, raising unless it is finite and >= 0."""
    return check_range(name, value, 0.0, math.inf, hi_open=True)


def check_int_range(name: str, value, lo: int, hi: int | None = None) -> int:
    """Return ``value`` as int, raising unless it is an integer in ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            rng = f"[{lo}, {'inf' if hi is None else hi}]"
            raise ParameterError(f"{name} must be an integer in {rng}, got {_brief(value)}")
    v = int(value)
    if v < lo or (hi is not None and v > hi):
        rng = f"[{lo}, {'inf' if hi is None else hi}]"
        raise ParameterError(f"{name} must be an integer in {rng}, got {_brief(v)}")
    return v


def _fast_float_array(name: str, value: np.ndarray, length: int | None, lo: float, hi: float) -> bool:
    """The per-step path of :func:`check_array` (plans and previews are float arrays): True if
    ``value`` passes with two reductions (NaN-safe); False sends it through the full check."""
    if length is not None and value.size != length:
        raise ParameterError(f"{name} must have length {length}, got length {value.size}")
    if value.size == 0:
        return True
    if lo == -hi and np.abs(value).max() <= hi:
        return True            # one reduction for symmetric bounds (NaN fails the comparison)
    vmin, vmax = value.min(), value.max()
    return lo <= vmin and vmax <= hi and math.isfinite(vmin) and math.isfinite(vmax)


def _real_array(name: str, value) -> np.ndarray:
    """``value`` as a float array, refusing booleans, strings and other non-numbers."""
    try:
        # a list may mix booleans into numbers ([0.0, True] becomes a float array): look at each
        raw = np.asarray(value) if isinstance(value, np.ndarray) else np.asarray(value, dtype=object)
        if raw.dtype.kind == "O":
            raw = np.array([_real(v) for v in raw.reshape(-1)], dtype=float).reshape(raw.shape)
        elif raw.dtype.kind not in "iuf":
            raise TypeError("not real numbers")
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"{name} must be a sequence of real numbers, got {_brief(value)}") from None


def check_array(name: str, value: Iterable[float], length: int | None = None, *,
                lo: float = -math.inf, hi: float = math.inf) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array of the given length within ``[lo, hi]``
    (booleans and strings are not numbers)."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64 and value.ndim == 1:
        if _fast_float_array(name, value, length, lo, hi):
            return value
    arr = _real_array(name, value)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if length is not None and arr.size != length:
        raise ParameterError(f"{name} must have length {length}, got length {arr.size}")
    bounded = math.isfinite(lo) or math.isfinite(hi)
    if bounded:
        ok = bool(((arr >= lo) & (arr <= hi)).all())      # False for NaN as well
    else:
        ok = bool(np.isfinite(arr).all())
    if not ok:
        bad = ~np.isfinite(arr) | (arr < lo) | (arr > hi)
        i = int(np.flatnonzero(bad)[0])
        what = f"lie in [{_fmt(lo)}, {_fmt(hi)}]" if bounded else "be finite"
        raise ParameterError(f"{name} must {what}, got {float(arr[i])!r} at index {i}")
    return arr


def number_argument(text: str) -> float:
    """An ``argparse`` type: the number a command-line option gives, or a message saying it is none."""
    import argparse
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
