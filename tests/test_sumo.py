"""The sumo engine and the sumo-toc baseline (docs/sumo.md); skipped without the [sumo] extra,
except the checks of what happens without SUMO."""

import json
import subprocess
import sys

import numpy as np
import pytest

from hm_controller.cli import main
from hm_controller.studies.presets import get_preset
from hm_controller.studies.scenarios import case1, case2, case3, run_scenario
from hm_controller.validation import ParameterError

P = get_preset()


@pytest.fixture
def sumo():
    return pytest.importorskip("libsumo")


def _sim(tmp_path, *extra):
    return main(["simulate", "--csv", str(tmp_path / "t.csv"), "--json", str(tmp_path / "m.json"), *extra])


# -- parity: the Python engine with SUMO's position update and IDM upstream ------------------------
@pytest.mark.parametrize("pu", ["semi-implicit", "ballistic"])
@pytest.mark.parametrize("make", [lambda: case1(P, "direct"), lambda: case2(P, 0.3), lambda: case3(P, 0.3)],
                         ids=["case1", "case2", "case3"])
def test_python_and_sumo_engines_agree(sumo, make, pu):
    sc = make()
    a = run_scenario(P, sc, position_update=pu)
    b = run_scenario(P, sc, position_update=pu, engine="sumo")
    assert a.x.shape == b.x.shape and a.collision is None and b.collision is None
    assert np.max(np.abs(a.x - b.x)) < 1e-9
    assert np.max(np.abs(a.v - b.v)) < 1e-9
    cav = a.cav
    assert np.max(np.abs(a.a[:, cav] - b.a[:, cav])) < 1e-9
    assert np.max(np.abs(a.u[:, cav] - b.u[:, cav])) < 1e-9
    assert b.meta["engine"] == "sumo" and b.meta["position_update"] == pu
    assert b.meta["sumo_cav_speed_error_max"] == 0.0          # SUMO realises the commanded speeds


def test_a_collision_ends_both_engines_at_the_same_step(sumo):
    # hmcacc's direct takeover at the leader's hard brake: CAV 1 hits the leader
    from hm_controller.studies.sumo_toc import strategy_scenario
    sc = strategy_scenario(P, "case3", "direct")
    a = run_scenario(P, sc, n_upstream=0, position_update="semi-implicit")
    b = run_scenario(P, sc, n_upstream=0, engine="sumo")
    assert a.collision is not None and b.collision is not None
    assert (a.collision.step, a.collision.follower) == (b.collision.step, b.collision.follower)
    assert abs(a.collision.gap - b.collision.gap) < 1e-9 and np.max(np.abs(a.x - b.x)) < 1e-9


def test_the_parity_needs_the_same_update(sumo):
    # with the paper's update the Python engine differs from SUMO by dt v per step: visibly
    sc = case1(P, "direct")
    a = run_scenario(P, sc, n_upstream=2)
    b = run_scenario(P, sc, n_upstream=2, engine="sumo")
    assert np.max(np.abs(a.x - b.x)) > 1e-3
    with pytest.raises(ParameterError, match="position_update must be 'semi-implicit' or 'ballistic'"):
        run_scenario(P, sc, engine="sumo", position_update="euler")


def test_krauss_upstream_runs_and_traci_gives_libsumo_trajectories(sumo):
    pytest.importorskip("traci")
    sc = case3(P, 0.3)
    kw = dict(n_upstream=3, position_update="semi-implicit", engine="sumo")
    lib = run_scenario(P, sc, engine_options={"upstream_model": "krauss"}, **kw)
    tra = run_scenario(P, sc, engine_options={"upstream_model": "krauss", "traci": True}, **kw)
    assert lib.collision is None and lib.meta["sumo_upstream_model"] == "krauss"
    assert tra.meta["sumo_control"] == "traci"
    assert np.max(np.abs(lib.x - tra.x)) < 1e-9
    idm = run_scenario(P, sc, **kw)
    assert np.max(np.abs(idm.x[:, 6:] - lib.x[:, 6:])) > 1e-3       # another model upstream


