"""The layering of docs/architecture.md: the import contracts hold, and they bite.

The contracts themselves are in pyproject.toml (``[tool.importlinter]``) and ``make test``
runs them (``lint-imports``). Here: they are kept on this tree; one upward import makes them
fail with a message naming it; the math core imports only numpy, numba and the standard
library (an allow-list, which a contract cannot say); the compile cache hashes every package
that holds kernels.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = (  # the top-level folders, from the top layer down
    "hytrack", "flightctl", "sitl", "ground", "runtime", "logs", "tracking", "plant", "link", "base"
)  # fmt: skip
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")
CORE = [
    *[str(p.relative_to(ROOT)) for p in (ROOT / "base").glob("*.py")],
    *[str(p.relative_to(ROOT)) for p in (ROOT / "tracking").glob("*.py")],
    *[str(p.relative_to(ROOT)) for p in (ROOT / "plant").glob("*.py")],
    "logs/telemetry.py",
]
ALLOWED_THIRD_PARTY = {"numpy", "numba", "scipy"}
SHELL_ONLY = {"socket", "time", "signal", "logging", "subprocess", "threading", "asyncio"}
needs_lint_imports = pytest.mark.skipif(
    not LINT_IMPORTS.exists(), reason="lint-imports is not installed (the dev extra has it)"
)


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def lint_imports(tree: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the packages of ``tree`` with this repository's contracts."""
    env = {**os.environ, "PYTHONPATH": str(tree)}  # before the editable install's finder
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--no-logo", str(ROOT / "pyproject.toml")],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )


def copy_packages(to: Path) -> Path:
    for package in PACKAGES:
        shutil.copytree(ROOT / package, to / package, ignore=shutil.ignore_patterns("*.pyc"))
    return to


@needs_lint_imports
def test_the_contracts_are_kept() -> None:
    proc = lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "BROKEN" not in proc.stdout


@needs_lint_imports
def test_one_upward_import_breaks_the_loop_with_a_message(tmp_path: Path) -> None:
    tree = copy_packages(tmp_path)
    vec3 = tree / "base" / "vec3.py"
    vec3.write_text(vec3.read_text() + "\nfrom hytrack import cli  # an arrow pointing up\n")
    proc = lint_imports(tree)
    assert proc.returncode == 1
    assert "The loop: every import points down (docs/architecture.md) BROKEN" in proc.stdout
    assert "base is not allowed to import hytrack:" in proc.stdout
    assert "base.vec3 -> hytrack.cli" in proc.stdout


@needs_lint_imports
def test_the_vehicle_importing_the_controller_breaks_its_contract(tmp_path: Path) -> None:
    tree = copy_packages(tmp_path)
    app = tree / "sitl" / "app.py"
    app.write_text(app.read_text() + "\nfrom flightctl import app\n")
    proc = lint_imports(tree)
    assert proc.returncode == 1
    assert "sitl is not allowed to import flightctl:" in proc.stdout
    assert "sitl.app -> flightctl.app" in proc.stdout


@needs_lint_imports
def test_a_cycle_inside_a_package_breaks_its_contract(tmp_path: Path) -> None:
    tree = copy_packages(tmp_path)
    codec = tree / "link" / "codec.py"
    messages = tree / "link" / "messages.py"
    codec.write_text(codec.read_text() + "\nfrom link import messages\n")
    messages.write_text(messages.read_text() + "\nfrom link import codec\n")
    proc = lint_imports(tree)
    assert proc.returncode == 1
    assert "No cycles are allowed in link." in proc.stdout


def test_math_core_imports_only_numpy_scipy_numba_and_itself() -> None:
    for rel in CORE:
        found = imports(ROOT / rel)
        third = found - {*PACKAGES, "__future__"} - set(sys.stdlib_module_names)
        assert third <= ALLOWED_THIRD_PARTY, (rel, third)
        assert not found & SHELL_ONLY, (rel, found & SHELL_ONLY)


