"""Simulated drivers of the CAVs and the upstream traffic (docs/simulation_loop.md, step 3).

Every driver perceives with a reaction delay of ``r = round(tau_r / dt)`` steps: at step ``k`` it
acts on what it saw at step ``max(k - r, 0)`` (before step ``r`` it outputs its step-0 value).

* ``mpc``: the paper's human (Theorem 1), the Stackelberg follower. With its own weights ``None``
  (default) it *is* the machine's belief: ``u_drv(k) = u_h_pred(k - r)``, the first command of the
  reaction function the controller evaluated at step ``k - r`` on the state measured then and the
  machine plan announced then. With its own :class:`~hm_controller.core.params.Weights` ``W_d`` (the
  true driver apart from the belief, docs/conventions.md, section 8.1) it commands the first
  element of *its own* Theorem 1 reaction, with ``W_d``, to the machine plan and authority
  sequence the controller computed at step ``k - r``, on the state measured then. It has no
  preview.
* ``idm``: the Intelligent Driver Model on the delayed own speed, predecessor speed and gap: a
  driver the machine did not plan with.
* ``recorded``: commands replayed from a CSV (columns ``time`` and ``u``, or ``u1 .. un`` for each
  CAV), linearly interpolated at ``t_k`` and held beyond the table's ends.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..core.params import Weights
from ..validation import ParameterError, check_nonnegative, check_positive, check_range

__all__ = ["DRIVER_KINDS", "IDMParams", "SCALE_KEYS", "idm_acceleration", "RecordedCommands", "load_recorded_commands",
           "DriverModel", "scale_weights", "parse_scales", "load_driver_population"]

DRIVER_KINDS = ("mpc", "idm", "recorded")

#: Fields of :class:`~hm_controller.core.params.Weights` that :func:`scale_weights` multiplies.
SCALE_KEYS = ("q_v", "q_g", "r", "gap_ref", "q_v_terminal", "q_g_terminal")



@dataclass(frozen=True)
class IDMParams:
    """Intelligent Driver Model parameters (Treiber, Hennecke, Helbing 2000).

    Parameters
    ----------
    v0 : float
        Desired speed [m/s], > 0.
    T : float
        Desired time headway [s], >= 0.
    a : float
        Maximum acceleration [m/s^2], > 0.
    b : float
        Comfortable deceleration [m/s^2], > 0.
    s0 : float
        Standstill gap [m], >= 0.
    delta : float
        Acceleration exponent [-], > 0.
    """

    v0: float = 120.0 / 3.6
    T: float = 1.5
    a: float = 1.0
    b: float = 2.0
    s0: float = 2.0
    delta: float = 4.0

    def __post_init__(self):
        object.__setattr__(self, "v0", check_positive("idm.v0", self.v0))
        object.__setattr__(self, "T", check_nonnegative("idm.T", self.T))
        object.__setattr__(self, "a", check_positive("idm.a", self.a))
        object.__setattr__(self, "b", check_positive("idm.b", self.b))
        object.__setattr__(self, "s0", check_nonnegative("idm.s0", self.s0))
        object.__setattr__(self, "delta", check_positive("idm.delta", self.delta))

    def equilibrium_gap(self, speed: float) -> float:
        """Gap [m] at which IDM's acceleration is zero at ``speed`` [m/s] behind an equal-speed leader."""
        v = check_range("speed", speed, 0.0, self.v0, hi_open=True)
        return (self.s0 + v * self.T) / math.sqrt(1.0 - (v / self.v0) ** self.delta)


