"""The contract of an enclosure of the follower over an ``alpha_h`` box: what a proof method must
provide so that :mod:`verification.proofs.sweep` can prove string stability with it.

An *enclosure* stands for every follower ``(A(alpha), B(alpha), C(alpha), D(alpha))`` of
:func:`verification.lti.follower_lti` with ``alpha_h`` in a box ``[alpha_c - w, alpha_c + w]``
(``w`` = :attr:`Enclosure.half_width`, 0 for a single ``alpha_h``), as the chain of
:mod:`verification.proofs.chain` computes it in rigorous arithmetic. Its frequency response is
``G(z, alpha) = C (z I - A)^{-1} B + D`` at ``z = exp(j theta)``. Two methods implement it:
:class:`verification.proofs.taylor.TaylorLTI` (Taylor models in ``alpha_h``, the default) and
:class:`verification.proofs.balls.BallLTI` (balls with a mean-value form, kept for comparison).

The contract
------------
A subclass implements two methods; the public methods of :class:`Enclosure` call them, check
their arguments and results, and own the vocabulary of statuses (:data:`STATUSES`):

``_bound_impl(theta, h) -> (status, rho_mid)``
    ``theta`` [rad/sample] finite, ``h >= 0`` [rad/sample]. ``status`` is

    * ``"proven"`` only if ``rho(G(exp(j theta'), alpha)) < 1`` is *proven* for every
      ``|theta' - theta| <= h`` and every ``alpha_h`` of the box (a certificate checked in
      rigorous arithmetic: floating point may only choose it);
    * ``"witness"`` if the floating-point spectral radius of the response at the box centre
      exceeds ``1 + WITNESS_MARGIN`` (a sample showing the claim is false there, not a proof);
    * ``"open"`` otherwise (nothing is claimed; a narrower box may be proven).

    ``rho_mid`` [-] is that floating-point spectral radius at the centre (``nan`` if the
    resolvent could not be formed; then the status is ``"open"``), so the status is
    ``"witness"`` if and only if ``rho_mid > 1 + WITNESS_MARGIN``. The result depends on the arguments only
    (no state between calls other than caches), so a box can be evaluated in any order and in
    any process.
``_stable_impl(max_intervals) -> bool``
    True only if ``rho(A(alpha)) < 1`` is proven for every ``alpha_h`` of the box (with a
    time-headway machine: the relative dynamics, without the cruise-speed mode, whose eigenvalue
    is exactly 1; see :meth:`verification.proofs.balls.BallLTI.relative_A`); False says nothing.
    ``max_intervals`` bounds the work of an arc cover
    (:func:`verification.proofs.certificates.no_crossing`).

and sets the attributes

``half_width`` : float
    ``w`` [-], the half-width of the ``alpha_h`` box (0: a single ``alpha_h``);
``speed_index`` : int or None
    Index of the own-speed state of a time-headway follower (the last state), else ``None``.

:meth:`Enclosure.bound` raises :class:`ContractError` when an implementation breaks the contract
(a status outside :data:`STATUSES`, or one that disagrees with ``rho_mid``) and
:class:`~hm_controller.validation.ParameterError` on a bad ``theta`` or ``h``. A subclass that
does not implement both methods cannot be instantiated (:class:`abc.ABC`).
"""

from __future__ import annotations

import abc
import math

import numpy as np

from hm_controller.validation import ParameterError

__all__ = ["Enclosure", "ContractError", "STATUSES", "PROVEN", "WITNESS", "OPEN", "WITNESS_MARGIN"]

#: Statuses of :meth:`Enclosure.bound`.
STATUSES = ("proven", "witness", "open")
PROVEN, WITNESS, OPEN = STATUSES
#: A floating-point ``rho`` at the box centre above ``1 + WITNESS_MARGIN`` [-] is a witness.
WITNESS_MARGIN = 1e-9


class ContractError(RuntimeError):
    """An :class:`Enclosure` implementation returned what its contract forbids."""


class Enclosure(abc.ABC):
    """The follower over an ``alpha_h`` box, with the certificates the sweep needs (module docstring).

    Attributes
    ----------
    half_width : float
        Half-width ``w`` of the ``alpha_h`` box [-] (set by the subclass).
    speed_index : int or None
        Own-speed state of a time-headway follower, or ``None`` (set by the subclass).
    """

    half_width: float
    speed_index: int | None

    def bound(self, theta: float, h: float) -> tuple[str, float]:
        """Certificate of ``rho(G(exp(j theta'), alpha)) < 1`` on ``|theta' - theta| <= h``.

        Parameters
        ----------
        theta : float
            Centre frequency [rad/sample].
        h : float
            Half-width [rad/sample] of the frequency interval, ``>= 0``.

        Returns
        -------
        status : str
            One of :data:`STATUSES` (module docstring).
        rho_mid : float
            Floating-point ``rho(G)`` at the box centre [-] (``nan`` if not formed).
        """
        theta, h = float(theta), float(h)
        if not math.isfinite(theta):
            raise ParameterError(f"theta must be a finite frequency [rad/sample], got {theta!r}")
        if not (math.isfinite(h) and h >= 0.0):
            raise ParameterError(f"h must be a finite half-width >= 0 [rad/sample], got {h!r}")
        status, rho = self._bound_impl(theta, h)
        rho = float(rho)
        name = type(self).__name__
        if status not in STATUSES:
            raise ContractError(f"{name}._bound_impl returned status {status!r}, expected one of {STATUSES}")
        if status == WITNESS and not rho > 1.0 + WITNESS_MARGIN:
            raise ContractError(f"{name}._bound_impl returned a witness with rho_mid = {rho!r}, expected "
                                f"rho_mid > 1 + {WITNESS_MARGIN:g}")
        if status == PROVEN and not rho <= 1.0 + WITNESS_MARGIN:
            raise ContractError(f"{name}._bound_impl proved a box with rho_mid = {rho!r}, expected "
                                f"rho_mid <= 1 + {WITNESS_MARGIN:g}")
        if status == OPEN and rho > 1.0 + WITNESS_MARGIN:
            raise ContractError(f"{name}._bound_impl left a box open with rho_mid = {rho!r} > 1 + "
                                f"{WITNESS_MARGIN:g}, which is a witness")
        return status, rho

    def point(self, theta: float) -> str:
        """Status of :meth:`bound` at ``theta`` [rad/sample] alone (``h = 0``)."""
        return self.bound(theta, 0.0)[0]

    def stable(self, max_intervals: int = 4000) -> bool:
        """Proof of internal stability, ``rho(A(alpha)) < 1`` for every ``alpha_h`` of the box.

        Parameters
        ----------
        max_intervals : int
            Budget of an arc cover (:func:`verification.proofs.certificates.no_crossing`), >= 1.

        Returns
        -------
        bool
            True if proven; False says nothing.
        """
        if not (isinstance(max_intervals, (int, np.integer)) and max_intervals >= 1):
            raise ParameterError(f"max_intervals must be an integer >= 1, got {max_intervals!r}")
        out = self._stable_impl(int(max_intervals))
        if not isinstance(out, (bool, np.bool_)):
            raise ContractError(f"{type(self).__name__}._stable_impl returned {type(out).__name__}, expected bool")
        return bool(out)

    @abc.abstractmethod
    def _bound_impl(self, theta: float, h: float) -> tuple[str, float]:
        """``(status, rho_mid)`` on the box (module docstring); called by :meth:`bound`."""

    @abc.abstractmethod
    def _stable_impl(self, max_intervals: int) -> bool:
        """Proof of internal stability (module docstring); called by :meth:`stable`."""
