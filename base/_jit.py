"""The one place that decides how the math kernels are compiled.

Why numba, with every kernel written over tuples of floats
-----------------------------------------------------------
The tracker and the vehicle model are small-vector math (3-vectors, quaternions). In CPython
such code is dominated by call overhead: one RK4 step of the 13-state model costs about 11 µs
in plain floats and over 100 µs with numpy 3-vectors. Two uses must share one copy of the math:

* the single control loop (one vehicle, one step at a time, called from Python), and
* batch studies (a thousand initial conditions flown at once).

Kernels written over float tuples and compiled with ``numba.njit`` serve both: a single call
from Python costs about a microsecond, and a batch loop compiled around the same kernels runs
without any Python in between. Tuples are values (no heap allocation), so the code reads like
the paper's vector algebra and stays fast. Every kernel is also plain Python: ``kernel.py_func``
runs the identical source uncompiled (the benchmark shows both).

``fastmath`` stays off: results must be reproducible and IEEE-exact. Division follows
numpy's error model (``x / 0`` is ``inf`` or ``nan``, as IEEE has it) rather than Python's
(which raises ``ZeroDivisionError``, and so puts a test and a branch before every division):
the same bits wherever the divisor is not zero, about a third off the law's cost, and a zero
divisor ends as a non-finite number that the loop's NaN guards already stop.

LLVM's superword-level parallelism pass (SLP vectorization, off in numba by default) is on: it
packs the same scalar operations on neighbouring tuple elements (the 13 components of an RK4
stage, the three of a cross product) into one SIMD instruction. Each lane does the operation it
did alone, in IEEE double, with no reassociation and no fused multiply-add (those need
``fastmath``): the same bits, measured on 60 sweep flights of 20 s, in about 18 % less time.

No BLAS
-------
At its first compile (loading a kernel from the cache included) numba imports its array
implementations, and they ask whether scipy's BLAS is there by importing ``scipy.linalg``:
0.2 s of every command's start-up. The kernels are tuple math and never call BLAS, so numba is
told that there is none (:func:`_without_blas`); a kernel that asked for ``np.dot`` of arrays
would fail to compile with numba's own "scipy 0.16+ is required for linear algebra".

Loading cached kernels without the compiler's registries
--------------------------------------------------------
Each load of a kernel from numba's disk cache first "refreshes" the target context: it imports
and installs every lowering implementation numba has (arrays, random, typed containers,
datetimes...), 0.15 s of every command's start-up. Cached machine code needs none of them, only
numba's runtime (NRT), and numba's compiler refreshes the context itself before any compile.
The load is therefore patched to initialize the runtime alone (:func:`_load_without_refresh`);
a kernel that misses the cache compiles exactly as before.

The compile cache
-----------------
Compiling the tracker takes seconds, so machine code is cached on disk. Numba's own cache
checks only the file that defines a kernel: it does not notice when a kernel *called* from
another file changes, nor a constant or a tuple type it took from another module (numba
freezes globals into the machine code), and a stale cache would run old math. The cache
directory is therefore named after a hash of the kernels' sources: every file that defines or
compiles kernels (``@kernel``, or an import of numba), and every project module those import,
transitively (:func:`kernel_sources`). Any edit to the math or to what it reads starts a fresh
cache; an edit to the commands, the logs or the figures does not.
``NUMBA_CACHE_DIR``, when set, is respected as it is.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import numba

numba.config.SLP_VECTORIZE = True  # module notes; read when the first kernel compiles


def _without_blas() -> None:
    """Numba's BLAS check answers "none" without importing scipy.linalg (module notes). It
    must run before numba imports its array implementations (at the first compile); with a
    numba that has no such check, nothing changes."""
    from numba.np import linalg

    def no_blas() -> None:
        raise ImportError("hytrack's kernels use no BLAS (base._jit)")

    if hasattr(linalg, "ensure_blas"):
        linalg.ensure_blas = no_blas


_without_blas()


def _load_without_refresh() -> None:
    """A cache load initializes numba's runtime instead of refreshing the whole target context
    (module notes). With a numba whose cache has another shape, nothing changes."""
    from numba.core import caching
    from numba.core.runtime import rtsys

    cache = caching.Cache
    if not all(hasattr(cache, a) for a in ("_load_overload", "_guard_against_spurious_io_errors")):
        return

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    cache.load_overload = load_overload


_load_without_refresh()

F = TypeVar("F", bound=Callable[..., Any])

_KERNEL_PACKAGES = ("base", "link", "plant", "tracking", "runtime", "hytrack")


_IMPORTS_NUMBA = re.compile(rb"^[ \t]*(?:import|from)[ \t]+numba\b", re.MULTILINE)


def _defines_kernels(text: bytes) -> bool:
    return b"@kernel" in text or (b"numba" in text and _IMPORTS_NUMBA.search(text) is not None)


def _imported(text: bytes) -> list[str]:
    """The modules a source imports (lazily too), and for ``from X import n`` also ``X.n``,
    which is a module when ``n`` is one (names that are no module are looked up in vain)."""
    names: list[str] = []
    lines = iter(text.splitlines())
    for line in lines:
        line = line.lstrip()
        if not line.startswith((b"import ", b"from ")):
            continue
        words = line.split()
        if len(words) > 1 and words[0] == b"import":
            names += [w.strip(b",").decode() for w in words[1:]]
        elif len(words) > 3 and words[0] == b"from" and words[2] == b"import":
            module, rest = words[1].decode(), b" ".join(words[3:])
            if rest.startswith(b"(") and b")" not in rest:
                for more in lines:
                    rest += b" " + more
                    if b")" in more:
                        break
            names.append(module)
            names += [f"{module}.{n.decode()}" for n in re.findall(rb"\w+", rest)]
    return names


def kernel_sources(root: Path) -> dict[str, bytes]:
    """The files of the kernel packages under ``root`` that the compiled code depends on (module
    notes: the compile cache), by path relative to ``root``."""
    files = {
        path.relative_to(root).as_posix(): path.read_bytes()
        for package in _KERNEL_PACKAGES
        for path in (root / package).rglob("*.py")
    }

    def module_files(name: str) -> Iterator[str]:  # the module's file, and its packages'
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            stem = "/".join(parts[:i])
            for candidate in (f"{stem}.py", f"{stem}/__init__.py"):
                if candidate in files:
                    yield candidate

    todo = [rel for rel, text in files.items() if _defines_kernels(text)]
    needed, looked_up = set(todo), set[str]()
    while todo:
        for name in set(_imported(files[todo.pop()])) - looked_up:
            looked_up.add(name)
            for rel in module_files(name):
                if rel not in needed:
                    needed.add(rel)
                    todo.append(rel)
    return {rel: files[rel] for rel in sorted(needed)}


def _source_digest() -> str:
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256(numba.__version__.encode())
    for rel, text in kernel_sources(root).items():
        digest.update(rel.encode())
        digest.update(text)
    return digest.hexdigest()[:16]


def _configure_cache() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    numba.config.CACHE_DIR = str(base / "hytrack" / f"numba-{_source_digest()}")


_configure_cache()


def cached(compiled: Any) -> bool | None:
    """Whether numba's disk cache holds an index of the kernel ``compiled`` (a first run
    compiles it), None where this numba does not tell."""
    try:
        return os.path.exists(compiled._cache._cache_file._index_path)
    except AttributeError:
        return None


COMPILING_NOTICE = (  # shown once per checkout and source change
    "hytrack: compiling the math kernels into numba's cache: the first run of this checkout"
    " takes about a minute, the next ones start in under a second"
)
"""What a command says before it compiles on a cold cache."""


def kernel(fn: F) -> F:
    """Compile ``fn`` as a math kernel (nopython mode, cached, no fastmath, IEEE division)."""
    compiled = numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")(fn)
    return compiled  # type: ignore[no-any-return]
