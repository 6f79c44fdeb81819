"""Structure of the code base: packages whose imports run one way, no import cycle in Python
(module-level or deferred imports) or C."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Installed name of each source folder (pyproject's package-dir mapping).
FOLDERS = {"hm_controller": "hm_controller", "verification": "hm_controller.verification",
           "benchmarks": "hm_controller.benchmarks"}


def _modules() -> dict:
    mods = {}
    for folder, pkg in FOLDERS.items():
        for f in (ROOT / folder).rglob("*.py"):
            rel = f.relative_to(ROOT / folder).with_suffix("").parts
            if folder == "hm_controller" and rel[0] in ("verification", "benchmarks"):
                continue
            name = ".".join((pkg, *rel))
            mods[name.removesuffix(".__init__")] = f
    return mods


def _imports(name: str, path: Path, mods: dict) -> set:
    """Every project module ``name`` imports, at module level or inside a function."""
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            cands = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")[: len(name.split(".")) - (0 if is_pkg else 1)]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            cands = [f"{mod}.{a.name}" for a in node.names] + [mod]
        else:
            continue
        for c in cands:
            while c and c not in mods:
                c = c.rpartition(".")[0]
            if c and c != name:
                out.add(c)
                break
    # a package re-exporting its own submodules is not a cycle of design
    return {m for m in out if not (is_pkg and m.startswith(name + "."))}


def _cycles(graph: dict) -> list:
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


#: The packages from the bottom up (docs/architecture.md): a module may import its own package and
#: the packages of lower layers, never one of its own layer or above. ``hm_controller.sim.engines``
#: is its own package, above the FMU access it drives; ``base`` are the top-level helper modules;
#: ``root`` is ``hm_controller/__init__.py``, the public API of the controller (core and its C
#: backend), which the layers above may use as any user does.
LAYERS = (
    ("base",),
    ("core",),
    ("ccore",),
    ("root",),
    ("identify",),
    ("sim",),
    ("fmu",),
    ("sim.engines",),
    ("studies",),
    ("verification",),
    ("benchmarks",),
    ("cli",),
)
#: Top-level modules of hm_controller that form the base layer.
BASE = ("validation", "files", "perf", "resources", "parallel")


def _package(mod: str) -> str:
    """The package of a module for :data:`LAYERS` (``hm_controller`` itself: the top)."""
    parts = mod.split(".")[1:]
    if not parts:
        return "root"
    if parts[0] in BASE:
        return "base"
    if parts[:2] == ["sim", "engines"]:
        return "sim.engines"
    return parts[0]


def test_packages_depend_one_way():
    """Every import of a project module (module level or deferred) goes to its own package or to
    a lower layer: no package-level loop (the source tree, including verification/ and benchmarks/,
    which are installed inside the package)."""
    mods = _modules()
    rank = {pkg: i for i, layer in enumerate(LAYERS) for pkg in layer}
    upward = []
    for m, f in mods.items():
        pm = _package(m)
        assert pm in rank, f"{m}: package {pm!r} is in no layer of LAYERS"
        for dep in _imports(m, f, mods):
            pd = _package(dep)
            if pd != pm and rank[pd] >= rank[pm]:
                upward.append(f"{m} -> {dep}")
    assert upward == []


def test_layers_are_real():
    """The order is checked on real imports: a low package is imported from above, and each
    layer holds modules."""
    mods = _modules()
    graph = {m: _imports(m, f, mods) for m, f in mods.items()}
    assert "hm_controller.core.human" in graph["hm_controller.core.gmpc"]
    assert "hm_controller.sim.loop" in graph["hm_controller.sim.engines.python"]
    assert any(_package(m) == "fmu" for m in graph["hm_controller.sim.engines.fmu"])
    assert {_package(m) for m in mods} == {p for layer in LAYERS for p in layer}


def test_python_modules_import_without_cycles():
    mods = _modules()
    assert len(mods) > 40
    graph = {m: _imports(m, f, mods) for m, f in mods.items()}
    assert "hm_controller.sim.loop" in graph["hm_controller.sim.engines.python"]     # the graph is real
    assert _cycles(graph) == []


def test_c_core_units_depend_one_way(tmp_path):
    """Each C file of the core, compiled alone: the functions it needs from the others (its
    undefined symbols) form no cycle, so the schedule and the QP stand without the controller."""
    import shutil
    import subprocess
    import pytest
    from hm_controller.ccore.build import CFLAGS
    from hm_controller.resources import core_dir
    if shutil.which("gcc") is None or shutil.which("nm") is None:
        pytest.skip("gcc and nm are needed")
    defined, needed = {}, {}
    for c in sorted(core_dir().glob("hmc_*.c")):
        obj = tmp_path / (c.stem + ".o")
        subprocess.run(["gcc", *CFLAGS, "-c", f"-I{core_dir()}", str(c), "-o", str(obj)], check=True)
        nm = lambda *flags: subprocess.run(["nm", *flags, str(obj)], capture_output=True, text=True,  # noqa: E731
                                           check=True).stdout.split()
        defined[c.stem] = {w for w in nm("--defined-only", "-g") if w.startswith("hmc")}
        needed[c.stem] = {w for w in nm("-u") if w.startswith("hmc")}
    owner = {sym: unit for unit, syms in defined.items() for sym in syms}
    assert set(needed["hmc_core"]) and all(s in owner for syms in needed.values() for s in syms)
    graph = {u: {owner[s] for s in needed[u]} - {u} for u in defined}
    assert graph["hmc_schedule"] == set() and graph["hmc_qp"] == set()
    assert _cycles(graph) == []


#: Largest cyclomatic complexity of one function (lizard's count: branches, loops, boolean
#: operators, cases), in the Python and C of the project: a denser function is split into named
#: steps.
MAX_CCN = 25


def test_no_function_is_too_complex():
    """Every function of the package, the verification suite, the benchmarks and the C sources has
    a cyclomatic complexity of at most MAX_CCN (the source tree, as lizard measures it)."""
    import lizard                      # the test extra installs it
    files = [f for folder in ("hm_controller", "verification", "benchmarks") for f in (ROOT / folder).rglob("*.py")]
    files += [f for f in (ROOT / "fmu_src").rglob("*") if f.suffix in (".c", ".h")]
    assert len(files) > 100
    measured, dense = 0, []
    for f in files:
        for fn in lizard.analyze_file(str(f)).function_list:
            measured += 1
            if fn.cyclomatic_complexity > MAX_CCN:
                dense.append(f"{f.relative_to(ROOT)}:{fn.start_line} {fn.name} CCN {fn.cyclomatic_complexity}")
    assert measured > 1000
    assert dense == []
