"""Figures of ``hmcacc reproduce`` in the spirit of the paper's Figs. 3-9 (matplotlib, Agg backend).

Only drawing: every number comes from an :class:`~hm_controller.studies.reproduce.Evaluation`.
:func:`render_all` returns PNG bytes by file name (the caller writes them).
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.dynamics import fuse  # noqa: E402
from .report import FIGURE_NAMES  # noqa: E402

__all__ = ["render_all", "fig_takeover", "fig_composition", "fig_gaps_alpha", "fig_odd",
           "fig_accel_range", "fig_gap_distribution", "fig_traffic", "fig_robustness"]

_STRATEGY_TITLES = {"direct": "I: direct takeover", "constant": "II: 30 % to human",
                    "linear": "III: linear gradient"}
_ORDER = ("direct", "constant", "linear")


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def _available(wanted, runs: dict) -> list:
    """The wanted ``alpha_h`` values that were run (else the first four that were)."""
    have = [a for a in wanted if a in runs]
    return have or sorted(runs)[:4]


def _cav_lines(ax, t, y, n, label_prefix="CAV"):
    for i in range(n):
        ax.plot(t, y[:, i], lw=1.0, label=f"{label_prefix} {i + 1}")


def fig_takeover(ev) -> bytes:
    """Fig. 3: gap, speed difference and acceleration of the CAVs for the three takeovers."""
    fig, axes = plt.subplots(3, 3, figsize=(13, 8), sharex=True)
    for j, s in enumerate(_ORDER):
        r = ev.case1[s]
        n = r.n_cav
        c = r.cav
        _cav_lines(axes[0, j], r.t, r.gap[:, c], n)
        _cav_lines(axes[1, j], r.t, r.v[:, 0:n] - r.v[:, c], n)
        _cav_lines(axes[2, j], r.t, r.a[:, c], n)
        axes[2, j].axhline(ev.preset.hard_brake, color="r", ls="--", lw=0.8)
        axes[0, j].set_title(_STRATEGY_TITLES[s])
        axes[2, j].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("gap [m]")
    axes[1, 0].set_ylabel("Δv = v_p − v [m/s]")
    axes[2, 0].set_ylabel("acceleration [m/s²]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Case 1: CACC takeover maneuver (leader at constant speed)")
    fig.tight_layout()
    return _png(fig)


def fig_composition(ev, cav: int = 3) -> bytes:
    """Fig. 4: the acceleration of one CAV and its human / machine composition (Eq. (6))."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for j, s in enumerate(_ORDER):
        r = ev.case1[s]
        i = min(cav, r.n_cav)
        t = r.t[:-1]
        al = r.alpha_h[:, i]
        hum = fuse(r.u_driver[:, i], 0.0, al)      # the human and machine terms of Eq. (6)
        mac = fuse(0.0, r.u_machine[:, i], al)
        ax = axes[j]
        ax.fill_between(t, 0, hum, color="tab:red", alpha=0.4, step="post", label="α_h u_h (human)")
        ax.fill_between(t, 0, mac, color="tab:green", alpha=0.4, step="post", label="α_m u_m (machine)")
        ax.plot(t, r.u[:, i], color="k", lw=1.0, label="fused u")
        ax.axhline(ev.preset.hard_brake, color="r", ls="--", lw=0.8)
        ax2 = ax.twinx()
        ax2.plot(t, al, color="tab:blue", lw=0.8, ls=":")
        ax2.set_ylim(-0.05, 1.05)
        if j == 2:
            ax2.set_ylabel("α_h [-] (dotted)")
        ax.set_title(f"{_STRATEGY_TITLES[s]} (CAV {i})")
        ax.set_xlabel("time [s]")
    axes[0].set_ylabel("acceleration [m/s²]")
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return _png(fig)


