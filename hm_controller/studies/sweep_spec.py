"""What a sweep runs: the spec file of ``hmcacc sweep``, checked whole and expanded into runs.

A spec is a TOML file::

    [sweep]
    kind = "simulate"      # or "alpha_star": the analytic critical authority (no simulation)
    seed = 1               # spec seed: run i draws from SeedSequence(seed, spawn_key=(i,))
    samples = 200          # Monte-Carlo samples per grid point (default 1)
    chunk = 20             # runs per committed part file (default 20)

    [fixed]                # options shared by every run
    case = "case2"
    duration = 60.0

    [grid]                 # the Cartesian product of these values
    alpha_h = [0.0, 0.3, 1.0]
    reaction_delay = {start = 0.5, stop = 1.2, num = 8}   # numpy.linspace

    [random]               # drawn per run
    "driver_scale.q_v" = {dist = "lognormal", median = 1.0, sigma = 0.405}

    [[plot]]               # figures of a measure over one parameter (lines) or two (heatmap)
    measure = "theta_max"
    x = "alpha_h"
    y = "reaction_delay"

Keys of ``kind = "simulate"`` are the options of ``hmcacc simulate``
(:func:`~hm_controller.studies.simulate.add_simulate_arguments`) with underscores (``alpha_h``,
``reaction_delay``, ``n_cav``, ...); an option that takes ``KEY=X`` pairs (``--driver-scale``,
``--model-scale``) is swept per pair as ``driver_scale.q_v``. Every run becomes the command line
of one ``hmcacc simulate`` (:attr:`Run.argv`, floats written with ``repr``, which round-trips
exactly) and is parsed and checked by that command's own parser before any run starts. ``seed``
is not a key: each run's ``--seed`` (the packet-loss generator) derives from the spec seed and the
run index, and its Monte-Carlo draws from the spec seed and its sample number (numpy's
``SeedSequence``, :func:`run_seeds`, :func:`sample_rng`): every grid point sees the same sample
(the same driver population; common random numbers), and nothing depends on the number of
workers or the order in which the runs finish. Run ``i`` is grid point ``i // samples``, sample
``i % samples``; the first ``m`` samples of a sweep are the samples of the same spec with
``samples = m``. A flag of ``hmcacc simulate`` (``traffic``) takes ``true`` or ``false``.

Other kinds are :class:`SweepKind` objects, registered by the package that provides them: through
the entry-point group ``hmcacc.sweep_kinds`` (the verification suite's ``alpha_star``, the analytic
critical authority, :data:`hm_controller.verification.odd.ALPHA_STAR_KIND`) or with
:func:`register_sweep_kind`. A kind names its keys; its runs are checked and run by its own
functions.

Distributions (:data:`DISTRIBUTIONS`): ``uniform`` (``low``, ``high``), ``loguniform`` (``low``,
``high`` > 0), ``normal`` (``mean``, ``std``), ``lognormal`` (``median`` > 0, ``sigma`` > 0: the
standard deviation of the logarithm; ``sigma = ln 1.5`` puts two thirds of the draws within
×/÷ 1.5), ``choice`` (``values``), ``randint`` (``low``, ``high``, both included).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from typing import Callable
from pathlib import Path

import numpy as np

from ..validation import ParameterError

__all__ = ["DISTRIBUTIONS", "ENTRY_POINT_GROUP", "SweepKind", "register_sweep_kind", "sweep_kind", "sweep_kinds",
           "Run", "SweepSpec", "load_spec", "parse_spec", "run_seed", "sample_rng"]

#: The entry-point group of the sweep kinds other packages provide (name = "module:attribute" of a
#: :class:`SweepKind`).
ENTRY_POINT_GROUP = "hmcacc.sweep_kinds"
#: Parameters of each distribution; the first group is required.
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "std"),
                 "lognormal": ("median", "sigma"), "choice": ("values",), "randint": ("low", "high")}
_SWEEP_KEYS = {"kind": str, "seed": int, "samples": int, "chunk": int, "batch": int}
_SECTIONS = ("sweep", "fixed", "grid", "random", "plot")
#: Options of ``hmcacc simulate`` that a sweep does not set: its output files and the seed.
_NOT_KEYS = ("csv", "json", "seed")


@dataclass(frozen=True)
class SweepKind:
    """A kind of sweep run besides ``simulate`` (one ``hmcacc simulate`` per run).

    Parameters
    ----------
    name : str
        The ``[sweep] kind`` that selects it.
    keys : tuple of str
        Its keys.
    grouped : tuple of str
        Keys swept per entry, as ``<key>.<name>`` (e.g. ``model_scale`` as ``model_scale.q_v``).
    check : callable ``(**params) -> object``
        Checks one run's parameters; raises :class:`~hm_controller.validation.ParameterError`
        naming a bad one. Called for every distinct parameter set before any run starts.
    run : callable ``(preset=None, **params) -> dict``
        One run: its measures (numbers, lists, mappings). ``preset`` (a
        :class:`~hm_controller.studies.presets.Preset`), if given, replaces the named preset.
    """

    name: str
    keys: tuple
    check: Callable[..., object]
    run: Callable[..., dict]
    grouped: tuple = ()

    def check_key(self, key: str) -> None:
        """Raise :class:`ParameterError` unless ``key`` is one of this kind's keys."""
        base, _, sub = key.partition(".")
        if key in self.keys or (base in self.grouped and sub):
            return
        expected = ", ".join((*self.keys, *(f"{g}.<name>" for g in self.grouped)))
        raise ParameterError(f"unknown key {key!r} for kind {self.name}; expected one of {expected}")


