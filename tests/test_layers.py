"""The layer rules of docs/architecture.md, read from the import statements of every module."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "springocp"

#: layer -> module prefixes it must never import
FORBIDDEN = {
    "problem": ("casadi", "pinocchio", "springocp.model", "springocp.transcription", "springocp.solve",
                "springocp.analysis", "springocp.workflows", "springocp.report"),
    "numerics": ("pinocchio", "yaml", "springocp.model", "springocp.problem", "springocp.transcription",
                 "springocp.solve", "springocp.analysis", "springocp.workflows", "springocp.report"),
    "model": ("yaml", "pydantic", "springocp.problem", "springocp.transcription", "springocp.solve",
              "springocp.analysis", "springocp.workflows", "springocp.report", "springocp.reproduce"),
    "transcription": ("yaml", "pydantic", "springocp.problem", "springocp.workflows", "springocp.report",
                      "springocp.reproduce", "springocp.model.robot", "springocp.model.system"),
    # solve reads the typed ``solver:`` block (springocp.problem.common.SolverOptions), nothing else of problem
    "solve": ("yaml", "pinocchio", "springocp.problem.system", "springocp.model", "springocp.transcription",
              "springocp.workflows", "springocp.analysis", "springocp.reproduce"),
    "analysis": ("yaml", "springocp.problem", "springocp.workflows", "springocp.reproduce", "springocp.report"),
    # sweeps compose runs of whole problems: no model or transcription internals (solve: the options check)
    "sweep": ("springocp.model", "springocp.transcription", "springocp.numerics"),
}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def _modules(layer: str) -> list[Path]:
    return sorted((PACKAGE / layer).rglob("*.py"))


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports(layer):
    assert _modules(layer), f"no modules in springocp/{layer}"
    bad = []
    for path in _modules(layer):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN[layer]):
                bad.append(f"{path.relative_to(PACKAGE.parent)} imports {name}")
    assert not bad, "\n".join(bad)


def test_the_rule_bites(tmp_path):
    """The parser sees nested and aliased imports (a planted violation is found)."""
    planted = tmp_path / "m.py"
    planted.write_text("def f():\n    import casadi as ca\n    from springocp.model.robot import Robot\n")
    assert {"casadi", "springocp.model.robot"} <= _imports(planted)