def scale_weights(weights: Weights, scales: dict | None, what: str = "scale") -> Weights:
    """``weights`` with some fields multiplied: ``{"q_v": 0.3, "gap_ref": 1.2}`` [-].

    Keys are :data:`SCALE_KEYS`; a terminal weight that is ``None`` ("equal to the running
    weight") cannot be scaled on its own (scale the running weight). Multipliers must be finite
    and > 0; the scaled weights are validated by :class:`~hm_controller.core.params.Weights`.

    Parameters
    ----------
    weights : Weights
        The base (the preset's human weights).
    scales : dict or None
        ``{key: multiplier}``; ``None`` or empty returns ``weights`` itself.
    what : str
        Name in messages (``"driver_scale"``, ``"model_scale"``).
    """
    if not scales:
        return weights
    if not isinstance(scales, dict):
        raise ParameterError(f"{what} must be a mapping of {', '.join(SCALE_KEYS)} to multipliers, "
                             f"got {type(scales).__name__}")
    new = {}
    for key, mult in scales.items():
        if key not in SCALE_KEYS:
            raise ParameterError(f"{what}: unknown key {key!r}, expected one of {', '.join(SCALE_KEYS)}")
        if isinstance(mult, bool) or not isinstance(mult, (int, float, np.integer, np.floating)):
            raise ParameterError(f"{what}: multiplier of {key} must be a number, got {mult!r}")
        m = float(mult)
        if not (math.isfinite(m) and m > 0):
            raise ParameterError(f"{what}: multiplier of {key} must be finite and > 0, got {mult!r}")
        base = getattr(weights, key)
        if base is None:
            raise ParameterError(f"{what}: {key} is not set in the preset (it equals the running weight); "
                                 f"scale {key.removesuffix('_terminal')} instead")
        new[key] = base * m
    return replace(weights, **new)


def parse_scales(text: str, what: str = "--driver-scale") -> dict:
    """``"q_v=0.3,r=3"`` as ``{"q_v": 0.3, "r": 3.0}``; ``ParameterError`` naming what is wrong.

    Keys must be :data:`SCALE_KEYS`, each at most once; multipliers finite numbers > 0.
    """
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{what} must be KEY=MULTIPLIER[,KEY=MULTIPLIER...] with keys "
                             f"{', '.join(SCALE_KEYS)}, got {text!r}")
    out = {}
    for item in text.split(","):
        key, sep, val = item.partition("=")
        key, val = key.strip(), val.strip()
        if not sep or not key or not val:
            raise ParameterError(f"{what}: expected KEY=MULTIPLIER, got {item.strip()!r} in {text!r}")
        if key not in SCALE_KEYS:
            raise ParameterError(f"{what}: unknown key {key!r}, expected one of {', '.join(SCALE_KEYS)}")
        if key in out:
            raise ParameterError(f"{what}: key {key!r} given twice in {text!r}")
        try:
            m = float(val)
        except ValueError:
            raise ParameterError(f"{what}: multiplier of {key} must be a number, got {val!r}") from None
        if not (math.isfinite(m) and m > 0):
            raise ParameterError(f"{what}: multiplier of {key} must be finite and > 0, got {val!r}")
        out[key] = m
    return out


#: Modes of a row of a driver population file: its values multiply the preset's human weights
#: (``scale``, the default) or replace them (``absolute``).
POPULATION_MODES = ("scale", "absolute")