_KINDS: dict = {}


def register_sweep_kind(kind: SweepKind) -> None:
    """Make a :class:`SweepKind` available to specs (beside those of :data:`ENTRY_POINT_GROUP`)."""
    if not isinstance(kind, SweepKind) or kind.name == "simulate":
        raise ParameterError(f"a sweep kind must be a SweepKind not named 'simulate', got {kind!r}")
    _KINDS[kind.name] = kind


def _entry_points() -> dict:
    from importlib.metadata import entry_points
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def sweep_kinds() -> tuple:
    """The names of every available kind: ``simulate``, the registered ones and the entry points."""
    return ("simulate", *sorted(set(_KINDS) | set(_entry_points())))


def sweep_kind(name: str) -> SweepKind | None:
    """The :class:`SweepKind` of ``name`` (``None`` for ``simulate``); loads an entry point once."""
    if name == "simulate":
        return None
    if name not in _KINDS:
        ep = _entry_points().get(name)
        if ep is None:
            raise ParameterError(f"[sweep] kind must be one of {', '.join(sweep_kinds())}, got {name!r}")
        register_sweep_kind(ep.load())
    return _KINDS[name]


@dataclass(frozen=True)
class Run:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (0-based).
    seed : int
        The run's seed (``--seed`` of a simulation), from the spec seed and ``index``.
    sample : int
        Its Monte-Carlo sample (``index % samples``), which fixes its draws.
    params : dict
        Every key of the spec with this run's value (fixed, grid and drawn).
    argv : tuple of str
        The ``hmcacc simulate`` options of the run (``kind = "simulate"``; empty otherwise).
    """

    index: int
    seed: int
    sample: int
    params: dict
    argv: tuple = ()


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec (:func:`parse_spec`).

    Attributes
    ----------
    kind : str
        One of :func:`sweep_kinds`.
    seed : int
        Spec seed, >= 0.
    samples : int
        Monte-Carlo samples per grid point, >= 1.
    chunk : int
        Runs per committed part file, >= 1.
    batch : int
        Runs per Dask task, >= 1 (tasks of at least ~0.1 s keep the scheduler's overhead small).
    fixed, grid, random : dict
        The sections as given (grid values expanded to lists).
    plots : tuple of dict
        ``{"measure", "x", "y" (or None), "by" (or None)}`` per figure.
    runs : tuple of Run
        Every run, in index order.
    spec_hash : str
        SHA-256 of the canonical form of everything that decides the runs (not the plots).
    """

    kind: str
    seed: int
    samples: int
    chunk: int
    batch: int
    fixed: dict
    grid: dict
    random: dict
    plots: tuple
    runs: tuple = field(repr=False)
    spec_hash: str

    @property
    def keys(self) -> list:
        """Every parameter key (fixed, grid, random), sorted."""
        return sorted({*self.fixed, *self.grid, *self.random})

    @property
    def canonical(self) -> dict:
        """What :attr:`spec_hash` covers, JSON-ready."""
        return _canonical(self.kind, self.seed, self.samples, self.fixed, self.grid, self.random)


def _canonical(kind, seed, samples, fixed, grid, random) -> dict:
    return {"kind": kind, "seed": seed, "samples": samples, "fixed": fixed, "grid": grid, "random": random}


