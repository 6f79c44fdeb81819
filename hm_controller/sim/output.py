"""Files written by the simulator: trajectory CSV and measures JSON, written atomically.

Every file is first written to a temporary file in its target directory and then renamed
(:func:`os.replace`), so that an error leaves nothing half-written.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

_UMASK = os.umask(0)
os.umask(_UMASK)

__all__ = ["TRAJECTORY_COLUMNS", "trajectory_rows", "trajectory_csv_text", "atomic_write_many", "json_text"]

#: Columns of the trajectory CSV (units: s, -, -, m, m/s, m/s^2, m, m/s^2 x 4, -).
TRAJECTORY_COLUMNS = ("time", "vehicle", "kind", "position", "speed", "acceleration", "gap", "u",
                      "u_human", "u_machine", "u_h_pred", "alpha_h")


def _fmt(x) -> str:
    if isinstance(x, str):
        return x
    x = float(x)
    return "" if math.isnan(x) else repr(round(x, 10))


def trajectory_rows(res):
    """Rows of the trajectory table, one per step ``k = 0 .. N-1`` and vehicle (see :data:`TRAJECTORY_COLUMNS`).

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


def atomic_write_many(files: dict) -> None:
    """Write ``{path: text or bytes}``: all to temporary files first, then rename them all."""
    temps = []
    try:
        for path, content in files.items():
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            temps.append((tmp, path))
            os.chmod(tmp, 0o666 & ~_UMASK)
            mode = "wb" if isinstance(content, bytes) else "w"
            with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as fh:
                fh.write(content)
        for tmp, path in temps:
            os.replace(tmp, path)
        temps = []
    finally:
        for tmp, _ in temps:
            with contextlib.suppress(OSError):
                os.unlink(tmp)

