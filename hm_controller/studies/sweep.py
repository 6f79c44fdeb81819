"""``hmcacc sweep``: the runs of a spec (:mod:`.sweep_spec`) on Dask, committed to Parquet in chunks.

Every run is one ``hmcacc simulate`` (:func:`~hm_controller.studies.simulate.prepare_simulation` and
:func:`~hm_controller.studies.simulate.run_simulation` on the run's command line) or one run of
another :class:`~hm_controller.studies.sweep_spec.SweepKind` (the verification suite's analytic
``alpha_star``, for example). The runs go to a Dask distributed
cluster: a :class:`distributed.LocalCluster` (one single-threaded worker process per core) or an
existing scheduler. A run that raises is a row with ``status = "error"`` and the error text; the
sweep goes on.

The output directory holds

* ``sweep.json``: the spec (its canonical form) and its hash;
* ``parts/part-*.parquet``: the committed chunks, each written whole
  (:func:`hm_controller.files.commit_files`), each run in at most one of them;
* ``results.parquet``: every run once, sorted by run index, written when the last run is in;
* ``figures/*.png``: the spec's ``[[plot]]`` figures (:mod:`.sweep_plots`).

Run again after an interrupt (SIGINT, SIGKILL, a lost machine), the same command runs only the
runs that no part holds. A directory that holds results of another spec (another hash) is refused.

Columns of the table: ``run`` (index), ``seed``, ``sample`` (Monte-Carlo sample), ``status`` (``ok`` or ``error``), ``error``
(text or null), ``param.<key>`` per key of the spec, then every measure under its own name (lists
as list columns, a collision as its JSON text). The table does not depend on the number of workers
or on the order in which runs finish.
"""

from __future__ import annotations

import io
import json
import logging
import time
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..files import commit_files
from ..validation import ParameterError
from .sweep_spec import Run, SweepSpec, sweep_kind

__all__ = ["RESULTS", "SweepOutcome", "execute_run", "execute_batch", "open_sweep", "pending_runs", "read_parts",
           "run_sweep", "run_local", "rows_table"]

log = logging.getLogger(__name__)

#: File name of the consolidated table.
RESULTS = "results.parquet"
_META = "sweep.json"
_PARTS = "parts"
#: Seconds after which collected rows are committed even if a chunk is not full.
FLUSH_SECONDS = 30.0


def _pa():
    import pyarrow
    import pyarrow.parquet
    return pyarrow, pyarrow.parquet


def _row_values(measures: dict) -> dict:
    """Measures as Parquet cells: numbers and lists as they are, a mapping as its JSON text."""
    out = {}
    for k, v in measures.items():
        if isinstance(v, dict):
            v = json.dumps(v, sort_keys=True)
        out[k] = v
    return out


def execute_run(kind: str, run: Run, preset=None) -> dict:
    """One run of a sweep, as a row: ``run``, ``seed``, ``sample``, ``status``, ``error`` and the
    measures.

    ``preset`` (a :class:`~hm_controller.studies.presets.Preset`) replaces the named preset of the
    run (``hmcacc reproduce`` with a modified preset). A run that raises gives ``status = "error"``
    and the exception's text (with its traceback's last line); nothing is raised.
    """
    row = {"run": run.index, "seed": run.seed, "sample": run.sample, "status": "ok", "error": None}
    row.update({f"param.{k}": v for k, v in sorted(run.params.items())})
    try:
        if kind == "simulate":
            from .simulate import prepare_simulation, run_simulation, simulate_parser
            sim = prepare_simulation(simulate_parser().parse_args(list(run.argv)), preset=preset)
            _, meas = run_simulation(sim)
        else:
            params = dict(run.params)
            if preset is not None:
                params["preset"] = preset
            meas = sweep_kind(kind).run(**params)
        row.update(_row_values(meas))
    except Exception as exc:  # noqa: BLE001 - recorded in the table, the sweep goes on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" ({tb[-1].filename}:{tb[-1].lineno})" if tb else ""
        row.update(status="error", error=f"{type(exc).__name__}: {exc}{where}")
        log.warning("run %d failed: %s", run.index, row["error"])
    return row