# -- a user's network ---------------------------------------------------------------------------------
def _highway(tmp_path, ramp_lanes=1):
    """A main road merging with an on-ramp into a two-lane road (plain XML through netconvert)."""
    from hm_controller.sim.engines.sumo_network import sumo_binary
    (tmp_path / "n.nod.xml").write_text('<nodes><node id="A" x="0" y="0"/><node id="B" x="800" y="0"/>'
                                        '<node id="R" x="700" y="-30"/><node id="C" x="3000" y="0"/>'
                                        '<node id="D" x="800" y="500"/></nodes>')
    (tmp_path / "n.edg.xml").write_text(
        '<edges><edge id="main" from="A" to="B" numLanes="1" speed="40"/>'
        f'<edge id="ramp" from="R" to="B" numLanes="{ramp_lanes}" speed="40"/>'
        '<edge id="merged" from="B" to="C" numLanes="2" speed="40"/>'
        '<edge id="side" from="D" to="C" numLanes="1" speed="40"/></edges>')
    net = tmp_path / "hw.net.xml"
    subprocess.run([sumo_binary("netconvert"), "--node-files", str(tmp_path / "n.nod.xml"), "--edge-files",
                    str(tmp_path / "n.edg.xml"), "-o", str(net), "--no-turnarounds", "true",
                    "--no-warnings", "true"], check=True, capture_output=True)
    return net


def test_platoon_on_a_highway_with_an_on_ramp(sumo, tmp_path):
    # no other traffic: the merge section changes nothing, the run equals the generated straight road
    net = _highway(tmp_path)
    route = tmp_path / "platoon.rou.xml"
    route.write_text('<routes><route id="p" edges="main merged"/></routes>')
    sc = case1(P, "direct")
    a = run_scenario(P, sc, engine="sumo", position_update="semi-implicit")
    b = run_scenario(P, sc, engine="sumo", position_update="semi-implicit",
                     engine_options={"net": str(net), "route": str(route)})
    assert b.meta["sumo_route"] == ["main", "merged"]
    assert np.max(np.abs(a.x - b.x)) < 1e-9 and np.max(np.abs(a.v - b.v)) < 1e-9
    assert _sim(tmp_path, "--case", "case1", "--engine", "sumo", "--sumo-net", str(net),
                "--sumo-route", "main,merged", "--duration", "5") == 0
    assert json.loads((tmp_path / "m.json").read_text())["scenario"]["sumo_network"] == str(net)


@pytest.mark.parametrize("extra, message", [
    (["--sumo-route", "main,nowhere"], "edge 'nowhere' is not in the network"),
    (["--sumo-route", "main,side"], "does not lead to edge 'side'"),
    (["--sumo-route", "main,merged", "--sumo-lane", "1"], "has 1 lane(s), not the platoon's lane 1"),
    (["--sumo-route", "ramp,merged", "--duration", "5"], "does not fit on the first edge 'ramp'"),
    (["--sumo-route", "main,merged", "--duration", "400"], "give a longer route"),
])
def test_bad_routes_exit_2_naming_them(sumo, tmp_path, capsys, extra, message):
    net = _highway(tmp_path)
    assert _sim(tmp_path, "--case", "case1", "--engine", "sumo", "--sumo-net", str(net), *extra) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()


def test_bad_network_exits_2_naming_it(sumo, tmp_path, capsys):
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id=")
    assert _sim(tmp_path, "--engine", "sumo", "--sumo-net", str(bad), "--sumo-route", "a") == 2
    assert "bad.net.xml" in capsys.readouterr().err
    assert _sim(tmp_path, "--engine", "sumo", "--sumo-net", str(tmp_path / "none.net.xml"), "--sumo-route", "a") == 2
    assert "does not exist" in capsys.readouterr().err
    assert _sim(tmp_path, "--engine", "sumo", "--sumo-route", "a") == 2
    assert "go together" in capsys.readouterr().err
    assert _sim(tmp_path, "--engine", "sumo", "--sumo-lane", "1") == 2
    assert "--sumo-lane applies to a user's network" in capsys.readouterr().err


def test_sumo_options_need_the_sumo_engine(tmp_path, capsys):
    assert _sim(tmp_path, "--sumo-upstream", "krauss") == 2
    assert "--sumo-upstream apply to --engine sumo only" in capsys.readouterr().err
    assert _sim(tmp_path, "--engine", "sumo", "--fmi", "3") == 2
    assert "apply to --engine fmu only" in capsys.readouterr().err


def test_gui_without_a_display_exits_2(sumo, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert _sim(tmp_path, "--engine", "sumo", "--sumo-gui", "--duration", "2") == 2
    assert "--sumo-gui needs a display" in capsys.readouterr().err


def test_missing_sumo_exits_2_naming_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "libsumo", None)         # import libsumo now raises ImportError
    assert _sim(tmp_path, "--case", "case1", "--engine", "sumo", "--duration", "2") == 2
    err = capsys.readouterr().err
    assert "SUMO is not installed" in err and "hmcacc[sumo]" in err
    assert main(["baseline", "sumo-toc", "--out", str(tmp_path / "b")]) == 2
    assert "SUMO is not installed" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()


