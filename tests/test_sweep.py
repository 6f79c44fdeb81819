"""``hmcacc sweep``: specs checked before any run, runs equal to ``hmcacc simulate``, Dask clusters
(local and external), kill and resume, and a table independent of the number of workers."""

import json
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pytest.importorskip("distributed")
import pyarrow.parquet as pq  # noqa: E402

from hm_controller.cli import main  # noqa: E402
from hm_controller.parallel import make_client  # noqa: E402
from hm_controller.studies.sweep import RESULTS, run_sweep  # noqa: E402
from hm_controller.studies.sweep_spec import load_spec, parse_spec, run_seed, sample_rng  # noqa: E402
from hm_controller.validation import ParameterError  # noqa: E402

#: A tiny sweep: 2 grid points x 2 draws of a 3-CAV Case 2 of 12 s.
TINY = """
[sweep]
seed = 7
samples = 2
chunk = 1
[fixed]
case = "case2"
duration = 12.0
n_cav = 3
n_upstream = 2
[grid]
alpha_h = [0.0, 0.6]
[random]
reaction_delay = {dist = "uniform", low = 0.5, high = 1.2}
"driver_scale.q_v" = {dist = "lognormal", median = 1.0, sigma = 0.405}
[[plot]]
measure = "theta_max"
x = "alpha_h"
[[plot]]
measure = "min_gap_cav"
x = "alpha_h"
y = "reaction_delay"
"""


