"""Ball arithmetic (python-flint's arb and acb) for the proofs: availability, balls of intervals,
midpoints, exact conversions and rigorous upper bounds of spectral norms.

An arb ball ``[m +- r]`` holds every real number within ``r`` of ``m``; arithmetic on balls
returns balls that hold every result of the operation on their members (rigorous, with outward
rounding). An acb ball is a pair of arb balls (real and imaginary part); ``arb_mat`` and
``acb_mat`` are matrices of such balls.

Norm bounds
-----------
:func:`norm_upper` bounds the spectral norm ``||X||_2`` of every matrix of a ball matrix from
above by the smallest of

* ``||X||_F`` and ``sqrt(||X||_1 ||X||_inf)`` of the entries' upper moduli ``|mid| + rad``
  (both are upper bounds of ``||X||_2``);
* ``sigma_max(mid) (1 + SVD_REL) + ||rad||_F`` (Weyl's inequality for the radius part; the
  floating-point largest singular value is exact for a matrix within ``p(n) eps ||X||`` of the
  midpoint, because the SVD is backward stable, which :data:`SVD_REL` allows for).

Every bound is rounded up by a relative ``1e-12`` and an absolute ``1e-300``.
"""

from __future__ import annotations

import math

import numpy as np

from hm_controller.validation import ParameterError

try:  # python-flint is a dependency; the float verification works without it
    from flint import acb, acb_mat, arb, arb_mat
except ImportError:  # pragma: no cover - exercised only without python-flint
    acb = acb_mat = arb = arb_mat = None

__all__ = ["available", "require_flint", "ball", "midpoint", "to_acb", "norm_upper", "SVD_REL",
           "acb", "acb_mat", "arb", "arb_mat"]

#: Relative bound on the error of a floating-point largest singular value [-] (the SVD is backward
#: stable: the computed value is exact for a matrix within ``p(n) eps ||X||``; ``p(n) <= 1e5`` here).
SVD_REL = 1e-10


def available() -> bool:
    """True if python-flint (arb balls) is installed."""
    return arb is not None


def require_flint() -> None:
    """Raise :class:`~hm_controller.validation.ParameterError` if python-flint is not installed."""
    if arb is None:
        raise ParameterError("the ball-arithmetic proofs need python-flint (pip install python-flint)")


def ball(lo: float, hi: float | None = None):
    """The arb ball enclosing ``[lo, hi]`` (the point ``lo`` if ``hi`` is ``None`` or equal).

    Parameters
    ----------
    lo, hi : float
        Ends of the interval (any unit; the ball has the same).

    Returns
    -------
    flint.arb
    """
    require_flint()
    if hi is None or hi == lo:
        return arb(float(lo))
    return arb(float(lo)).union(arb(float(hi)))


def midpoint(M) -> np.ndarray:
    """Float (complex for an acb_mat) midpoint of an arb_mat or acb_mat, as an array."""
    out = np.array([[complex(x.mid()) if isinstance(x, acb) else float(x.mid()) for x in row]
                    for row in M.tolist()])
    return out


def to_acb(X: np.ndarray):
    """The exact complex ball matrix (radii 0) of a float or complex array."""
    return acb_mat([[acb(complex(v).real, complex(v).imag) for v in row] for row in np.asarray(X)])


def norm_upper(M) -> float:
    """Upper bound of the spectral norm of every matrix of a ball matrix (or of a float array).

    Parameters
    ----------
    M : flint.arb_mat, flint.acb_mat or ndarray
        The matrix (unit of its entries).

    Returns
    -------
    float
        ``>= ||X||_2`` for every ``X`` in ``M`` (module docstring).
    """
    if isinstance(M, np.ndarray):
        a = np.abs(M)
        best = math.inf
    else:
        ent = M.tolist()
        mid = np.array([[complex(x.mid()) if isinstance(x, acb) else float(x.mid()) for x in row] for row in ent])
        rad = np.array([[float(x.rad()) for x in row] for row in ent]) * (1.0 + 1e-12)
        a = np.abs(mid) + rad
        best = float(np.linalg.norm(mid, 2)) * (1.0 + SVD_REL) + math.sqrt(float(np.sum(rad * rad)))
    fro = math.sqrt(float(np.sum(a * a)))
    one = float(np.max(np.sum(a, axis=0)))
    inf = float(np.max(np.sum(a, axis=1)))
    return (1.0 + 1e-12) * min(fro, math.sqrt(one * inf), best) + 1e-300