def fig_gaps_alpha(ev) -> bytes:
    """Fig. 5: Case 2 gap deviations of the CAVs for several ``alpha_h``."""
    alphas = _available(ev.plan.fig5_alphas, ev.case2)
    fig, axes = plt.subplots(1, len(alphas), figsize=(14, 3.6), sharey=True, squeeze=False)
    axes = axes[0]
    for ax, a in zip(axes, alphas):
        p = ev.case2[a]
        r = p.result
        _cav_lines(ax, r.t, r.gap[:, r.cav] - r.gap_equilibrium, r.n_cav)
        ax.set_title(f"α_h = {a:g}  (Θ_max = {np.max(p.theta):.2f})")
        ax.set_xlabel("time [s]")
    axes[0].set_ylabel("gap − equilibrium [m]")
    axes[0].legend(fontsize=7)
    fig.suptitle("Case 2: following-gap oscillations along the platoon")
    fig.tight_layout()
    return _png(fig)


def fig_odd(ev) -> bytes:
    """Fig. 6: the ODD, gap range per CAV and Θ per pair over ``alpha_h``, with ``alpha*``."""
    pts = sorted(ev.case2.values(), key=lambda p: p.alpha_h)
    al = np.array([p.alpha_h for p in pts])
    gr = np.array([p.gap_range for p in pts])
    th = np.array([p.theta for p in pts])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for i in range(gr.shape[1]):
        axes[0].plot(al, gr[:, i], marker=".", label=f"CAV {i + 1}")
    axes[0].set_xlabel("α_h [-]")
    axes[0].set_ylabel("gap range [m]")
    axes[0].set_title("I: gap range")
    axes[0].legend(fontsize=7)
    for j in range(th.shape[1]):
        axes[1].plot(al, th[:, j], marker=".", label=f"Θ {j + 2},{j + 1}")
    axes[1].axhline(1.0, color="k", lw=0.8)
    if np.isfinite(ev.alpha_star):
        for ax in axes:
            ax.axvline(ev.alpha_star, color="r", ls="--", lw=0.8)
        axes[1].text(ev.alpha_star, axes[1].get_ylim()[1], f" α* = {ev.alpha_star:.3f}", color="r",
                     va="top", fontsize=8)
    axes[1].set_xlabel("α_h [-]")
    axes[1].set_ylabel("Θ [-] (Eq. (67))")
    axes[1].set_title("II: oscillation propagation rate")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    return _png(fig)


def fig_accel_range(ev) -> bytes:
    """Fig. 7: acceleration range of the leader and every CAV for several ``alpha_h``."""
    alphas = _available(ev.plan.fig7_alphas, ev.case2)
    fig, axes = plt.subplots(1, len(alphas), figsize=(14, 3.6), sharey=True, squeeze=False)
    axes = axes[0]
    for ax, a in zip(axes, alphas):
        rng = ev.case2[a].accel_range
        labels = ["HV"] + [f"{i}" for i in range(1, rng.size)]
        ax.bar(labels, rng, color=["grey"] + ["tab:blue"] * (rng.size - 1))
        ax.set_title(f"α_h = {a:g}")
        ax.set_xlabel("vehicle")
    axes[0].set_ylabel("acceleration range [m/s²]")
    fig.suptitle("Case 2: perceived safety")
    fig.tight_layout()
    return _png(fig)


def fig_gap_distribution(ev) -> bytes:
    """Fig. 8: Case 3 gap distributions per CAV and the minimum gap over ``alpha_h``."""
    alphas = _available(ev.plan.fig8_alphas, ev.case3)
    fig, axes = plt.subplots(1, len(alphas) + 1, figsize=(16, 3.8))
    gs = ev.preset.gap_safe
    for ax, a in zip(axes, alphas):
        r = ev.case3[a]
        ax.boxplot([r.gap[:, i] for i in range(1, r.n_cav + 1)])
        ax.set_xticks(range(1, r.n_cav + 1), [str(i) for i in range(1, r.n_cav + 1)])
        ax.axhline(gs, color="r", ls="--", lw=0.8)
        ttl = f"α_h = {a:g}" + ("  COLLISION" if r.collision is not None else "")
        ax.set_title(ttl)
        ax.set_xlabel("CAV")
    axes[0].set_ylabel("gap [m]")
    al = sorted(ev.case3)
    mg = [ev.case3_rows[a]["min_gap_all"] for a in al]
    axes[-1].plot(al, mg, marker=".")
    axes[-1].axhline(gs, color="r", ls="--", lw=0.8, label="safety threshold")
    axes[-1].set_xlabel("α_h [-]")
    axes[-1].set_ylabel("minimum gap [m]")
    axes[-1].legend(fontsize=7)
    fig.suptitle("Case 3: hard brake of the leader")
    fig.tight_layout()
    return _png(fig)