def execute_batch(kind: str, runs: list, preset=None) -> list:
    """:func:`execute_run` of each run (one Dask task); BLAS single-threaded like the CLI."""
    from ..perf import blas_single_thread
    with blas_single_thread():
        return [execute_run(kind, r, preset) for r in runs]


def rows_table(rows: list, spec_hash: str):
    """A :class:`pyarrow.Table` of rows (columns in a fixed order, the spec hash in its metadata)."""
    pa, _ = _pa()
    cols = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    head = ["run", "seed", "sample", "status", "error"]
    params = sorted(c for c in cols if c.startswith("param."))
    rest = [c for c in cols if c not in head and c not in params]
    order = head + params + rest
    arrays = {}
    for c in order:
        vals = [r.get(c) for r in rows]
        if c == "error" or c == "status":
            arrays[c] = pa.array(vals, type=pa.string())
        else:
            arrays[c] = pa.array(vals)
    table = pa.table(arrays)
    return table.replace_schema_metadata({"hmcacc.spec_hash": spec_hash})


def _table_bytes(table) -> bytes:
    _, pq = _pa()
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


def _check_dir(out: Path, spec: SweepSpec) -> None:
    """Refuse a directory with results of another spec; write ``sweep.json`` for a new one."""
    meta = out / _META
    if meta.exists():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--out {str(out)!r}: {_META} cannot be read ({exc}); use another directory") from None
        if old.get("spec_hash") != spec.spec_hash:
            raise ParameterError(f"--out {str(out)!r} holds the results of another spec (hash "
                                 f"{str(old.get('spec_hash'))[:12]}, this spec {spec.spec_hash[:12]}); "
                                 "use another directory")
        return
    if (out / _PARTS).exists() and any((out / _PARTS).glob("*.parquet")):
        raise ParameterError(f"--out {str(out)!r} holds part files without {_META}; use another directory")
    commit_files({meta: json.dumps({"spec_hash": spec.spec_hash, "n_runs": len(spec.runs),
                                    "spec": spec.canonical}, indent=2, sort_keys=True) + "\n"})


def read_parts(out: Path, spec_hash: str) -> list:
    """The committed part tables of ``out`` (each checked against ``spec_hash``)."""
    _, pq = _pa()
    tables = []
    for f in sorted((Path(out) / _PARTS).glob("part-*.parquet")):
        t = pq.read_table(f)
        h = (t.schema.metadata or {}).get(b"hmcacc.spec_hash", b"").decode()
        if h != spec_hash:
            raise ParameterError(f"part {str(f)!r} belongs to another spec (hash {h[:12]}); use another directory")
        tables.append(t)
    return tables


def open_sweep(spec: SweepSpec, out) -> tuple:
    """Check ``out`` for ``spec`` (:func:`run_sweep` does it first; the CLI before it starts a
    cluster) and read what is committed there.

    Returns
    -------
    (list of pyarrow.Table, list of Run)
        The committed parts and the runs that they do not hold.

    Raises
    ------
    ParameterError
        If ``out`` holds results of another spec.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_dir(out, spec)
    tables = read_parts(out, spec.spec_hash)
    return tables, pending_runs(spec, tables)


def pending_runs(spec: SweepSpec, tables: list) -> list:
    """The runs of ``spec`` that no committed part holds."""
    done = set()
    for t in tables:
        done.update(t.column("run").to_pylist())
    return [r for r in spec.runs if r.index not in done]


def _consolidate(out: Path, spec: SweepSpec, tables: list):
    """Every run once, sorted by index, as one table (``results.parquet`` content)."""
    pa, _ = _pa()
    t = pa.concat_tables(tables, promote_options="permissive") if len(tables) > 1 else tables[0]
    runs = np.asarray(t.column("run").to_pylist())
    _, first = np.unique(runs, return_index=True)          # each run once (first committed copy)
    t = t.take(pa.array(first))
    t = t.take(pa.array(np.argsort(np.asarray(t.column("run").to_pylist()), kind="stable")))
    if t.num_rows != len(spec.runs):
        raise RuntimeError(f"sweep table has {t.num_rows} runs, expected {len(spec.runs)}")
    return t.replace_schema_metadata({"hmcacc.spec_hash": spec.spec_hash})


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    table : pyarrow.Table or None
        The consolidated table (``None`` if interrupted before the last run).
    n_runs, n_done_before, n_errors : int
        Runs of the spec, runs already committed when the sweep started, rows with an error.
    seconds : float
        Wall time of this invocation [s].
    figures : list of Path
        Figure files written.
    """

    table: object
    n_runs: int
    n_done_before: int
    n_errors: int
    seconds: float
    figures: list