def load_spec(path) -> SweepSpec:
    """Read and check a TOML spec file (:func:`parse_spec`)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"spec {str(path)!r} cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"spec {str(path)!r} is not valid TOML: {exc}") from None
    return parse_spec(data)


def _scalar(key: str, v, where: str):
    if not isinstance(v, (int, float, str)):
        raise ParameterError(f"{where} {key}: values must be numbers, strings or booleans, got {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        raise ParameterError(f"{where} {key}: values must be finite, got {v!r}")
    return v


def _grid_values(key: str, v) -> list:
    if isinstance(v, list):
        vals = [_scalar(key, x, "grid") for x in v]
    elif isinstance(v, dict):
        extra = set(v) - {"start", "stop", "num", "step"}
        if extra or "start" not in v or "stop" not in v or ("num" in v) == ("step" in v):
            raise ParameterError(f"grid {key}: a range is {{start, stop, num}} or {{start, stop, step}}, got {v!r}")
        a, b = (_scalar(key, v[k], "grid") for k in ("start", "stop"))
        if isinstance(a, str) or isinstance(b, str):
            raise ParameterError(f"grid {key}: start and stop must be numbers, got {v!r}")
        if "num" in v:
            n = v["num"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ParameterError(f"grid {key}: num must be an integer >= 1, got {n!r}")
            vals = [float(x) for x in np.linspace(a, b, n)]
        else:
            s = v["step"]
            if isinstance(s, bool) or not isinstance(s, (int, float)) or not s > 0 or b < a:
                raise ParameterError(f"grid {key}: step must be > 0 with stop >= start, got {v!r}")
            n = int(math.floor((b - a) / s + 1e-9)) + 1
            vals = [float(a + i * s) for i in range(n)]
    else:
        vals = [_scalar(key, v, "grid")]
    if not vals:
        raise ParameterError(f"grid {key}: the grid is empty, expected at least one value")
    if len(set(map(repr, vals))) != len(vals):
        raise ParameterError(f"grid {key}: values must be distinct, got {vals!r}")
    return vals


def _number(key: str, name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ParameterError(f"random {key}: {name} must be a finite number, got {v!r}")
    return float(v)


def _distribution(key: str, v) -> dict:
    if not isinstance(v, dict) or "dist" not in v:
        raise ParameterError(f"random {key}: expected a table with dist = one of {', '.join(DISTRIBUTIONS)}, got {v!r}")
    dist = v["dist"]
    if dist not in DISTRIBUTIONS:
        raise ParameterError(f"random {key}: dist must be one of {', '.join(DISTRIBUTIONS)}, got {dist!r}")
    need = DISTRIBUTIONS[dist]
    got = set(v) - {"dist"}
    if got != set(need):
        raise ParameterError(f"random {key}: dist {dist!r} takes {', '.join(need)}, got {', '.join(sorted(got)) or 'none'}")
    if dist == "choice":
        vals = v["values"]
        if not isinstance(vals, list) or not vals:
            raise ParameterError(f"random {key}: values must be a non-empty list, got {vals!r}")
        return {"dist": dist, "values": [_scalar(key, x, "random") for x in vals]}
    p = {k: _number(key, k, v[k]) for k in need}
    if dist in ("uniform", "loguniform", "randint") and not p["low"] < p["high"] + (dist == "randint"):
        raise ParameterError(f"random {key}: low must be below high, got low={p['low']}, high={p['high']}")
    if dist == "loguniform" and not p["low"] > 0:
        raise ParameterError(f"random {key}: loguniform needs low > 0, got {p['low']}")
    if dist == "randint" and not (p["low"].is_integer() and p["high"].is_integer()):
        raise ParameterError(f"random {key}: randint bounds must be integers, got {p['low']}, {p['high']}")
    if dist == "normal" and not p["std"] > 0:
        raise ParameterError(f"random {key}: std must be > 0, got {p['std']}")
    if dist == "lognormal" and not (p["median"] > 0 and p["sigma"] > 0):
        raise ParameterError(f"random {key}: median and sigma must be > 0, got median={p['median']}, "
                             f"sigma={p['sigma']}")
    return {"dist": dist, **p}


def _draw(rng: np.random.Generator, d: dict):
    dist = d["dist"]
    if dist == "uniform":
        return float(rng.uniform(d["low"], d["high"]))
    if dist == "loguniform":
        return float(math.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]))))
    if dist == "normal":
        return float(rng.normal(d["mean"], d["std"]))
    if dist == "lognormal":
        return float(d["median"] * math.exp(rng.normal(0.0, d["sigma"])))
    if dist == "randint":
        return int(rng.integers(int(d["low"]), int(d["high"]), endpoint=True))
    return d["values"][int(rng.integers(len(d["values"])))]


def _simulate_options() -> tuple:
    """``({key: option string}, {keys taking KEY=X pairs}, {flags})`` of ``hmcacc simulate``."""
    from .simulate import simulate_parser
    options, pairs, flags = {}, set(), set()
    for act in simulate_parser()._actions:
        if not act.option_strings or act.dest in _NOT_KEYS:
            continue
        options[act.dest] = act.option_strings[0]
        if act.metavar and "KEY=X" in str(act.metavar):
            pairs.add(act.dest)
        if act.nargs == 0:
            flags.add(act.dest)
    return options, pairs, flags


def _check_key(kind: str, key: str, options: dict, pairs: set) -> None:
    base, _, sub = key.partition(".")
    other = sweep_kind(kind)
    if other is not None:
        other.check_key(key)
        return
    if key in _NOT_KEYS:
        raise ParameterError(f"key {key!r} cannot be swept: "
                             + ("each run's seed derives from [sweep] seed and the run index" if key == "seed"
                                else "a sweep writes no per-run files"))
    if sub and base in pairs:
        return
    if key in pairs:
        raise ParameterError(f"key {key!r} takes one entry per weight: use {key}.<name>, e.g. {key}.q_v")
    if key not in options:
        raise ParameterError(f"unknown key {key!r}; expected an option of hmcacc simulate with "
                             f"underscores: {', '.join(sorted(options))}")


def _argv(params: dict, seed: int, options: dict, flags: set) -> tuple:
    """The ``hmcacc simulate`` options of one run."""
    def text(v):
        return repr(float(v)) if isinstance(v, float) else str(v)
    argv, grouped = [], {}
    for key in sorted(params):
        base, _, sub = key.partition(".")
        v = params[key]
        if sub:
            grouped.setdefault(base, []).append(f"{sub}={text(v)}")
        elif key in flags:
            if not isinstance(v, bool):
                raise ParameterError(f"key {key!r} is a flag: true or false, got {v!r}")
            argv += [options[key]] if v else []
        elif isinstance(v, bool):
            raise ParameterError(f"key {key!r} takes a number or a string, got {v!r}")
        else:
            argv += [options[key], text(v)]
    for base, items in grouped.items():
        argv += [options[base], ",".join(items)]
    return tuple(argv + ["--seed", str(seed)])


def run_seed(seed: int, index: int) -> int:
    """The seed of run ``index`` (its ``--seed``): the first word of
    ``SeedSequence(seed, spawn_key=(0, index))``, i.e. of ``SeedSequence(seed).spawn(1)[0].spawn(n)[index]``."""
    return int(np.random.SeedSequence(seed, spawn_key=(0, index)).generate_state(1)[0])


def sample_rng(seed: int, sample: int) -> np.random.Generator:
    """The generator of the draws of Monte-Carlo sample ``sample``: ``default_rng`` of
    ``SeedSequence(seed, spawn_key=(1, sample))``, i.e. of ``SeedSequence(seed).spawn(2)[1].spawn(n)[sample]``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, sample)))