def _spec(tmp_path, text=TINY, name="spec.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(table):
    return table.to_pylist()


def test_spec_expansion_and_seeds(tmp_path):
    spec = load_spec(_spec(tmp_path))
    assert len(spec.runs) == 4 and [r.index for r in spec.runs] == [0, 1, 2, 3]
    assert [r.params["alpha_h"] for r in spec.runs] == [0.0, 0.0, 0.6, 0.6]
    # numpy's documented parallel streams: run seeds from child 0 of SeedSequence(seed) spawned per
    # run index, draws from child 1 spawned per sample (each grid point sees the same population)
    run_ss, draw_ss = np.random.SeedSequence(7).spawn(2)
    for r, child in zip(spec.runs, run_ss.spawn(4)):
        assert r.seed == int(child.generate_state(1)[0]) == run_seed(7, r.index)
    samples = draw_ss.spawn(2)
    for r in spec.runs:
        rng = np.random.default_rng(samples[r.sample])
        q_v = float(np.exp(rng.normal(0.0, 0.405)))      # keys drawn in sorted order
        delay = float(rng.uniform(0.5, 1.2))
        assert r.sample == r.index % 2
        assert r.params["driver_scale.q_v"] == q_v and r.params["reaction_delay"] == delay
        assert sample_rng(7, r.sample).uniform() == np.random.default_rng(samples[r.sample]).uniform()
    assert spec.runs[0].params["reaction_delay"] == spec.runs[2].params["reaction_delay"]
    assert len({r.seed for r in spec.runs}) == 4
    # the hash follows the runs, not the figures
    again = load_spec(_spec(tmp_path, TINY.replace('measure = "theta_max"', 'measure = "min_gap_cav"'), "b.toml"))
    other = load_spec(_spec(tmp_path, TINY.replace("seed = 7", "seed = 8"), "c.toml"))
    assert again.spec_hash == spec.spec_hash != other.spec_hash


@pytest.mark.parametrize("edit, message", [
    (("alpha_h = [0.0, 0.6]", "alpha_hh = [0.0, 0.6]"), "unknown key 'alpha_hh'"),
    (("alpha_h = [0.0, 0.6]", "alpha_h = []"), "grid alpha_h: the grid is empty"),
    (("alpha_h = [0.0, 0.6]", "alpha_h = [0.0, 1.6]"), "alpha_h must lie in [0.0, 1.0], got 1.6"),
    (('dist = "uniform"', 'dist = "uniformish"'), "random reaction_delay: dist must be one of"),
    (("low = 0.5, high = 1.2", "low = 1.5, high = 1.2"), "random reaction_delay: low must be below high"),
    (("sigma = 0.405", "sigma = -1"), "random driver_scale.q_v: median and sigma must be > 0"),
    (("sigma = 0.405", "spread = 0.5"), "random driver_scale.q_v: dist 'lognormal' takes median, sigma"),
    (('"driver_scale.q_v"', '"driver_scale.q_x"'), "--driver-scale: unknown key 'q_x'"),
    (('"driver_scale.q_v"', '"driver_scale"'), "key 'driver_scale' takes one entry per weight"),
    (("n_cav = 3", "seed = 3"), "key 'seed' cannot be swept"),
    (("[fixed]", "[fixd]"), "unknown section 'fixd'"),
    (("samples = 2", "samples = 0"), "[sweep] samples must be >= 1"),
    (("n_cav = 3", "n_cav = true"), "key 'n_cav' takes a number or a string, got True"),
    (("n_cav = 3", 'n_cav = 3\ntraffic = "yes"'), "key 'traffic' is a flag: true or false"),
    (('x = "alpha_h"\n[[plot]]', 'x = "speed"\n[[plot]]'), "[[plot]] x must be a key of the spec"),
])
def test_bad_spec_exits_2_naming_the_key_before_any_run(tmp_path, capsys, edit, message):
    text = TINY.replace(*edit)
    assert text != TINY
    out = tmp_path / "out"
    assert main(["sweep", str(_spec(tmp_path, text)), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_runs_equal_single_simulate_runs(tmp_path):
    """Every row's measures are those of ``hmcacc simulate`` with the run's options (to 1e-12)."""
    spec = load_spec(_spec(tmp_path))
    outcome = run_sweep(spec, tmp_path / "out", client=None)
    table = pq.read_table(tmp_path / "out" / RESULTS)
    assert table.equals(outcome.table)
    rows = _rows(table)
    assert [r["run"] for r in rows] == [0, 1, 2, 3] and all(r["status"] == "ok" for r in rows)
    for run, row in zip(spec.runs, rows):
        js = tmp_path / f"m{run.index}.json"
        assert main(["simulate", *run.argv, "--csv", str(tmp_path / "t.csv"), "--json", str(js)]) == 0
        doc = json.loads(js.read_text())
        meas = doc["measures"]
        assert doc["scenario"]["seed"] == row["seed"] == run.seed
        assert doc["scenario"]["reaction_delay"] == row["param.reaction_delay"]
        for k, v in meas.items():
            got = row[k]
            if isinstance(v, dict):
                got = json.loads(got)
            if isinstance(v, list):
                assert len(got) == len(v)
                for a, b in zip(got, v):
                    assert (a is None and b is None) or abs(a - b) <= 1e-12 * max(1.0, abs(b)), k
            elif isinstance(v, float):
                assert abs(got - v) <= 1e-12 * max(1.0, abs(v)), k
            else:
                assert got == v, k
    assert sorted(p.name for p in (tmp_path / "out" / "figures").iterdir()) == [
        "min_gap_cav_over_alpha_h_reaction_delay.png", "theta_max_over_alpha_h.png"]


def test_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    import hm_controller.studies.simulate as simcli
    real = simcli.run_simulation

    def flaky(sim):
        if sim.scenario.alpha_init > 0.5:
            raise RuntimeError("solver exploded")
        return real(sim)
    monkeypatch.setattr(simcli, "run_simulation", flaky)
    out = run_sweep(load_spec(_spec(tmp_path)), tmp_path / "out", client=None)
    rows = _rows(out.table)
    assert [r["status"] for r in rows] == ["ok", "ok", "error", "error"] and out.n_errors == 2
    assert rows[2]["error"].startswith("RuntimeError: solver exploded")
    assert rows[2]["theta_max"] is None and rows[0]["theta_max"] is not None


def test_local_cluster_same_table_with_1_and_2_workers(tmp_path):
    spec = load_spec(_spec(tmp_path))
    tables = []
    for n in (1, 2):
        client = make_client(None, n)
        try:
            assert len(client.scheduler_info()["workers"]) == n
            tables.append(run_sweep(spec, tmp_path / f"w{n}", client=client, plots=False).table)
        finally:
            cluster = client.cluster
            client.close()
            cluster.close()
    assert tables[0].equals(tables[1])
    assert tables[0].equals(run_sweep(spec, tmp_path / "serial", client=None, plots=False).table)


def test_other_spec_never_mixes(tmp_path, capsys):
    out = tmp_path / "out"
    run_sweep(load_spec(_spec(tmp_path)), out, client=None, plots=False)
    other = _spec(tmp_path, TINY.replace("seed = 7", "seed = 9"), "other.toml")
    assert main(["sweep", str(other), "--out", str(out)]) == 2
    assert "holds the results of another spec" in capsys.readouterr().err
    with pytest.raises(ParameterError, match="another spec"):
        run_sweep(load_spec(other), out, client=None)


def test_alpha_star_kind_agrees_with_the_odd_map(tmp_path):
    from hm_controller.studies.presets import get_preset
    from hm_controller.verification.odd import odd_map
    text = """
[sweep]
kind = "alpha_star"
[grid]
reaction_delay = [0.4, 0.8]
"""
    table = run_sweep(load_spec(_spec(tmp_path, text)), tmp_path / "out", client=None).table
    ref = odd_map(get_preset("paper"), {"reaction_delay": (0.4, 0.8)})["reaction_delay"]["alpha_star"]
    assert table.column("alpha_star").to_pylist() == ref
    with pytest.raises(ParameterError, match="unknown key 'alpha_h' for kind alpha_star"):
        parse_spec({"sweep": {"kind": "alpha_star"}, "grid": {"alpha_h": [0.1]}})


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(command):
    """``dask scheduler`` / ``dask worker`` of this Python (whether or not its scripts are on PATH)."""
    return [sys.executable, "-m", f"distributed.cli.dask_{command}"]


@pytest.fixture
def external_scheduler(tmp_path):
    """A ``dask scheduler`` and one ``dask worker`` on localhost (killed after the test)."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([*_dask("scheduler"), "--host", "127.0.0.1", "--port", str(port),
                                       "--dashboard-address", ":0", "--no-show"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path,
                                      start_new_session=True))
        procs.append(subprocess.Popen([*_dask("worker"), addr, "--nthreads", "1", "--nworkers", "1",
                                       "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path,
                                      start_new_session=True))
        from distributed import Client
        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(addr, timeout="5s") as c:
                    if c.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("the dask scheduler/worker did not start")
            time.sleep(0.5)
        yield addr
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGKILL)        # each started in its own session: it and its children
            p.wait()


def test_external_scheduler(tmp_path, external_scheduler):
    spec_path = _spec(tmp_path)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "hm_controller.cli", "sweep", str(spec_path), "--out", str(out),
                        "--scheduler", external_scheduler, "--no-plots"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "dashboard:" in r.stderr
    table = pq.read_table(out / RESULTS)
    assert table.equals(run_sweep(load_spec(spec_path), tmp_path / "serial", client=None, plots=False).table)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_interrupt_then_resume_runs_each_run_once(tmp_path, sig):
    text = TINY.replace("samples = 2", "samples = 6").replace("duration = 12.0", "duration = 20.0")
    spec_path = _spec(tmp_path, text)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "hm_controller.cli", "sweep", str(spec_path), "--out", str(out),
           "--workers", "1", "--no-plots"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "parts").glob("part-*.parquet"))) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no part committed"
            time.sleep(0.05)
        if sig == signal.SIGINT:
            proc.send_signal(sig)                   # Ctrl-C of the sweep alone
            _, err = proc.communicate(timeout=60)
            assert proc.returncode == 130 and "run the same command again" in err.decode()
    finally:
        if proc.poll() is None or sig == signal.SIGKILL:
            os.killpg(proc.pid, signal.SIGKILL)     # the sweep and its worker processes
            proc.wait()
    parts = list((out / "parts").glob("part-*.parquet"))
    done = sum(pq.read_table(p).num_rows for p in parts)
    assert 2 <= done < 12 and not (out / RESULTS).exists()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{done} done before" in r.stderr
    table = pq.read_table(out / RESULTS)
    assert table.column("run").to_pylist() == list(range(12))
    runs = [x for p in (out / "parts").glob("part-*.parquet") for x in pq.read_table(p).column("run").to_pylist()]
    assert sorted(runs) == list(range(12))                   # each run committed exactly once
    assert table.equals(run_sweep(load_spec(spec_path), tmp_path / "serial", client=None, plots=False).table)
