"""The tree as a newcomer and an installer see it: every package in the wheel, no import cycle
between rooms, and the library importable without the CLI or the heavy dependencies."""
import ast
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = {"saypaint": ROOT / "saypaint", "saypaint.compiler": ROOT / "compiler",
           "saypaint.backends": ROOT / "backends"}


def package_folders() -> set[str]:
    """Every folder holding Python modules, as the package name it installs as."""
    names = set()
    for pkg, folder in SOURCES.items():
        for init in folder.rglob("*.py"):
            rel = init.parent.relative_to(folder).parts
            names.add(".".join((pkg, *rel)))
    return names


def test_pyproject_lists_every_package_folder():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    assert package_folders() <= listed, f"missing from pyproject's packages: {sorted(package_folders() - listed)}"
    assert listed <= package_folders(), f"listed but not there: {sorted(listed - package_folders())}"
    for folder in package_folders():
        pkg = next(p for p in sorted(SOURCES, key=len, reverse=True) if folder == p or folder.startswith(p + "."))
        path = SOURCES[pkg].joinpath(*folder[len(pkg):].strip(".").split(".")) if folder != pkg else SOURCES[pkg]
        assert (path / "__init__.py").is_file(), f"{folder} has modules but no __init__.py"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel built from a copy of the tracked tree (the build leaves nothing in the checkout)."""
    out, tree = tmp_path_factory.mktemp("wheel"), tmp_path_factory.mktemp("tree")
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "pyproject.toml",
                            "README.md", "saypaint", "compiler", "backends"],
                           cwd=ROOT, check=True, capture_output=True, text=True).stdout.split()
    for name in files:
        (tree / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, tree / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out),
                    str(tree)], check=True, capture_output=True)
    (path,) = out.glob("saypaint-*.whl")
    return path


def test_the_wheel_holds_every_module_and_the_palettes(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    for pkg, folder in SOURCES.items():
        for f in folder.rglob("*.py"):
            inside = "/".join((*pkg.split("."), *f.relative_to(folder).parts))
            assert inside in names, f"{inside} is not in the wheel"
    assert {"saypaint/data/default-24.gpl", "saypaint/data/catalogue-200.gpl"} <= names
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    with zipfile.ZipFile(wheel) as z:
        assert "saypaint = saypaint.cli:main" in z.read(entry).decode()


def _room(module: str) -> str:
    """The room a module lives in: a stage folder of compiler/, backends/, a subpackage of
    saypaint/, or one of saypaint/'s own modules."""
    parts = module.split(".")
    if parts[1:2] in (["compiler"], ["backends"]):
        return ".".join(parts[:3]) if parts[1] == "compiler" and len(parts) > 2 else ".".join(parts[:2])
    return ".".join(parts[:2])


def import_edges() -> dict[str, set[str]]:
    """Room → rooms it imports (lazy imports inside functions included)."""
    modules = {}
    for pkg, folder in SOURCES.items():
        for f in folder.rglob("*.py"):
            parts = list(f.relative_to(folder).with_suffix("").parts)
            parts = parts[:-1] if parts[-1] == "__init__" else parts
            modules[".".join([pkg, *parts])] = f
    edges: dict[str, set[str]] = {}
    for name, f in modules.items():
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            for t in targets:
                if t in modules and _room(t) != _room(name):
                    edges.setdefault(_room(name), set()).add(_room(t))
    return edges


def test_no_import_cycle_between_rooms():
    edges = import_edges()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(room: str):
        state[room] = 1
        path.append(room)
        for nxt in sorted(edges.get(room, ())):
            if state.get(nxt) == 1:
                pytest.fail("import cycle: " + " → ".join(path[path.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[room] = 2

    for room in sorted(edges):
        if room not in state:
            visit(room)
    assert "saypaint.compiler.order" in edges and "saypaint.physics" in edges["saypaint.compiler.order"]
    assert not edges.get("saypaint.physics"), "the physical model imports nothing of the rest"
    assert not any(r.startswith("saypaint.backends") for r in edges.get("saypaint.compiler.stations", ()))


def _imported_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", f"{code}\nimport sys\nprint(' '.join(sys.modules))"],
                         check=True, capture_output=True, text=True, cwd=ROOT).stdout
    return {m.split(".")[0] for m in out.split()}


def test_import_saypaint_loads_nothing_heavy():
    loaded = _imported_after("import saypaint")
    assert not {"torch", "mcap", "foxglove", "click", "numpy"} & loaded


def test_the_job_model_loads_without_the_numeric_stack():
    """Reading the IR (the catalog's configs and every facet import it) costs numpy alone."""
    loaded = _imported_after("import saypaint.job.ir, saypaint.catalog")
    assert not {"scipy", "torch", "mcap", "click"} & loaded


def test_the_library_runs_without_the_cli():
    loaded = _imported_after("import saypaint\n"
                             "job = saypaint.load_input('examples/girl_on_grass.svg')\n"
                             "job = saypaint.run_pass('order', saypaint.run_pass('motion', job))\n"
                             "from saypaint.batch import read_manifest\n"
                             "from saypaint.compiling import parse_compile_line\n"
                             "parse_compile_line(['x.svg', '--seed', '3', '--set', 'order.beam_width=2'])")
    assert "click" not in loaded and "saypaint" in loaded
