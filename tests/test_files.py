"""Output files: destinations checked before the work, all files committed or none, Ctrl-C."""

import os
import signal
import subprocess
import sys

import pytest

from hm_controller.files import OutputError, check_dir_destination, check_file_destination, commit_files

SIM = ["--case", "case3", "--alpha-h", "0.3", "--duration", "3", "--n-cav", "2", "--n-upstream", "0"]


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "hm_controller.cli", *args], capture_output=True, text=True, **kw)


def _leftovers(d):
    return [p for p in os.listdir(d) if p.endswith(".tmp") or p.startswith(".hmcacc-probe")]


def test_a_failed_commit_replaces_nothing(tmp_path):
    keep = tmp_path / "keep.csv"
    keep.write_text("old")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="nothing was written"):
        commit_files({keep: "new", tmp_path / "afile" / "sub.json": "{}"})
    assert keep.read_text() == "old" and not _leftovers(tmp_path)
    commit_files({keep: "new", tmp_path / "d" / "e.json": "{}"})
    assert keep.read_text() == "new" and (tmp_path / "d" / "e.json").read_text() == "{}"


def test_special_destinations_are_refused_not_replaced(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "dir").mkdir()
    (tmp_path / "afile").write_text("x")
    for path, what in [(fifo, "a FIFO"), (tmp_path / "dir", "a directory"), ("/dev/null", "a device")]:
        with pytest.raises(OutputError, match=what):
            check_file_destination("--csv", path)
        with pytest.raises(OutputError):
            commit_files({path: "x"})
    assert fifo.is_fifo()
    for bad, msg in [("", "must be a file path"), (tmp_path / "afile" / "x.csv", "is not a directory"),
                     ("/proc/hmcacc_test.csv", "cannot create files")]:
        with pytest.raises(OutputError, match=msg):
            check_file_destination("--csv", bad)
    with pytest.raises(OutputError, match="not a directory"):
        check_dir_destination("--out", tmp_path / "afile")
    assert check_dir_destination("--out", tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists() and not _leftovers(tmp_path)


def test_a_link_is_followed_and_kept(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    commit_files({check_file_destination("--csv", link): "new"})
    assert link.is_symlink() and target.read_text() == "new"


def test_simulate_with_a_directory_as_json_keeps_the_csv(tmp_path):
    keep = tmp_path / "keep.csv"
    keep.write_text("earlier result")
    (tmp_path / "adir").mkdir()
    p = _cli("simulate", *SIM, "--csv", str(keep), "--json", str(tmp_path / "adir"))
    assert p.returncode == 2 and "--json" in p.stderr and "directory" in p.stderr
    assert "Traceback" not in p.stderr and keep.read_text() == "earlier result"


def _must_not_compute(*args, **kwargs):
    raise AssertionError("the command computed before refusing its input")


#: The entry point of each command's computing: refused input must never reach it.
COMPUTING = {"reproduce": "hm_controller.studies.reproduce.reproduce",
             "verify": "hm_controller.verification.report.run_verify"}


@pytest.mark.parametrize("cmd", [["reproduce", "--no-plots"], ["verify", "--quick", "--no-plots"]])
def test_out_that_is_a_file_is_refused_before_computing(tmp_path, cmd, monkeypatch, capsys):
    from hm_controller.cli import main
    monkeypatch.setattr(COMPUTING[cmd[0]], _must_not_compute)
    f = tmp_path / "afile"
    f.write_text("x")
    assert main([*cmd, "--out", str(f)]) == 2          # refused at once, not after the whole evaluation
    err = capsys.readouterr().err
    assert "--out" in err and "not a directory" in err
    assert f.read_text() == "x"


def test_ctrl_c_exits_130_and_leaves_earlier_results(tmp_path):
    out = tmp_path / "res"
    out.mkdir()
    (out / "summary.json").write_text("earlier")
    proc = subprocess.Popen([sys.executable, "-m", "hm_controller.cli", "reproduce", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()           # the progress bar's first line: the runs have begun
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    err = first + rest
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert (out / "summary.json").read_text() == "earlier" and not _leftovers(out)


@pytest.mark.parametrize("args, message", [
    (["bench", "--steps", "0"], "--steps must be an integer in [1, inf], got 0"),
    (["bench", "--horizon", "1"], "--horizon must be an integer in [2,"),
    (["solve", "/nonexistent/problem.json"], "cannot be read"),
    (["solve", "/tmp"], "cannot be read"),
])
def test_bad_command_input_exits_2_without_traceback(args, message):
    p = _cli(*args, stdin=subprocess.DEVNULL)
    assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("value", ["null", '"abc"', "true", "1.5"])
def test_verify_refuses_a_bad_summary_before_computing(tmp_path, value, monkeypatch, capsys):
    from hm_controller.cli import main
    monkeypatch.setattr(COMPUTING["verify"], _must_not_compute)
    f = tmp_path / "summary.json"
    f.write_text('{"claims": {"string_stability_odd": {"alpha_star_simulated": %s}}}' % value)
    assert main(["verify", "--quick", "--no-plots", "--summary", str(f), "--out", str(tmp_path / "v")]) == 2
    assert "alpha_star_simulated must be a number in [0, 1]" in capsys.readouterr().err
    assert not (tmp_path / "v").exists()
