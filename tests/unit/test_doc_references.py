"""The docs hold: every dotted name of the project's own code that prose mentions resolves.

Prose is what a reader reads: the comments and the docstrings (string statements: module, class
and function docstrings and the attribute docstrings after an assignment) of the repository's
``.py`` files, and the whole text of ``README.md`` and ``docs/**/*.md``. A dotted name starts
with one of the top-level packages and a dot (``tracking.sampled.step``), in
backticks, in a ``:mod:``/``:func:``/``:class:``/``:meth:``/``:data:`` role or in plain text.
It resolves when its longest module prefix is found by :mod:`importlib` (without importing
anything: the packages' ``__path__`` is walked by the path finder) and each further part is
defined in that module, read with :mod:`ast`: a top-level ``def``, ``class``, assignment or
import (an imported name is followed to where it comes from), and for ``Class.member`` the
same inside the class body.

Also: the paper's conventions live in ``docs/paper.md``, so nothing cites the team's reading
notes outside the repository, and no Markdown link of the README or the docs leaves the
repository.
"""

from __future__ import annotations

import ast
import importlib.machinery
import importlib.util
import io
import os
import re
import tokenize
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = (  # the top-level folders, from the bottom layer up
    "base", "link", "plant", "tracking", "logs", "runtime", "flightctl", "sitl", "ground", "hytrack"
)  # fmt: skip
SKIP_DIRS = {
    ".venv",
    "venv",
    ".git",
    "build",
    "dist",
    "runs",
    "node_modules",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
    ".mypy_cache",
}
THIS_FILE = Path(__file__).resolve()

_ANY_PACKAGE = "|".join(PACKAGES)
NAME = re.compile(rf"(?<![\w./\\-])((?:{_ANY_PACKAGE})(?:\.[A-Za-z_][A-Za-z0-9_]*)+)")
"""A dotted name of the project, not a part of a path, a URL or a longer dotted name."""
FILE_SUFFIXES = ("py", "md", "toml", "json", "png", "html", "mcap", "out", "txt", "csv")
"""A last part that makes ``pkg.x`` a file name (``hytrack.json``), not a module path."""
DATA_NAME = re.compile(r"hytrack\.[A-Za-z_]\w*")
"""The form of the names the log gives its schemas and metadata (``hytrack.VehicleState``,
``hytrack.run``): data, not module paths, when the code spells them as string constants."""


def _walk(top: Path, suffix: str) -> list[Path]:
    found = []
    for dirpath, dirnames, filenames in os.walk(top):
        dirnames[:] = [d for d in dirnames if d not in SKIP_DIRS and not d.endswith(".egg-info")]
        found += [Path(dirpath, f) for f in filenames if f.endswith(suffix)]
    return sorted(found)


@cache
def python_files() -> tuple[Path, ...]:
    return tuple(_walk(ROOT, ".py"))


@cache
def markdown_files() -> tuple[Path, ...]:
    return (ROOT / "README.md", *_walk(ROOT / "docs", ".md"))