def run_local(spec: SweepSpec, runs: list, callback: Callable[[list], None]) -> None:
    """Run ``runs`` in this process, one batch after the other (no cluster; ``callback`` gets each
    batch's rows)."""
    for i in range(0, len(runs), spec.batch):
        callback(execute_batch(spec.kind, runs[i:i + spec.batch]))


def _run_on_client(client, spec: SweepSpec, runs: list, callback: Callable[[list], None]) -> None:
    from distributed import as_completed
    batches = [runs[i:i + spec.batch] for i in range(0, len(runs), spec.batch)]
    futures = [client.submit(execute_batch, spec.kind, b, pure=False) for b in batches]
    try:
        for fut in as_completed(futures):
            callback(fut.result())
            fut.release()
    finally:
        for f in futures:
            f.cancel()


def run_sweep(spec: SweepSpec, out, *, client=None, progress: Callable[[str], None] | None = None,
              plots: bool = True) -> SweepOutcome:
    """Run the pending runs of ``spec`` into ``out`` and consolidate the table.

    Parameters
    ----------
    spec : SweepSpec
        The checked spec.
    out : path
        Output directory (created; may hold an interrupted sweep of the same spec).
    client : distributed.Client, optional
        Where the runs go; ``None`` runs them in this process (:func:`run_local`).
    progress : callable(str), optional
        Called once per finished run.
    plots : bool
        Draw the spec's figures.

    Raises
    ------
    ParameterError
        If ``out`` holds results of another spec.
    KeyboardInterrupt
        After committing the rows collected so far.
    """
    t0 = time.perf_counter()
    out = Path(out)
    tables, todo = open_sweep(spec, out)
    n_before = len(spec.runs) - len(todo)
    if n_before:
        log.info("%d of %d runs already committed in %s", n_before, len(spec.runs), out)
    buffer: list = []
    last = [time.monotonic()]

    def flush():
        if buffer:
            t = rows_table(sorted(buffer, key=lambda r: r["run"]), spec.spec_hash)
            name = out / _PARTS / f"part-{buffer[0]['run']:08d}-{uuid.uuid4().hex[:8]}.parquet"
            commit_files({name: _table_bytes(t)})
            tables.append(t)
            buffer.clear()
        last[0] = time.monotonic()

    def collect(rows):
        for r in rows:
            buffer.append(r)
            if progress is not None:
                progress(f"run {r['run']} {r['status']}")
        if len(buffer) >= spec.chunk or time.monotonic() - last[0] > FLUSH_SECONDS:
            flush()

    try:
        if todo:
            if client is None:
                run_local(spec, todo, collect)
            else:
                _run_on_client(client, spec, todo, collect)
    finally:
        flush()                                        # also on an interrupt: nothing collected is lost
    table = _consolidate(out, spec, tables)
    commit_files({out / RESULTS: _table_bytes(table)})
    status = table.column("status").to_pylist()
    figures = []
    if plots and spec.plots:
        from .sweep_plots import render_plots
        files = {out / "figures" / name: png for name, png in render_plots(table, spec.plots).items()}
        commit_files(files)
        figures = sorted(files)
    return SweepOutcome(table, len(spec.runs), n_before, sum(s != "ok" for s in status),
                        time.perf_counter() - t0, figures)