def test_the_compile_cache_hashes_every_package_with_kernels() -> None:
    """A package whose files define or compile kernels and is missing from
    ``base._jit._KERNEL_PACKAGES`` would keep a stale cache running old machine code."""
    from base import _jit

    with_kernels = {
        package
        for package in PACKAGES
        for path in (ROOT / package).rglob("*.py")
        if "@kernel" in path.read_text() or "numba" in imports(path)
    }
    assert with_kernels <= set(_jit._KERNEL_PACKAGES)
    assert set(_jit._KERNEL_PACKAGES) <= set(PACKAGES)


def _module_files(name: str) -> set[str]:
    """The files of module ``name`` and of its packages, relative to the root."""
    parts, found = name.split("."), set()
    for i in range(1, len(parts) + 1):
        stem = "/".join(parts[:i])
        found |= {c for c in (f"{stem}.py", f"{stem}/__init__.py") if (ROOT / c).exists()}
    return found


def test_the_compile_cache_hashes_every_module_the_kernels_read() -> None:
    """Numba freezes what a kernel takes from other modules (constants, tuple types) into its
    machine code, and its own cache checks only the kernel's file: every project module a
    kernel module imports, transitively, must be in the hash (base._jit.kernel_sources),
    found here by the parser instead of the hash's line scan."""
    from base import _jit

    hashed = set(_jit.kernel_sources(ROOT))
    for rel in hashed:
        for node in ast.walk(ast.parse((ROOT / rel).read_text())):
            if isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                modules = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            else:
                continue
            for module in modules:
                assert _module_files(module) <= hashed, (rel, module)
    assert "link/bounds.py" in hashed  # the wire's bounds, read by the compensation's check
    assert "hytrack/sweep/figures.py" not in hashed  # a figure's edit compiles nothing


def test_loading_the_first_kernel_does_not_import_scipy_linalg() -> None:
    """Numba's BLAS check would import scipy.linalg at the first kernel (0.2 s of every
    command's start-up, base._jit): the kernels load without it, and they still run."""
    probe = (
        "import sys\n"
        "from runtime.config import build\n"
        "config = build({})\n"  # the reference's first evaluation: the first kernel loaded
        "print(config.initial.p_w, 'scipy.linalg' in sys.modules)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=True,
        cwd=ROOT,
    )  # fmt: skip
    assert done.stdout.split()[-1] == "False", done.stdout


def test_a_cached_kernel_loads_without_the_compilers_registries() -> None:
    """A load from numba's cache initializes the runtime only, not every lowering registry
    (0.15 s of every command's start-up, base._jit); a kernel compiled afterwards in the same
    process still gets them and runs."""
    probe = (
        "import sys\n"
        "import numpy as np\n"
        "from runtime.config import build\n"
        "config = build({})\n"  # loads the reference's kernel (compiles it on a cold cache)
        "loaded_alone = 'numba.np.arraymath' not in sys.modules\n"
        "import numba\n"
        "total = numba.njit(lambda a: np.sum(np.sort(a)))\n"  # needs the array registries
        "print(loaded_alone, total(np.arange(5.0)), config.initial.p_w[0])\n"
    )

    def run() -> list[str]:
        done = subprocess.run(
            [sys.executable, "-c", probe], capture_output=True, text=True, timeout=300,
            check=True, cwd=ROOT,
        )  # fmt: skip
        return done.stdout.split()

    run()  # the cache is warm from here on
    loaded_alone, total, _ = run()
    assert loaded_alone == "True"
    assert float(total) == 10.0


def test_the_cache_tells_whether_a_kernel_was_compiled(tmp_path: Path) -> None:
    """``cached`` (the first-run notice of fly and sim): False before a kernel's first compile
    into a cache, True after it."""
    code = (
        "import os, sys\n"
        "os.environ['NUMBA_CACHE_DIR'] = sys.argv[1]\n"
        "from base._jit import cached, kernel\n"
        "@kernel\n"
        "def twice(x: float) -> float:\n"
        "    return 2.0 * x\n"
        "before = cached(twice)\n"
        "twice(1.0)\n"
        "print(before, cached(twice))\n"
    )
    script = tmp_path / "probe_cache.py"
    script.write_text(code)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "cache")],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True"]
