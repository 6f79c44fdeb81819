"""Contents of the simulator's files: the trajectory CSV and JSON texts.

They are rendered here and written by :func:`hm_controller.files.commit_files` (all files of a
command or none).
"""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

__all__ = ["TRAJECTORY_COLUMNS", "trajectory_rows", "trajectory_csv_text", "json_text"]

#: Columns of the trajectory CSV (units: s, -, -, m, m/s, m/s^2, m, m/s^2 x 4, -).
TRAJECTORY_COLUMNS = ("time", "vehicle", "kind", "position", "speed", "acceleration", "gap", "u",
                      "u_human", "u_machine", "u_h_pred", "alpha_h")


def _fmt(x) -> str:
    if isinstance(x, str):
        return x
    x = float(x)
    return "" if math.isnan(x) else repr(round(x, 10))


def trajectory_rows(res):
    """Rows of the trajectory table, one per step ``k = 0, ..., N-1`` and vehicle (see :data:`TRAJECTORY_COLUMNS`).

    ``u`` is the applied command, ``u_human`` the driver's command (for IDM vehicles their IDM
    command), ``u_machine``/``u_h_pred``/``alpha_h`` are empty for vehicles without a controller.
    """
    kinds = res.kinds
    N, nv = res.u.shape
    for k in range(N):
        t = res.t[k]
        for i in range(nv):
            yield (t, i, kinds[i], res.x[k, i], res.v[k, i], res.a[k, i], res.gap[k, i], res.u[k, i],
                   res.u_driver[k, i], res.u_machine[k, i], res.u_h_pred[k, i], res.alpha_h[k, i])


def trajectory_csv_text(res) -> str:
    """The trajectory table as CSV text with a header."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TRAJECTORY_COLUMNS)
    for row in trajectory_rows(res):
        w.writerow([_fmt(c) if not isinstance(c, (int, np.integer)) else str(c) for c in row])
    return buf.getvalue()


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    return obj


def json_text(obj) -> str:
    """Indented JSON; non-finite numbers become ``null``."""
    return json.dumps(_clean(obj), indent=2, allow_nan=False) + "\n"