def _population_rows(path: Path) -> list:
    """Rows of a driver population file as ``[(row number, {key: value})]`` (values unparsed for CSV)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise ParameterError(f"driver file {str(path)!r} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"driver file {str(path)!r} is not UTF-8 text") from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ParameterError(f"driver file {str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
        if isinstance(data, dict) and set(data) == {"drivers"}:
            data = data["drivers"]
        if not isinstance(data, list) or not data:
            raise ParameterError(f"driver file {str(path)!r} must hold a non-empty list of objects (one per CAV) "
                                 f"or {{\"drivers\": [...]}}, got {type(data).__name__}")
        rows = []
        for i, row in enumerate(data, start=1):
            if not isinstance(row, dict):
                raise ParameterError(f"driver file {str(path)!r} row {i}: must be an object, got {row!r}")
            rows.append((i, dict(row)))
        return rows
    if path.suffix.lower() != ".csv":
        raise ParameterError(f"driver file {str(path)!r} must end in .json or .csv")
    lines = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    if len(lines) < 2:
        raise ParameterError(f"driver file {str(path)!r} must have a header and at least one row")
    header = [h.strip() for h in lines[0]]
    rows = []
    for i, cells in enumerate(lines[1:], start=1):
        if len(cells) != len(header):
            raise ParameterError(f"driver file {str(path)!r} row {i}: expected {len(header)} fields, got {len(cells)}")
        rows.append((i, {h: c.strip() for h, c in zip(header, cells) if c.strip() != ""}))
    return rows


def load_driver_population(path, base: Weights) -> tuple:
    """Per-CAV true drivers from a JSON or CSV file (docs/identification.md, section 6).

    One row (CSV) or object (JSON: a list, or ``{"drivers": [...]}``) per CAV, in platoon order
    (an optional ``cav`` key/column, 1-based, must then count 1, 2, ...). Keys are
    :data:`SCALE_KEYS` and ``mode``: ``scale`` (default) multiplies the preset's human weights
    ``base``, ``absolute`` replaces them (``q_v``, ``q_g``, ``r`` [-], ``gap_ref`` [m]); keys a row
    leaves out keep ``base``'s value. An unknown key, a value that is not a finite number (> 0 for
    a multiplier), an unknown mode or a row the weights refuse is a
    :class:`~hm_controller.validation.ParameterError` naming the file, the row and the key.

    Returns
    -------
    tuple of Weights
        One per CAV.
    """
    path = Path(path)
    if path.is_dir():
        raise ParameterError(f"driver file {str(path)!r} is a directory")
    out = []
    for i, row in _population_rows(path):
        where = f"driver file {str(path)!r} row {i}"
        cav = row.pop("cav", i)
        try:
            cav_ok = float(cav) == i
        except (TypeError, ValueError):
            cav_ok = False
        if isinstance(cav, bool) or not cav_ok:
            raise ParameterError(f"{where}: key 'cav' must be {i} (rows in platoon order), got {cav!r}")
        mode = row.pop("mode", "scale")
        if mode not in POPULATION_MODES:
            raise ParameterError(f"{where}: key 'mode' must be one of {', '.join(POPULATION_MODES)}, got {mode!r}")
        vals = {}
        for key, val in row.items():
            if key not in SCALE_KEYS:
                raise ParameterError(f"{where}: unknown key {key!r}, expected cav, mode or {', '.join(SCALE_KEYS)}")
            if isinstance(val, str):
                try:
                    val = float(val)
                except ValueError:
                    raise ParameterError(f"{where}: key {key!r} must be a number, got {val!r}") from None
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ParameterError(f"{where}: key {key!r} must be a finite number, got {val!r}")
            vals[key] = float(val)
        if mode == "scale":
            out.append(scale_weights(base, vals, where))
        else:
            try:
                out.append(replace(base, **vals))
            except ParameterError as err:
                raise ParameterError(f"{where}: {err}") from None
    return tuple(out)


def idm_acceleration(v, v_pred, gap, idm: IDMParams) -> np.ndarray:
    """IDM acceleration [m/s^2] (Treiber et al. 2000), vectorised.

    ``a = a_max (1 - (v / v0)^delta - (s* / s)^2)`` with
    ``s* = s0 + max(0, v T + v (v - v_pred) / (2 sqrt(a_max b)))``, evaluated in the order of
    SUMO's ``MSCFModel_IDM`` (``s*^2 / s^2``), so that SUMO's IDM with one iteration per step
    gives the same floating-point values (docs/sumo.md).

    Parameters
    ----------
    v, v_pred : array_like
        Own and predecessor speeds [m/s].
    gap : array_like
        Gap to the predecessor [m]; a gap <= 0 gives the strongest braking the formula allows
        (the gap is floored at 1 mm).
    idm : IDMParams
        Model parameters.
    """
    v = np.asarray(v, dtype=float)
    dv = v - np.asarray(v_pred, dtype=float)
    s = np.maximum(np.asarray(gap, dtype=float), 1e-3)
    s_star = idm.s0 + np.maximum(0.0, v * idm.T + v * dv / (2.0 * math.sqrt(idm.a * idm.b)))
    return idm.a * (1.0 - (np.maximum(v, 0.0) / idm.v0) ** idm.delta - (s_star * s_star) / (s * s))


@dataclass(frozen=True)
class RecordedCommands:
    """A table of recorded driver commands.

    Attributes
    ----------
    time : ndarray (m,)
        Strictly increasing times [s].
    u : ndarray (m, c)
        Commands [m/s^2]; ``c = 1`` (all CAVs) or one column per CAV.
    """

    time: np.ndarray
    u: np.ndarray

    def at(self, t: float, n_cav: int) -> np.ndarray:
        """Commands [m/s^2] of the ``n_cav`` CAVs at time ``t`` [s] (linear interpolation)."""
        cols = self.u.shape[1]
        if cols not in (1, n_cav):
            raise ParameterError(f"recorded commands must have 1 or n_cav = {n_cav} command columns, got {cols}")
        vals = np.array([np.interp(t, self.time, self.u[:, j]) for j in range(cols)])
        return np.broadcast_to(vals, (n_cav,)).copy() if cols == 1 else vals


#: Physical range of a table's time column [s].
TIME_RANGE = (0.0, 1e7)
#: Physical range of recorded driver commands [m/s^2] (3 g either way).
COMMAND_RANGE = (-30.0, 30.0)


def read_numeric_csv(path, required: tuple, what: str, ranges: dict | None = None):
    """Read a CSV with a header into ``{column: ndarray}``; ``ParameterError`` if malformed.

    A UTF-8 byte-order mark is accepted.

    Parameters
    ----------
    path : str or Path
        File to read.
    required : tuple of str
        Columns that must be present (the first is the time [s], strictly increasing, in
        :data:`TIME_RANGE`).
    what : str
        Name used in messages (e.g. ``"leader profile"``).
    ranges : dict, optional
        ``{column: (lo, hi)}``: physical ranges; a value outside is refused with its line.
    """
    path = Path(path)
    ranges = {required[0]: TIME_RANGE, **(ranges or {})}
    if path.is_dir():
        raise ParameterError(f"{what} {str(path)!r} is a directory, not a CSV file")
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ParameterError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"{what} {str(path)!r} is not a UTF-8 text CSV file") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 3:
        raise ParameterError(f"{what} {str(path)!r} must have a header and at least 2 data rows, "
                             f"got {max(len(rows) - 1, 0)} data rows")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in required if c not in header]
    if missing:
        raise ParameterError(f"{what} {str(path)!r} must have columns {list(required)}, got header {header}")
    data = {h: [] for h in header}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ParameterError(f"{what} {str(path)!r} line {lineno}: expected {len(header)} fields, got {len(row)}")
        for h, cell in zip(header, row):
            try:
                val = float(cell)
            except ValueError:
                raise ParameterError(f"{what} {str(path)!r} line {lineno}: column {h!r} must be a number, "
                                     f"got {cell.strip()!r}") from None
            if not math.isfinite(val):
                raise ParameterError(f"{what} {str(path)!r} line {lineno}: column {h!r} must be finite, got {val}")
            lo, hi = ranges.get(h, (-math.inf, math.inf))
            if not lo <= val <= hi:
                raise ParameterError(f"{what} {str(path)!r} line {lineno}: column {h!r} must lie in "
                                     f"[{lo:g}, {hi:g}], got {val:g}")
            data[h].append(val)
    out = {h: np.array(v) for h, v in data.items()}
    t = out[required[0]]
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ParameterError(f"{what} {str(path)!r}: column {required[0]!r} must be strictly increasing, "
                             f"got {t[i]} then {t[i + 1]} (lines {i + 2}-{i + 3})")
    return out


def load_recorded_commands(path) -> RecordedCommands:
    """Load recorded driver commands [m/s^2] from a CSV with columns ``time`` and ``u`` or ``u1..un``."""
    data = read_numeric_csv(path, ("time",), "recorded driver")
    for c, col in data.items():
        if c != "time" and np.any((col < COMMAND_RANGE[0]) | (col > COMMAND_RANGE[1])):
            i = int(np.flatnonzero((col < COMMAND_RANGE[0]) | (col > COMMAND_RANGE[1]))[0])
            raise ParameterError(f"recorded driver {str(path)!r} line {i + 2}: column {c!r} must lie in "
                                 f"[{COMMAND_RANGE[0]:g}, {COMMAND_RANGE[1]:g}] m/s^2, got {col[i]:g}")
    if "u" in data:
        cols = ["u"]
    else:
        cols = sorted((c for c in data if c.startswith("u") and c[1:].isdigit()), key=lambda c: int(c[1:]))
        if not cols or cols != [f"u{j}" for j in range(1, len(cols) + 1)]:
            raise ParameterError(f"recorded driver {str(path)!r} must have a column 'u' or columns u1..un, "
                                 f"got {sorted(data)}")
    return RecordedCommands(time=data["time"], u=np.column_stack([data[c] for c in cols]))


@dataclass(frozen=True)
class DriverModel:
    """The driver model of the CAVs.

    Parameters
    ----------
    kind : str
        ``"mpc"``, ``"idm"`` or ``"recorded"``.
    reaction_delay : float
        Reaction delay ``tau_r`` [s], >= 0.
    idm : IDMParams or None
        Parameters of the IDM driver (``kind == "idm"``).
    recorded : RecordedCommands or None
        The table (``kind == "recorded"``).
    weights : Weights or None
        The true MPC driver's own Theorem 1 weights and desired gap ``gap_ref`` [m]
        (``kind == "mpc"`` only); ``None`` (default): the controller's ``human`` weights, the
        machine's belief, and the driver commands the controller's own prediction
        (docs/conventions.md, section 8.1).
    population : tuple of Weights or None
        Per CAV, the true MPC driver's own weights (a mixed population,
        :func:`load_driver_population`); excludes ``weights``.
    """

    kind: str = "mpc"
    reaction_delay: float = 0.8
    idm: IDMParams | None = None
    recorded: RecordedCommands | None = None
    weights: Weights | None = None
    population: tuple | None = None

    def __post_init__(self):
        if self.kind not in DRIVER_KINDS:
            raise ParameterError(f"driver must be one of {', '.join(DRIVER_KINDS)}, got {self.kind!r}")
        rd = float(self.reaction_delay)
        if not math.isfinite(rd) or rd < 0:
            raise ParameterError(f"reaction_delay must lie in [0, inf), got {self.reaction_delay!r}")
        object.__setattr__(self, "reaction_delay", rd)
        if self.kind == "idm" and self.idm is None:
            object.__setattr__(self, "idm", IDMParams())
        if self.kind == "recorded" and self.recorded is None:
            raise ParameterError("driver 'recorded' needs a CSV of commands (--driver-csv)")
        if self.weights is not None:
            if self.kind != "mpc":
                raise ParameterError(f"driver weights apply to the mpc driver only, got driver {self.kind!r} "
                                     "(they would be ignored)")
            if not isinstance(self.weights, Weights):
                raise ParameterError(f"driver weights must be a Weights instance, got {type(self.weights).__name__}")

        if self.population is not None:
            if self.kind != "mpc" or self.weights is not None:
                raise ParameterError("a driver population applies to the mpc driver without driver weights "
                                     f"(got driver {self.kind!r}{' with weights' if self.weights is not None else ''})")
            pop = tuple(self.population)
            if not pop or not all(isinstance(w, Weights) for w in pop):
                raise ParameterError("driver population must be a non-empty sequence of Weights")
            object.__setattr__(self, "population", pop)

    def weights_of(self, i: int) -> Weights | None:
        """The true weights of CAV ``i`` (0-based): its population entry, else :attr:`weights`."""
        return self.weights if self.population is None else self.population[i]

    def steps(self, dt: float) -> int:
        """Reaction delay in steps, ``round(tau_r / dt)``."""
        return int(round(self.reaction_delay / dt))
