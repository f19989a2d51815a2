"""The layering of STYLE.md: a pure math core, wire and log libraries kept at the edges."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORE = [
    "base/quat.py",
    "base/vec3.py",
    "base/frames.py",
    "flightctl/tracker/reference.py",
    "flightctl/tracker/params.py",
    "runtime/telemetry.py",
    *[str(p.relative_to(ROOT)) for p in (ROOT / "flightctl/tracker").glob("*.py")],
    "sitl/model/dynamics.py",
    "sitl/model/integrate.py",
    "sitl/model/actuators.py",
    "sitl/model/params.py",
]
ALLOWED_THIRD_PARTY = {"numpy", "numba", "scipy"}
SHELL_ONLY = {"socket", "time", "signal", "logging", "subprocess", "threading", "asyncio"}


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_math_core_imports_only_numpy_scipy_numba_and_itself() -> None:
    for rel in CORE:
        found = imports(ROOT / rel)
        third = (
            found
            - {"base", "link", "flightctl", "sitl", "__future__"}
            - set(__import__("sys").stdlib_module_names)
        )
        assert third <= ALLOWED_THIRD_PARTY, (rel, third)
        assert not found & SHELL_ONLY, (rel, found & SHELL_ONLY)


def test_only_logs_imports_mcap() -> None:
    for path in ROOT.glob("*/**/*.py"):
        if ".venv" in path.parts or "tests" in path.parts:
            continue
        if "mcap" in imports(path):
            assert path.relative_to(ROOT).parts[0] == "logs", path