@cache
def read(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _string_statements(body: list[ast.stmt], found: list[tuple[int, int]]) -> None:
    """Line ranges of the string statements (docstrings) in ``body``, nested bodies included."""
    for node in body:
        if (
            isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            found.append((node.lineno, node.end_lineno or node.lineno))
        for block in ("body", "orelse", "finalbody", "handlers", "cases"):
            inner = getattr(node, block, None)
            if isinstance(inner, list):
                _string_statements(inner, found)


COMMENT_WITH_NAME = re.compile(rf"#.*(?<![\w./\\-])(?:{_ANY_PACKAGE})\.")
"""A line that may hold a comment naming the project: only such a file is tokenized (the
tokenizer would be most of this test's time)."""


def python_prose(text: str) -> list[tuple[int, str]]:
    """``(line, text)`` of the string statements (docstrings) and the comments of a module."""
    source = text.splitlines()
    ranges: list[tuple[int, int]] = []
    _string_statements(ast.parse(text).body, ranges)
    lines = [(i, source[i - 1]) for first, last in ranges for i in range(first, last + 1)]
    if COMMENT_WITH_NAME.search(text):
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT:
                lines.append((tok.start[0], tok.string))
    return lines


def prose(path: Path) -> list[tuple[int, str]]:
    text = read(path)
    if path.suffix == ".py":
        return python_prose(text)
    return list(enumerate(text.splitlines(), 1))


# --- resolution, without importing ----------------------------------------------------------


@cache
def module_spec(name: str) -> importlib.machinery.ModuleSpec | None:
    """The spec of module ``name`` of the project, found without importing its packages."""
    parent, _, leaf = name.rpartition(".")
    if not parent:
        if leaf not in PACKAGES:
            return None
        return importlib.machinery.PathFinder.find_spec(leaf, [str(ROOT)])
    parent_spec = module_spec(parent)
    if parent_spec is None or parent_spec.submodule_search_locations is None:
        return None
    return importlib.machinery.PathFinder.find_spec(
        name, list(parent_spec.submodule_search_locations)
    )


@cache
def module_tree(name: str) -> ast.Module:
    spec = module_spec(name)
    assert spec is not None and spec.origin is not None
    return ast.parse(Path(spec.origin).read_text(encoding="utf-8"))


def _bindings(
    body: list[ast.stmt], module: str, is_package: bool, in_class: bool = False
) -> dict[str, str | ast.AST]:
    """Names bound by the statements of a module or class body: the node that defines them, or
    the dotted name an import binds them to. Follows ``if``/``try``/``with`` blocks; in a class,
    also the instance attributes its methods assign to ``self``."""
    found: dict[str, str | ast.AST] = {}
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            found[node.name] = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                for n in ast.walk(target):
                    if isinstance(n, ast.Name):
                        found[n.id] = node
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname:
                    found[alias.asname] = alias.name
                else:
                    top = alias.name.split(".")[0]
                    found[top] = top
        elif isinstance(node, ast.ImportFrom):
            source = node.module or ""
            if node.level:
                package = module if is_package else module.rpartition(".")[0]
                for _ in range(node.level - 1):
                    package = package.rpartition(".")[0]
                source = f"{package}.{source}" if source else package
            for alias in node.names:
                found[alias.asname or alias.name] = f"{source}.{alias.name}"
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and in_class:
            for n in ast.walk(node):  # instance attributes: ``self.name = ...`` in a method
                targets = n.targets if isinstance(n, ast.Assign) else []
                if isinstance(n, (ast.AnnAssign, ast.AugAssign)):
                    targets = [n.target]
                for t in targets:
                    if (
                        isinstance(t, ast.Attribute)
                        and isinstance(t.value, ast.Name)
                        and t.value.id == "self"
                    ):
                        found.setdefault(t.attr, n)
        if isinstance(node, (ast.If, ast.Try, ast.With)):
            blocks = [node.body, getattr(node, "orelse", []), getattr(node, "finalbody", [])]
            blocks += [h.body for h in getattr(node, "handlers", [])]
            for block in blocks:
                found.update(_bindings(block, module, is_package, in_class))
    return found


def resolves(name: str, depth: int = 0) -> bool:
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        module = ".".join(parts[:k])
        spec = module_spec(module)
        if spec is None:
            continue
        rest = parts[k:]
        if not rest:
            return True
        if spec.origin is None or not spec.origin.endswith(".py"):
            return False
        is_package = spec.submodule_search_locations is not None
        body: list[ast.stmt] = module_tree(module).body
        for i, part in enumerate(rest):
            binding = _bindings(body, module, is_package, in_class=i > 0).get(part)
            if binding is None:
                return False
            if isinstance(binding, str):  # imported: follow it to its source
                if depth > 5:
                    return False
                return resolves(".".join([binding, *rest[i + 1 :]]), depth + 1)
            if i + 1 < len(rest):
                if not isinstance(binding, ast.ClassDef):
                    return False
                body = binding.body
        return True
    return False


@cache
def data_names() -> frozenset[str]:
    """The schema and metadata names the packages' code writes (its string constants of the
    form :data:`DATA_NAME`)."""
    quoted = re.compile(rf"[\"']({DATA_NAME.pattern})[\"']")
    return frozenset(
        name
        for path in python_files()
        if path.relative_to(ROOT).parts[0] in PACKAGES
        for name in quoted.findall(read(path))
    )


def is_reference(name: str) -> bool:
    """Whether a match is meant as a module path (not a file name or a schema name)."""
    return name.rsplit(".", 1)[-1] not in FILE_SUFFIXES and name not in data_names()


def dangling(files: tuple[Path, ...]) -> list[str]:
    bad = []
    for path in files:
        for line_no, line in prose(path):
            for match in NAME.finditer(line):
                name = match.group(1)
                if is_reference(name) and not resolves(name):
                    bad.append(f"{path.relative_to(ROOT)}:{line_no}: {name}")
    return bad


# --- the tests ------------------------------------------------------------------------------


def test_the_resolver_knows_a_reference_from_a_dangling_one() -> None:
    assert resolves("tracking.sampled.step")
    assert resolves("plant.params.VehicleParams.model")  # a method
    assert resolves("link.signing.SignatureGate.counters")  # an instance attribute
    assert resolves("link.wire.state_roundtrip")  # re-exported by an import
    assert resolves("base.quat")
    assert not resolves("flightctl.wire")
    assert not resolves("sitl.integrate.propagate")
    assert not resolves("plant.params.VehicleParams.no_such_member")
    assert not resolves("tracking.sampled.no_such_function")
    line = "see :func:`~tracking.nowhere.step` and tracking.core.step."
    assert [m.group(1) for m in NAME.finditer(line)] == [
        "tracking.nowhere.step",
        "tracking.core.step",
    ]
    assert not [m.group(1) for m in NAME.finditer("docs/foxglove/hytrack.json, a/base.py")]


def test_dotted_references_in_code_prose_resolve() -> None:
    bad = dangling(python_files())
    assert not bad, "dangling dotted references:\n" + "\n".join(bad)


def test_dotted_references_in_markdown_resolve() -> None:
    bad = dangling(markdown_files())
    assert not bad, "dangling dotted references:\n" + "\n".join(bad)


def test_paper_notes_are_cited_from_inside_the_repository() -> None:
    paper = ROOT / "docs" / "paper.md"
    assert paper.is_file()
    citing = [
        f"{path.relative_to(ROOT)}:{i}"
        for path in [*python_files(), *markdown_files()]
        if path not in (paper, THIS_FILE)
        for i, line in enumerate(read(path).splitlines(), 1)
        if re.search(r"(?<![\w-])NOTES\.md", line)
    ]
    assert not citing, "cite docs/paper.md, not NOTES.md:\n" + "\n".join(citing)


def test_markdown_links_stay_inside_the_repository() -> None:
    link = re.compile(r"\]\(\s*<?([^)\s>]+)|(?:src|href)=\"([^\"]+)\"")
    outside = []
    for path in markdown_files():
        for i, line in enumerate(read(path).splitlines(), 1):
            for match in link.finditer(line):
                target = match.group(1) or match.group(2)
                if re.match(r"[a-z][\w+.-]*:", target) or target.startswith("#"):
                    continue  # a URL or an anchor on the same page
                resolved = (path.parent / target.split("#")[0]).resolve()
                if target.startswith("/") or not resolved.is_relative_to(ROOT):
                    outside.append(f"{path.relative_to(ROOT)}:{i}: {target}")
            if "../shared" in line:
                outside.append(f"{path.relative_to(ROOT)}:{i}: ../shared")
    assert not outside, "links out of the repository:\n" + "\n".join(outside)
