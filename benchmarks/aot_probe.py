"""Could the pair load its kernels without numba? A measured probe of ahead-of-time compilation.

Every command's start-up carries numba: its import (about 0.3 s here) and its first kernel
load (0.25 s: it installs its typing and lowering registries even to load cached code), most
of what keeps ``hytrack fly`` from arming within 1 s (issue 11). ``numba.pycc`` (deprecated,
still in numba 0.68) compiles kernels into an ordinary extension module. This probe compiles
the controller's fused step (:func:`tracking.flat.controller_step_into`, the Section IV
law with its compensation, as the controller process calls it) into one, in a temporary
folder, then prints what it would change, from fresh interpreters:

* the build time;
* importing the module: its time, and whether numba was imported;
* steps from the Section V start and from 200 seeded random states (position, velocity,
  attitude and rate errors), compared bit for bit with the JIT kernel's;
* the time per call, the module's against the JIT kernel's.

    .venv/bin/python benchmarks/aot_probe.py

Nothing of the project uses such a module yet: this measures the way, it does not take it.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
from numba.pycc import CC

from runtime.config import build
from tracking import flat
from tracking.core import NO_COMMANDS_IN_FLIGHT, hover_wrench
from tracking.estimator import NO_ESTIMATE, estimate_array
from tracking.gains import gains_vector

MODULE = "hytrack_aot_probe"

_CALL = """
import pickle, struct, sys, time
sys.path.insert(0, {folder!r})
t0 = time.perf_counter()
import numpy
t1 = time.perf_counter()
import {module} as aot
t2 = time.perf_counter()
cases = pickle.load(open({inputs!r}, "rb"))
bits = lambda r: [struct.pack("<d", x) for x in (r[0], *r[1], *r[2])]
same = all(bits(aot.controller_step_into(*a)) == bits(e) for a, e in cases)
args = cases[0][0]
n = 5000
t3 = time.perf_counter()
for _ in range(n):
    aot.controller_step_into(*args)
per_call = (time.perf_counter() - t3) / n
print(t1 - t0, t2 - t1, "numba" in sys.modules, same, per_call)
"""


def main() -> None:
    config = build({})
    ic = config.initial
    args = (
        ic.p_w, ic.v_w, ic.q_wb, ic.omega_b, config.reference.kind, config.reference.coeffs(),
        0.0, (1.0, 0.0, 0.0, 0.0), False, float(ic.h), gains_vector(config.tracker.gains),
        0.0, 0.0, NO_COMMANDS_IN_FLIGHT, hover_wrench(config.tracker),
        estimate_array(NO_ESTIMATE), estimate_array(),
    )  # fmt: skip
    cases = [(args, flat.controller_step_into(*args))]
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        state = (
            tuple(rng.normal(0.0, 2.0, 3)), tuple(rng.normal(0.0, 2.0, 3)), tuple(q),
            tuple(rng.normal(0.0, 3.0, 3)),
        )  # fmt: skip
        varied = (*state, *args[4:6], float(rng.uniform(0, 20)), *args[7:])
        cases.append((varied, flat.controller_step_into(*varied)))
    signature = flat.controller_step_into.signatures[0]
    returns = flat.controller_step_into.overloads[signature].signature.return_type
    n = 5000
    t = time.perf_counter()
    for _ in range(n):
        flat.controller_step_into(*args)
    jit_per_call = (time.perf_counter() - t) / n

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cc = CC(MODULE)
        cc.output_dir = str(folder)
        cc.target_cpu = "host"
        cc.export("controller_step_into", returns(*signature))(flat.controller_step_into.py_func)
        t = time.perf_counter()
        cc.compile()
        built_s = time.perf_counter() - t
        inputs = folder / "inputs.pkl"
        inputs.write_bytes(pickle.dumps(cases))
        probe = textwrap.dedent(_CALL).format(folder=str(folder), module=MODULE, inputs=str(inputs))
        out = subprocess.run(
            [sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd=tmp
        ).stdout.split()
    numpy_s, import_s, numba_loaded, same, aot_per_call = (
        float(out[0]), float(out[1]), out[2] == "True", out[3] == "True", float(out[4]),
    )  # fmt: skip
    print("ahead-of-time compiled tracking.flat.controller_step_into (numba.pycc)")
    print(f"  built in           {built_s:.1f} s")
    print(f"  imported in        {import_s * 1e3:.1f} ms (after numpy, {numpy_s * 1e3:.0f} ms)")
    print(f"  numba imported     {'yes' if numba_loaded else 'no'}")
    verdict = "bit for bit" if same else "DIFFERENT from"
    print(f"  {len(cases)} steps          {verdict} the JIT kernel's")
    print(f"  per call           {aot_per_call * 1e6:.2f} us (JIT: {jit_per_call * 1e6:.2f} us)")


if __name__ == "__main__":
    main()