def fig_traffic(ev) -> bytes:
    """Fig. 9: time-space diagrams of the whole string (speed in colour) and the durations.

    Positions are drawn in a frame moving at the cruise speed (``x - v_c t``), so that the
    oscillation's waves are visible.
    """
    alphas = sorted(ev.traffic)
    show = _available(ev.plan.fig9_alphas, ev.traffic)[:3]
    fig, axes = plt.subplots(1, len(show) + 1, figsize=(16, 4))
    vmin = min(float(np.min(ev.traffic[a].v)) for a in show)
    vmax = max(float(np.max(ev.traffic[a].v)) for a in show)
    sc = None
    for ax, a in zip(axes, show):
        r = ev.traffic[a]
        step = max(1, r.t.size // 400)
        for i in range(r.x.shape[1]):
            sc = ax.scatter(r.t[::step], r.x[::step, i] - ev.preset.cruise_speed * r.t[::step], c=r.v[::step, i],
                            s=1, cmap="jet_r", vmin=vmin, vmax=vmax)
        ax.set_title(f"α_h = {a:g}")
        ax.set_xlabel("time [s]")
    axes[0].set_ylabel("position − v_c t [m]")
    if sc is not None:
        fig.colorbar(sc, ax=axes[len(show) - 1], label="speed [m/s]")
    durs = [ev.traffic_duration[a] for a in alphas]
    axes[-1].bar([f"{a:g}" for a in alphas], durs)
    axes[-1].set_xlabel("α_h [-]")
    axes[-1].set_ylabel("upstream oscillation duration [s]")
    axes[-1].set_title("IV: traffic influence")
    fig.tight_layout()
    return _png(fig)


def render_all(ev) -> dict:
    """All figures as ``{file name: PNG bytes}``."""
    funcs = (fig_takeover, fig_composition, fig_gaps_alpha, fig_odd, fig_accel_range,
             fig_gap_distribution, fig_traffic)
    return {name: f(ev) for name, f in zip(FIGURE_NAMES, funcs)}


_DIM_TITLES = {"reaction_delay": "over reaction delay", "driver_population": "driver population",
               "period": "over excitation period", "threshold": "over the threshold"}


def fig_robustness(name: str, rob: dict) -> bytes:
    """Where a claim holds: one panel per dimension of its robustness
    (:func:`hm_controller.studies.reproduce.assess_robustness`), the claim's measures over the
    dimension's values, its reference (line or band), and green/red marks where it holds/fails."""
    dims = [(k, d) for k, d in rob.items() if isinstance(d, dict) and "holds" in d and d["values"]]
    fig, axes = plt.subplots(1, len(dims), figsize=(4.6 * len(dims), 4.0), squeeze=False)
    for ax, (key, d) in zip(axes[0], dims):
        x = np.asarray(d["values"], float)
        pop = key == "driver_population"
        for label, ys in d["series"].items():
            y = np.asarray([np.nan if v is None else v for v in ys], float)
            if pop:
                ax.scatter(x, y, s=12, label=label)
            else:
                ax.plot(x, y, marker="o", ms=3, lw=1.0, label=label)
        ref = d.get("reference")
        if isinstance(ref, (list, tuple)):
            ax.axhspan(ref[0], ref[1], color="g", alpha=0.12)
        elif ref is not None:
            ax.axhline(ref, color="k", ls="--", lw=0.8)
        h = np.asarray(d["holds"], bool)
        ax.scatter(x[h], np.zeros(h.sum()), marker="|", color="g", transform=ax.get_xaxis_transform(), s=150)
        ax.scatter(x[~h], np.zeros((~h).sum()), marker="x", color="r", transform=ax.get_xaxis_transform(), s=30)
        ax.set_xlabel(f"{'driver ' if pop else ''}{d['parameter']} [{d['unit']}]")
        ax.set_title(f"{_DIM_TITLES.get(key, key)}: holds {sum(d['holds'])}/{d['n']}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"robustness of {name.replace('_', ' ')} (green: holds, red ×: fails)", fontsize=10)
    fig.tight_layout()
    return _png(fig)
