"""``hmcacc verify``: the CI subset on the paper preset, as a subprocess."""

import json
import subprocess
import sys

import pytest

from hm_controller.cli import main
from hm_controller.verification.report import verify_markdown


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify")
    proc = subprocess.run([sys.executable, "-m", "hm_controller.cli", "verify", "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    return proc, out


def test_verify_quick_passes_on_paper_preset(quick_run):
    proc, out = quick_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads((out / "verify.json").read_text())
    assert res["n_failed"] == 0
    for key in ("alpha_star_analytic", "alpha_star_band", "certificate", "checks", "crosscheck", "far_theta",
                "alpha_star_simulated", "odd"):
        assert key in res
    assert 0.0 < res["alpha_star_analytic"] < 1.0
    for png in ("bode.png", "amplification.png", "odd.png"):
        assert (out / png).stat().st_size > 10_000
    assert "alpha\\* at the Case 2 frequency" in (out / "VERIFY.md").read_text()


def test_verify_md_indexes_every_claim_of_the_run(quick_run):
    """VERIFY.md lists each claim of its run with the function that establishes it and its tests,
    and every check of verify.json is a claim of the index (verification/claims.py)."""
    from hm_controller.verification.claims import CLAIMS, claims_markdown
    _, out = quick_run
    res = json.loads((out / "verify.json").read_text())
    md = (out / "VERIFY.md").read_text()
    assert "## Claims, the functions that establish them and their tests" in md
    assert "\n".join(claims_markdown(res)) in md
    assert set(res["checks"]) == {c.key for c in CLAIMS if c.kind == "check"}
    assert "`alpha_star_theta0_proof`" not in md.split("## Claims")[1]          # not run with --quick


def test_exit_code_counts_failed_checks(quick_run, tmp_path, monkeypatch):
    """Failed checks show in the exit code (the result of the real run, with three checks failed)."""
    _, out = quick_run
    res = json.loads((out / "verify.json").read_text())
    for k in ("far_theta", "crosscheck", "hinf_consistent"):
        res["checks"][k]["passed"] = False
    res["n_failed"] = 3
    import hm_controller.verification.report as rep
    monkeypatch.setattr(rep, "run_verify", lambda *a, **k: res)
    assert main(["verify", "--quick", "--no-plots", "--out", str(tmp_path)]) == 3
    assert "**NO**" in verify_markdown(res)


def test_bad_preset_exits_2(tmp_path):
    assert main(["verify", "--quick", "--preset", "nope", "--out", str(tmp_path)]) == 2


def test_unreadable_summary_exits_2_before_running(tmp_path):
    bad = tmp_path / "summary.json"
    bad.write_text("{\"claims\": {}}")
    assert main(["verify", "--quick", "--summary", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def test_bad_workers_exits_2_naming_it(tmp_path, capsys):
    assert main(["verify", "--workers", "-1", "--out", str(tmp_path / "o")]) == 2
    assert "--workers" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_proof_pieces_on_a_local_dask_cluster_give_the_serial_claim():
    """The Case 2 frequency proof in pieces on two Dask worker processes (as ``verify`` sends it)
    proves the same alpha range as the serial sweep."""
    pytest.importorskip("flint")
    from hm_controller.studies.presets import get_preset
    from hm_controller.parallel import make_client
    from hm_controller.verification.proofs import sweep
    from hm_controller.verification.agreement import loop_from_preset
    from hm_controller.verification.frequency import excitation_theta
    p = get_preset("paper")
    cfg, loop = p.controller, loop_from_preset(p)
    th0 = excitation_theta(p.case2.period, p.dt)
    serial = sweep.alpha_star_band_proof(cfg, loop, 0.03, th0, th0, width=0.01)
    client = make_client(None, 2)
    try:
        dist = sweep.alpha_star_band_proof(cfg, loop, 0.03, th0, th0, width=0.01, chunks=3,
                                        mapper=lambda f, xs: client.gather(client.map(f, list(xs), pure=False)))
    finally:
        cluster = client.cluster
        client.close()
        cluster.close()
    assert serial["alpha_range"] == dist["alpha_range"] == [0.0, 0.03]
