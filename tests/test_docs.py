"""The documentation says what the code does: its Python examples run, its paths and names exist,
and the README stays one screen with the two commands.

Every ```python block of ``README.md`` and ``docs/*.md`` is executed, each in a fresh namespace
and a temporary working directory. A block meant only for show is marked by the comment
``<!-- no-exec -->`` as the last non-blank line before its fence (use it sparingly). The Sphinx
build of ``docs/`` (``python -m sphinx -W``) is not a test: ``.ci/run`` runs it after the tests.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NO_EXEC = "<!-- no-exec -->"
MAX_README_LINES = 150
#: The README's two commands, verbatim (tests/test_packaging.py checks that .ci/run runs the second).
INSTALL_AND_REPRODUCE = ("python3 -m venv .venv && . .venv/bin/activate && python -m pip install -e . "
                         "&& hmcacc reproduce")
INSTALL_AND_TEST = ("python3 -m venv .venv && . .venv/bin/activate && python -m pip install -e "
                    "'.[test,cosim,sumo]' && python -m pytest -q")

_FENCE = re.compile(r"^(`{3,}|~{3,})\s*(\{[^}]*\}\s*)?([\w+-]*)")


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """The ```python blocks of a Markdown page as ``(line of the fence, code)``, minus no-exec ones."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang = m.group(1), m.group(3)
        start, i = i, i + 1
        body = []
        while i < len(lines) and not lines[i].startswith(fence):
            body.append(lines[i])
            i += 1
        i += 1
        previous = next((ln.strip() for ln in reversed(lines[:start]) if ln.strip()), "")
        if lang in ("python", "py") and previous != NO_EXEC:
            blocks.append((start + 1, "\n".join(body) + "\n"))
    return blocks


_BLOCKS = [(page, line, code) for page in PAGES for line, code in python_blocks(page)]


def test_the_docs_have_examples():
    """The README and the controller, simulation and FMU pages each carry a runnable example."""
    pages = {page.name for page, _, _ in _BLOCKS}
    assert {"README.md", "controller.md", "simulation.md", "fmu.md"} <= pages


@pytest.mark.parametrize(("page", "line", "code"), _BLOCKS,
                         ids=[f"{p.relative_to(ROOT)}:{ln}" for p, ln, _ in _BLOCKS])
def test_python_block_runs(page, line, code, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"{page.relative_to(ROOT)}:{line}", "exec"), {"__name__": "__docs__"})


def test_readme_is_one_screen_with_the_two_commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines, at most {MAX_README_LINES}"
    assert INSTALL_AND_REPRODUCE in lines
    assert INSTALL_AND_TEST in lines


# --- paths and names that the pages mention --------------------------------------------------------
_PATH = re.compile(r"(?<![\w/.$~-])((?:hm_controller|verification|benchmarks|fmu_src|tests|docs)/[\w./*-]*[\w*])")
_NAME = re.compile(r"(?<![\w./])(hm_controller(?:\.\w+)+)(?![\w*])")
#: Installed folders of the package that are top-level folders of the repository.
_INSTALLED = {"hm_controller/fmu_src/": "fmu_src/", "hm_controller/verification/": "verification/",
              "hm_controller/benchmarks/": "benchmarks/"}


def _path_exists(p: str) -> bool:
    p = p.rstrip(".")
    for installed, folder in _INSTALLED.items():
        if p.startswith(installed) or p + "/" == installed:
            p = folder + p[len(installed):]
    if "*" in p:
        return any(ROOT.glob(p))
    return (ROOT / p).exists()


def _name_exists(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


def _mentions(pattern: re.Pattern) -> list[tuple[str, str]]:
    return sorted({(f"{page.relative_to(ROOT)}:{n}", m.group(1))
                   for page in PAGES
                   for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1)
                   for m in pattern.finditer(line)})


def test_mentioned_paths_exist():
    """Every repository path the pages mention (``hm_controller/core/qp.py``, ``tests/test_*.py``)
    exists: a moved module must take its documentation along."""
    missing = [f"{where}: {p}" for where, p in _mentions(_PATH) if not _path_exists(p)]
    assert missing == []


def test_mentioned_names_exist():
    """Every dotted name the pages mention (``hm_controller.sim.loop.ENGINES``) imports."""
    missing = [f"{where}: {n}" for where, n in _mentions(_NAME) if not _name_exists(n)]
    assert missing == []
