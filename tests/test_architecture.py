"""The layer contract of pyproject.toml holds, the import graph has no cycle, and the checker
would notice one (docs/architecture.md)."""

import shutil
import subprocess
import sys
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parents[1]


def lint_imports(src: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` with the project's contracts on the package found under ``src``."""
    env = {"PYTHONPATH": str(src), "PATH": str(Path(sys.executable).parent)}
    exe = shutil.which("lint-imports", path=env["PATH"]) or "lint-imports"
    return subprocess.run([exe, str(ROOT / "pyproject.toml"), "--no-cache"], cwd=src, env=env,
                          capture_output=True, text=True, timeout=120)


def test_the_layer_contracts_are_kept():
    done = lint_imports(ROOT / "src")
    assert done.returncode == 0, done.stdout + done.stderr
    assert "BROKEN" not in done.stdout and "KEPT" in done.stdout


def test_the_import_graph_has_no_cycle():
    """No module imports itself back at run time (imports for type annotations only do not count)."""
    graph = grimp.build_graph("nbtrack", cache_dir=None, exclude_type_checking_imports=True)
    cycles = []
    for module in graph.modules:
        for imported in graph.find_modules_directly_imported_by(module):
            if imported != module and graph.chain_exists(importer=imported, imported=module):
                cycles.append((module, imported))
    assert not cycles, cycles


def test_a_deliberate_cycle_breaks_the_build(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "nbtrack", src / "nbtrack", ignore=shutil.ignore_patterns("__pycache__"))
    target = src / "nbtrack" / "mapping" / "map.py"
    target.write_text(target.read_text() + "\nfrom ..sim import loop  # noqa: E402 -- a cycle on purpose\n")
    done = lint_imports(src)
    assert done.returncode != 0 and "BROKEN" in done.stdout
    assert "nbtrack.mapping is not allowed to import nbtrack.sim" in done.stdout
    assert "nbtrack.mapping.map -> nbtrack.sim.loop" in done.stdout