def _sweep_head(head: dict) -> tuple:
    """``(kind, seed, samples, chunk, batch)`` of the ``[sweep]`` table, checked."""
    for k, v in head.items():
        if k not in _SWEEP_KEYS:
            raise ParameterError(f"[sweep] unknown key {k!r}; expected {', '.join(_SWEEP_KEYS)}")
        if isinstance(v, bool) or not isinstance(v, _SWEEP_KEYS[k]):
            raise ParameterError(f"[sweep] {k} must be {'a string' if _SWEEP_KEYS[k] is str else 'an integer'}, got {v!r}")
    kind = head.get("kind", "simulate")
    sweep_kind(kind)                                    # refuses an unknown kind
    seed, samples = head.get("seed", 0), head.get("samples", 1)
    chunk, batch = head.get("chunk", 20), head.get("batch", 1)
    for k, v, lo in (("seed", seed, 0), ("samples", samples, 1), ("chunk", chunk, 1), ("batch", batch, 1)):
        if v < lo:
            raise ParameterError(f"[sweep] {k} must be >= {lo}, got {v}")
    return kind, seed, samples, chunk, batch


def _sections(data: dict) -> tuple:
    """The ``[fixed]``, ``[grid]`` and ``[random]`` tables checked, each key in one of them."""
    sections = {}
    for name in ("fixed", "grid", "random"):
        sec = data.get(name, {})
        if not isinstance(sec, dict):
            raise ParameterError(f"[{name}] must be a table, got {sec!r}")
        sections[name] = sec
    fixed = {k: _scalar(k, v, "fixed") for k, v in sections["fixed"].items()}
    grid = {k: _grid_values(k, v) for k, v in sections["grid"].items()}
    random = {k: _distribution(k, v) for k, v in sections["random"].items()}
    seen = {}
    for name, sec in (("fixed", fixed), ("grid", grid), ("random", random)):
        for k in sec:
            if k in seen:
                raise ParameterError(f"key {k!r} is given twice ([{seen[k]}] and [{name}])")
            seen[k] = name
    return fixed, grid, random, seen


