"""Figures of a sweep table (:mod:`hm_controller.studies.sweep`): a measure over one parameter (lines) or two (heatmap).

Only drawing: the numbers are the table's. Runs with an error or a missing measure are left out;
the runs that share a cell (other parameters, Monte-Carlo samples) are averaged, and a line figure
also shades their range (minimum to maximum).
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..validation import ParameterError  # noqa: E402
from .plots import _png  # noqa: E402

__all__ = ["plot_name", "cell_stats", "render_plots"]


def plot_name(p: dict) -> str:
    """File name of a ``[[plot]]`` figure."""
    parts = [p["measure"], "over", p["x"]] + ([p["y"]] if p.get("y") else []) + (["by", p["by"]] if p.get("by") else [])
    return "_".join(s.replace(".", "-") for s in parts) + ".png"


def _column(table, name: str) -> list:
    if name not in table.column_names:
        raise ParameterError(f"[[plot]] {name!r} is not a column of the table; columns: "
                             f"{', '.join(table.column_names)}")
    return table.column(name).to_pylist()


def _number(v):
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)) and math.isfinite(v):
        return float(v)
    return None


def cell_stats(table, measure: str, keys: list) -> dict:
    """``{(value of each key): (mean, min, max, count)}`` of ``measure`` over the successful runs."""
    status = _column(table, "status")
    m = _column(table, measure)
    ks = [_column(table, f"param.{k}") for k in keys]
    cells: dict = {}
    for i, s in enumerate(status):
        v = _number(m[i])
        if s != "ok" or v is None:
            continue
        cells.setdefault(tuple(k[i] for k in ks), []).append(v)
    return {c: (float(np.mean(v)), float(np.min(v)), float(np.max(v)), len(v)) for c, v in cells.items()}


def _lines(table, p: dict) -> bytes:
    keys = [p["x"]] + ([p["by"]] if p.get("by") else [])
    st = cell_stats(table, p["measure"], keys)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    groups = sorted({c[1:] for c in st}, key=repr)
    for g in groups:
        xs = sorted((c[0] for c in st if c[1:] == g), key=lambda x: (isinstance(x, str), x))
        mean = [st[(x, *g)][0] for x in xs]
        lo = [st[(x, *g)][1] for x in xs]
        hi = [st[(x, *g)][2] for x in xs]
        label = f"{p['by']} = {g[0]}" if g else p["measure"]
        pos = np.arange(len(xs)) if any(isinstance(x, str) for x in xs) else np.asarray(xs, float)
        ax.plot(pos, mean, marker="o", lw=1.2, label=label)
        if any(st[(x, *g)][3] > 1 for x in xs):
            ax.fill_between(pos, lo, hi, alpha=0.2)
        if pos.dtype.kind == "i":
            ax.set_xticks(pos, [str(x) for x in xs])
    ax.set_xlabel(p["x"])
    ax.set_ylabel(p["measure"])
    ax.grid(alpha=0.3)
    if groups and groups[0]:
        ax.legend(fontsize=8)
    return _png(fig)


def _heatmap(table, p: dict) -> bytes:
    st = cell_stats(table, p["measure"], [p["x"], p["y"]])
    order = lambda v: (isinstance(v, str), v)  # noqa: E731
    xs = sorted({c[0] for c in st}, key=order)
    ys = sorted({c[1] for c in st}, key=order)
    z = np.full((len(ys), len(xs)), np.nan)
    for (x, y), s in st.items():
        z[ys.index(y), xs.index(x)] = s[0]
    fig, ax = plt.subplots(figsize=(7, 5))
    im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:g}" if isinstance(x, float) else str(x) for x in xs], rotation=45)
    ax.set_yticks(range(len(ys)), [f"{y:g}" if isinstance(y, float) else str(y) for y in ys])
    ax.set_xlabel(p["x"])
    ax.set_ylabel(p["y"])
    fig.colorbar(im, ax=ax, label=p["measure"] + " (mean)")
    fig.tight_layout()
    return _png(fig)


def render_plots(table, plots) -> dict:
    """PNG bytes by file name (:func:`plot_name`) for each ``[[plot]]`` of a spec."""
    return {plot_name(p): (_heatmap(table, p) if p.get("y") else _lines(table, p)) for p in plots}