# -- the sumo-toc baseline ----------------------------------------------------------------------------
def test_toc_with_a_late_driver_runs_the_minimum_risk_manoeuvre(sumo):
    # response time beyond the lead time: every CAV brakes at mrmDecel and at no more
    from hm_controller.studies.sumo_toc import TocParams, run_toc
    res = run_toc(P, "case1", TocParams(response_time=5.0, lead_time=3.0, mrm_decel=1.5))
    assert res.collision is None
    assert np.allclose(res.a[:, res.cav].min(axis=0), -1.5, atol=1e-6)
    early = run_toc(P, "case1", TocParams(response_time=0.8, lead_time=10.0))
    assert np.all(early.a[:, early.cav].min(axis=0) > -8.0)
    assert early.meta["toc_states_at_end"] == ["MANUAL"] * P.n_cav


def test_baseline_command_writes_the_side_by_side_table(sumo, tmp_path, capsys):
    out = tmp_path / "bl"
    assert main(["baseline", "sumo-toc", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["sumo_toc.csv", "sumo_toc.json", "sumo_toc.md"]
    data = json.loads((out / "sumo_toc.json").read_text())
    for case in ("case1", "case3"):
        rows = data["cases"][case]
        assert list(rows) == ["sumo-toc", "hmcacc direct", "hmcacc constant", "hmcacc linear"]
        for r in rows.values():
            assert len(r["min_accel"]) == P.n_cav and r["hard_braking_total"] == sum(r["hard_braking_events"])
    # hmcacc's rows are the sumo engine's runs of its strategies
    from hm_controller.studies.sumo_toc import strategy_scenario
    res = run_scenario(P, strategy_scenario(P, "case1", "linear"), engine="sumo", position_update="semi-implicit")
    assert data["cases"]["case1"]["hmcacc linear"]["min_accel"] == pytest.approx(res.a[:, res.cav].min(axis=0))
    md = (out / "sumo_toc.md").read_text()
    assert "| sumo-toc |" in md and "### Case 3" in md
    assert len((out / "sumo_toc.csv").read_text().splitlines()) == 1 + 2 * 4 * P.n_cav
    assert main(["baseline", "sumo-toc", "--out", str(tmp_path / "b2"), "--awareness", "0"]) == 2
    assert "toc.initial_awareness must lie in (0.0, 1.0]" in capsys.readouterr().err


# -- libsumo and pyarrow in one process -------------------------------------------------------
def test_pyarrow_is_the_arrow_that_libsumo_bundles(sumo):
    """libsumo ships its own libarrow; a pyarrow of another major version in the same process
    (sweep results next to a sumo run) mixes two Arrow runtimes."""
    import pathlib
    import re
    pa = pytest.importorskip("pyarrow")
    libs = pathlib.Path(sumo.__file__).resolve().parent.parent / "libsumo.libs"
    bundled = [int(m.group(1)) for p in libs.glob("libarrow*.so*")
               if (m := re.search(r"\.so\.(\d+)", p.name))]
    if not bundled:
        pytest.skip("this libsumo build bundles no libarrow")
    major = int(pa.__version__.split(".")[0])
    assert {b // 100 for b in bundled} == {major}, (pa.__version__, bundled)


def test_sumo_run_and_parquet_in_one_process_exit_cleanly(sumo, tmp_path):
    """A sumo-engine run and a Parquet table written and read in one interpreter, which then
    exits: return code 0 and no heap-corruption message from the C runtime."""
    pytest.importorskip("pyarrow")
    out = tmp_path / "v.parquet"
    code = ("import sys\n"
            "import pyarrow as pa, pyarrow.parquet as pq\n"
            "from hm_controller.studies.presets import get_preset\n"
            "from hm_controller.studies.scenarios import case2, run_scenario\n"
            "P = get_preset()\n"
            "r = run_scenario(P, case2(P, 0.3), engine='sumo')\n"
            "pq.write_table(pa.table({'v': r.v[:, 0]}), sys.argv[1])\n"
            "assert pq.read_table(sys.argv[1]).num_rows == r.v.shape[0]\n")
    res = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    for bad in ("corrupted", "double free", "free(): invalid", "Segmentation"):
        assert bad not in res.stderr
    import pyarrow.parquet as pq
    ref = run_scenario(P, case2(P, 0.3), engine="sumo")
    np.testing.assert_array_equal(pq.read_table(out).column("v").to_numpy(), ref.v[:, 0])