def parse_spec(data: dict) -> SweepSpec:
    """Check a spec (the mapping of its TOML) and expand it into its runs.

    Every run of ``kind = "simulate"`` is parsed and checked as ``hmcacc simulate`` would
    (:func:`~hm_controller.studies.simulate.prepare_simulation`), so a bad value stops the sweep before
    its first run.

    Raises
    ------
    ParameterError
        Naming the key: unknown sections or keys, an empty grid, a bad distribution, a value
        that ``hmcacc simulate`` refuses.
    """
    if not isinstance(data, dict):
        raise ParameterError(f"spec must be a table, got {type(data).__name__}")
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"unknown section {unknown[0]!r}; expected {', '.join(_SECTIONS)}")
    kind, seed, samples, chunk, batch = _sweep_head(data.get("sweep", {}))
    fixed, grid, random, seen = _sections(data)
    options, pairs, flags = _simulate_options() if kind == "simulate" else ({}, set(), set())
    for k in seen:
        _check_key(kind, k, options, pairs)
    if samples > 1 and not random:
        raise ParameterError(f"[sweep] samples = {samples} needs a [random] section (else the runs repeat)")
    draws = []
    for j in range(samples):
        rng = sample_rng(seed, j)
        draws.append({k: _draw(rng, random[k]) for k in sorted(random)})
    runs = []
    gkeys = sorted(grid)
    for point in itertools.product(*(grid[k] for k in gkeys)):
        for j in range(samples):
            i = len(runs)
            params = dict(fixed)
            params.update(zip(gkeys, point))
            params.update(draws[j])
            s_i = run_seed(seed, i)
            argv = _argv(params, s_i, options, flags) if kind == "simulate" else ()
            runs.append(Run(i, s_i, j, params, argv))
    _check_runs(kind, runs)
    plots = tuple(_plot(p, seen) for p in _plot_list(data.get("plot", [])))
    canon = _canonical(kind, seed, samples, fixed, grid, random)
    h = hashlib.sha256(json.dumps(canon, sort_keys=True).encode()).hexdigest()
    return SweepSpec(kind, seed, samples, chunk, batch, fixed, grid, random, plots, tuple(runs), h)


def _check_runs(kind: str, runs: list) -> None:
    """Every run checked before any starts (each distinct parameter set once)."""
    seen = set()
    for r in runs:
        sig = tuple(sorted((k, repr(v)) for k, v in r.params.items()))
        if sig in seen:
            continue
        seen.add(sig)
        try:
            if kind == "simulate":
                from .simulate import prepare_simulation, simulate_parser
                prepare_simulation(simulate_parser().parse_args(list(r.argv)))
            else:
                sweep_kind(kind).check(**r.params)
        except ParameterError as exc:
            shown = ", ".join(f"{k}={v!r}" for k, v in sorted(r.params.items()))
            raise ParameterError(f"run {r.index} ({shown}): {exc}") from None


def _plot_list(v) -> list:
    if isinstance(v, dict):
        return [v]
    if not isinstance(v, list):
        raise ParameterError(f"[[plot]] must be tables, got {v!r}")
    return v


def _plot(p, keys: dict) -> dict:
    if not isinstance(p, dict):
        raise ParameterError(f"[[plot]] must be a table, got {p!r}")
    extra = set(p) - {"measure", "x", "y", "by"}
    if extra:
        raise ParameterError(f"[[plot]] unknown key {sorted(extra)[0]!r}; expected measure, x, y, by")
    if not isinstance(p.get("measure"), str):
        raise ParameterError(f"[[plot]] measure must be a measure name, got {p.get('measure')!r}")
    for k in ("x", "y", "by"):
        if k == "x" or p.get(k) is not None:
            if p.get(k) not in keys:
                raise ParameterError(f"[[plot]] {k} must be a key of the spec ({', '.join(sorted(keys))}), "
                                     f"got {p.get(k)!r}")
    if p.get("y") is not None and p.get("by") is not None:
        raise ParameterError("[[plot]] takes y (a heatmap) or by (one line per value), not both")
    return {"measure": p["measure"], "x": p["x"], "y": p.get("y"), "by": p.get("by")}
