"""Figures of ``hmcacc verify`` (drawing only; the data come from :mod:`verification.report`).

* :func:`plot_bode` - Bode magnitudes over frequency for a grid of ``alpha_h``: the acceleration
  channel ``|G_{a,a}|`` (python-control), the far-platoon amplification ``rho``, the strict bound
  ``sigma_max`` and the ideal-preview scalar transfer ``|T|``;
* :func:`plot_amplification` - ``rho`` at the Case 2 frequency over ``alpha_h`` with the
  simulated far-pair Θ and both ``alpha*``;
* :func:`plot_odd` - the ODD map (``alpha*`` over the loop parameters), in the spirit of the
  paper's Fig. 6.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_bode", "plot_amplification", "plot_odd"]

#: Resolution of the PNGs [dots per inch].
DPI = 110


def _png(fig) -> bytes:
    """The figure as PNG bytes (the caller commits the files of a run together)."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    return buf.getvalue()


def plot_bode(curves: dict, f0: float) -> bytes:
    """Bode-magnitude panels.

    Parameters
    ----------
    path : path-like
        PNG to write.
    curves : dict
        ``{alpha_h: {"f": Hz array, "G_aa": |.|, "rho": .., "sigma": .., "T": |T|}}``.
    f0 : float
        Case 2 excitation frequency [Hz] (marked).
    """
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    panels = (("G_aa", "|G_{a,a}| (acceleration to acceleration)"), ("rho", "far-platoon amplification rho(G)"),
              ("sigma", "strict bound sigma_max(G)"), ("T", "|T| scalar transfer, ideal preview"))
    cmap = plt.get_cmap("viridis")
    alphas = sorted(curves)
    for ax, (key, title) in zip(axes.ravel(), panels):
        for j, a in enumerate(alphas):
            c = curves[a]
            ax.semilogx(c["f"], 20 * np.log10(np.maximum(c[key], 1e-12)), color=cmap(j / max(len(alphas) - 1, 1)),
                        label=f"alpha_h={a:.3g}")
        ax.axhline(0.0, color="k", lw=0.8, ls="--")
        ax.axvline(f0, color="r", lw=0.8, ls=":")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("magnitude [dB]")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("frequency [Hz]")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle("Closed-loop follower: frequency responses (red: Case 2 excitation)")
    return _png(fig)


def plot_amplification(alphas, rho0, far_rows, alpha_star, alpha_star_sim=None) -> bytes:
    """``rho(G(exp(j theta0)))`` over ``alpha_h`` with the simulated far-pair Θ.

    Parameters
    ----------
    path : path-like
    alphas, rho0 : array_like
        ``alpha_h`` [-] and the analytic amplification [-].
    far_rows : list of dict
        Rows of :func:`verification.agreement.far_theta_grid` (``alpha_h``, ``theta_far``).
    alpha_star, alpha_star_sim : float or None
        Analytic and simulated ``alpha*`` [-].
    """
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(alphas, rho0, "b-", label="analytic rho(G) at the Case 2 frequency")
    for r in far_rows:
        ax.plot([r["alpha_h"]] * len(r["theta_far"]), r["theta_far"], "ko", ms=5, mfc="none")
    n_cav = sorted({r["n_cav"] for r in far_rows})
    ax.plot([], [], "ko", mfc="none", label=f"simulated Theta, farthest pairs ({'/'.join(map(str, n_cav))} CAVs)")
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    if alpha_star is not None:
        ax.axvline(alpha_star, color="b", ls=":", label=f"alpha* analytic = {alpha_star:.4f}")
    if alpha_star_sim is not None:
        ax.axvline(alpha_star_sim, color="g", ls="-.", label=f"alpha* simulated = {alpha_star_sim:.4f}")
    ax.set_xlabel("human authority alpha_h [-]")
    ax.set_ylabel("amplification per vehicle [-]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _png(fig)


def plot_odd(odd: dict, note: str | None = None) -> bytes:
    """``alpha*`` over each parameter of the ODD map (:func:`verification.odd.odd_map`).

    ``note``: a line under the title (the interval-proven band ``alpha*`` and the robust one).
    """
    names = [k for k, v in odd.items() if isinstance(v, dict)]
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, names):
        d = odd[name]
        ys = [np.nan if a is None else a for a in d["alpha_star"]]
        ax.plot(d["values"], ys, "o-")
        ax.axvline(d["base"], color="r", ls=":", lw=0.8)
        ax.set_xlabel(f"{name} [{d['unit']}]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("alpha* at the Case 2 frequency [-]")
    fig.suptitle("ODD of string stability: critical human authority (red: preset)"
                 + ("" if note is None else "\n" + note), fontsize=10 if note else None)
    return _png(fig)
