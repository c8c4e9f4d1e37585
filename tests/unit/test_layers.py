"""Imports run one way (docs/architecture.md): no package imports a package above it, even inside a function."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "recalage"

#: what each package (or top-level module) must never import, at module level or in a function
FORBIDDEN = {
    "fe": {"model", "measurement", "correlation", "cre", "reduction", "updating", "io", "report", "workflow",
           "examples", "study", "sylda_demo", "cli"},
    "model": {"measurement", "correlation", "cre", "reduction", "updating", "io", "report", "workflow",
              "examples", "study", "sylda_demo", "cli"},
    "measurement": {"cre", "reduction", "updating", "io", "report", "workflow", "examples", "study", "sylda_demo",
                    "cli"},
    "correlation": {"cre", "reduction", "updating", "io", "report", "workflow", "examples", "study", "sylda_demo",
                    "cli"},
    "cre": {"reduction", "updating", "io", "report", "workflow", "examples", "study", "checkpoint", "sylda_demo", "cli"},
    "reduction": {"updating", "io", "report", "workflow", "examples", "study", "checkpoint", "sylda_demo", "cli"},
    "updating": {"io", "report", "workflow", "examples", "study", "checkpoint", "sylda_demo", "cli"},
    "io": {"updating", "report", "workflow", "examples", "study", "checkpoint", "sylda_demo", "cli"},
    "examples": {"io", "report", "workflow", "study", "sylda_demo", "cli"},
    "report": {"workflow", "examples", "study", "checkpoint", "sylda_demo", "cli"},
    "workflow": {"examples", "study", "sylda_demo", "cli"},
    "study": {"workflow", "sylda_demo", "cli"},
    "checkpoint": {"workflow", "study", "sylda_demo", "cli"},
    "sylda_demo": {"study", "cli"},
}
#: leaf utilities every layer may use: they import nothing of recalage but errors
_ALL = {"fe", "model", "measurement", "correlation", "cre", "reduction", "updating", "io", "report", "workflow",
        "examples", "study", "checkpoint", "sylda_demo", "cli", "compute", "executors", "progress", "text",
        "settings_doc"}
for _leaf in ("compute", "executors", "progress", "errors", "text", "settings_doc"):
    FORBIDDEN[_leaf] = _ALL - {_leaf}


def _imports(path: Path, package: str, rel: Path | None = None) -> set[str]:
    """recalage subpackages/modules imported by a file (relative and absolute imports)."""
    rel = path.relative_to(SRC) if rel is None else rel
    base = list(rel.parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                parts = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                target = parts + (node.module.split(".") if node.module else [])
                if not target and node.module is None:
                    target = parts + [a.name for a in node.names]
            elif node.module and node.module.startswith("recalage."):
                target = node.module.split(".")[1:]
            else:
                continue
            if target:
                out.add(target[0])
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("recalage."):
                    out.add(a.name.split(".")[1])
    out.discard(package)
    return out


def test_the_checker_sees_relative_absolute_and_in_function_imports(tmp_path):
    f = SRC / "io" / "_layers_probe.py"      # never written: parsed from text below
    src = ("from ..updating.loop import update\n"
           "def g():\n    from ..examples import registry\n    import recalage.workflow\n"
           "from . import bdf\nfrom .. import study\n")
    probe = tmp_path / "probe.py"
    probe.write_text(src)
    assert _imports(probe, "io", rel=f.relative_to(SRC)) == {"updating", "examples", "workflow", "study"}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_package_imports_one_above_it(package):
    files = sorted((SRC / package).rglob("*.py")) if (SRC / package).is_dir() else [SRC / f"{package}.py"]
    assert files
    bad = {f.relative_to(SRC).as_posix(): sorted(_imports(f, package) & FORBIDDEN[package]) for f in files}
    assert not {k: v for k, v in bad.items() if v}
