"""The package installed as a wheel (not editable), with the source tree gone, works on its own.

The repository's tracked files are copied to a temporary folder and installed non-editable into
a temporary virtual environment, then the copy is deleted and ``hmcacc`` runs from another
folder: the C sources must come from the installed package data (``hm_controller/fmu_src``, see
:mod:`hm_controller.resources`), and ``verification`` and ``benchmarks`` must be installed inside
the package (``hm_controller.verification``, ``hm_controller.benchmarks``), not as top-level
packages.

The temporary environment has no pip and no dependencies of its own: a ``.pth`` file lists the
current environment's site-packages, so numpy, fmpy, pip and setuptools come from there. Paths
listed in a ``.pth`` file are added to ``sys.path`` without processing the ``.pth`` files they
hold, so the editable install of the current environment (its path hook or meta-path finder)
is not active there and cannot shadow the installed copy; the tests check this.

The last test checks that the README's two commands make a virtual environment (so that they
work where PEP 668 forbids ``pip install`` outside one) and that .ci/run runs the test command
verbatim.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Folders of the repository installed as packages: folder -> package it becomes.
PACKAGE_FOLDERS = {"hm_controller": "hm_controller", "verification": "hm_controller/verification",
                   "benchmarks": "hm_controller/benchmarks"}

#: Timeout of one subprocess [s] (a loaded 2-core machine).
TIMEOUT = 600


def _tracked_files() -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True,
                             timeout=60).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    return [f for f in out.decode().split("\0") if f and (REPO / f).is_file()]


def _run(cmd, cwd, env, timeout=TIMEOUT) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


class Installed:
    """A temporary environment holding the non-editable install, and a folder to run in."""

    def __init__(self, root: Path, tracked: list[str]):
        import setuptools
        if int(setuptools.__version__.split(".")[0]) < 77:
            pytest.fail(f"setuptools >= 77 (pyproject.toml) builds the wheel without build isolation, got "
                        f"{setuptools.__version__}: reinstall with the test extra (pip install -e '.[test]')")
        self.tracked = tracked
        src = root / "src"
        for f in tracked:
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / f, src / f)
        self.venv = root / "venv"
        subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(self.venv)], check=True,
                       timeout=TIMEOUT)
        self.python = self.venv / "bin" / "python"
        self.purelib = Path(subprocess.run(
            [self.python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
            capture_output=True, text=True, check=True, timeout=TIMEOUT).stdout.strip())
        deps = [p for p in site.getsitepackages() if Path(p).is_dir()]
        (self.purelib / "_hmcacc_test_deps.pth").write_text("\n".join(deps) + "\n")
        self.env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
        self.env["HMCACC_CACHE_DIR"] = str(root / "cache")
        self.run_dir = root / "run"
        self.run_dir.mkdir()
        _run([self.python, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
              "--disable-pip-version-check", "-q", src], cwd=root, env=self.env)
        shutil.rmtree(src)
        self.hmcacc = self.venv / "bin" / "hmcacc"

    def run(self, *args, timeout=TIMEOUT) -> subprocess.CompletedProcess:
        return _run(args, cwd=self.run_dir, env=self.env, timeout=timeout)

    def package_files(self) -> set[str]:
        pkg = self.purelib / "hm_controller"
        return {p.relative_to(pkg).as_posix() for p in pkg.rglob("*")
                if p.is_file() and "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    return Installed(tmp_path_factory.mktemp("installed"), _tracked_files())


def test_installed_copy_is_imported_not_the_source_tree(installed):
    probe = ("import importlib.util as u, json, hm_controller, hm_controller.verification as v, "
             "hm_controller.benchmarks as b, hm_controller.resources as r; "
             "print(json.dumps([hm_controller.__file__, v.__file__, b.__file__, str(r.fmu_src_dir()), "
             "u.find_spec('verification') is None, u.find_spec('benchmarks') is None]))")
    out = installed.run(installed.python, "-c", probe).stdout
    pkg, ver, bench, fmu_src, no_top_ver, no_top_bench = json.loads(out)
    base = installed.purelib / "hm_controller"
    assert Path(pkg) == base / "__init__.py"
    assert Path(ver) == base / "verification" / "__init__.py"
    assert Path(bench) == base / "benchmarks" / "__init__.py"
    assert Path(fmu_src) == base / "fmu_src"
    assert no_top_ver and no_top_bench, "a top-level verification or benchmarks module is importable"
    top_level = {p.name for p in installed.purelib.iterdir()}
    assert not {"verification", "benchmarks", "fmu_src"} & top_level


def test_every_module_and_c_source_is_installed(installed):
    """The explicit package list and the package-data globs of pyproject.toml miss nothing."""
    expected = set()
    for f in installed.tracked:
        folder, _, rest = f.partition("/")
        if folder in PACKAGE_FOLDERS and f.endswith(".py"):
            expected.add(f"{PACKAGE_FOLDERS[folder]}/{rest}".removeprefix("hm_controller/"))
        elif folder == "fmu_src":
            expected.add(f)
    assert any(e.startswith("fmu_src/core/") for e in expected) and "verification/cli.py" in expected
    assert expected - installed.package_files() == set()


def test_cli_lists_every_subcommand(installed):
    # the usage paragraph (argparse wraps it onto a second line once the subcommands are many)
    usage = " ".join(installed.run(installed.hmcacc, "--help").stdout.split("\n\n")[0].split())
    commands = set(re.search(r"\{([a-z,-]+)\}", usage).group(1).split(","))
    assert {"solve", "simulate", "reproduce", "fmu", "cosim", "verify", "bench", "baseline", "sweep"} <= commands
    assert "hm_controller.verification.bench" in installed.run(
        installed.python, "-m", "hm_controller.verification.bench", "--help").stdout


def test_fmu_build_from_installed_sources(installed):
    before = installed.package_files()
    installed.run(installed.hmcacc, "fmu", "build", "--out", "fmus", "--platforms", "host")   # the cross builds: test_fmu_platforms
    fmus = sorted(p.relative_to(installed.run_dir / "fmus").as_posix()
                  for p in (installed.run_dir / "fmus").rglob("*.fmu"))
    assert fmus == sorted(f"fmi{v}/{m}.fmu" for v in (2, 3)
                          for m in ("HMController", "HumanDriver", "Leader", "Vehicle"))
    assert installed.package_files() == before, "the build wrote into the installed package"

    from fmpy import simulate_fmu
    # Constant command u = 1 m/s^2 without actuator lag: forward Euler integrates the speed exactly.
    res = simulate_fmu(str(installed.run_dir / "fmus" / "fmi2" / "Vehicle.fmu"), stop_time=2.0,
                       start_values={"u": 1.0, "v0": 10.0}, output=["v"])
    assert res["time"][-1] == pytest.approx(2.0)
    assert res["v"][-1] == pytest.approx(12.0, abs=1e-9)


def test_simulate_from_installed_package(installed):
    installed.run(installed.hmcacc, "simulate", "--case", "case1", "--duration", "5", "--n-upstream", "1",
                  "--csv", "t.csv", "--json", "m.json")
    meas = json.loads((installed.run_dir / "m.json").read_text())
    assert meas["measures"]["steps"] == 50 and meas["measures"]["collision"] is None
    lines = (installed.run_dir / "t.csv").read_text().splitlines()
    assert len(lines) == 1 + 50 * (1 + 5 + 1)


@pytest.mark.slow
def test_reproduce_from_installed_package(installed):
    """``hmcacc reproduce`` (about 20 s); run by .ci/run with ``-m slow``."""
    installed.run(installed.hmcacc, "reproduce", "--out", "results")
    summary = json.loads((installed.run_dir / "results" / "summary.json").read_text())
    assert {"smooth_takeover", "string_stability_odd", "perceived_safety", "actual_safety",
            "traffic_influence"} <= set(summary["claims"])
    assert (installed.run_dir / "results" / "REPORT.md").is_file()


def _readme_commands() -> list[str]:
    """The one-line commands of the README's "Two commands" section, in order."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Two commands", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.+)\n```", section)


def test_ci_runs_the_readme_test_command_verbatim():
    install_and_reproduce, install_and_test = _readme_commands()
    for cmd in (install_and_reproduce, install_and_test):
        assert cmd.startswith("python3 -m venv .venv && "), "the commands must work where PEP 668 forbids pip"
    assert install_and_reproduce.endswith("hmcacc reproduce")
    assert install_and_test.endswith("python -m pytest -q")
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert any(line == install_and_test or line.startswith(install_and_test + " || exit") for line in ci)
