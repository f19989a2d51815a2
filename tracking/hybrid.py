"""The hybrid logic of eq. (13): flow set, jump set, jump map, with ``delta`` in ``(0, 4k)``.

    C = {V2(h) - min_h' V2(h') <= delta}   flow (13c)
    D = {V2(h) - min_h' V2(h') >= delta}   jump (13e), to the minimizing h (13d)

The choice at a jump (docs/paper.md, "The choice at a jump")
-------------------------------------------------------------
In the paper's proof ``omega1`` is a state that a jump leaves alone. On the vehicle
``omega`` is continuous and ``omega1* `` carries the factor ``h``, so ``omega1`` computed
from the vehicle changes when ``h`` flips. Two rules are implemented:

* **paper** (rule A, the default): the abstract form. With ``omega1`` held, the ``h``-difference
  of ``V2`` is ``V2(h) - V2(-h) = -4 k h eta1``, so the gap is ``max(0, -4 k h eta1)`` and the
  tracker jumps when ``h eta1 <= -delta / (4k)``. Promise: at a jump ``h eta1`` goes from
  ``<= -delta/(4k)`` to ``>= +delta/(4k)``, and ``V1`` drops by ``4k |eta1| >= delta``. The
  physical ``V2`` may rise at a jump (``omega1*`` changes sign).
* **measured** (rule B): ``V2`` is evaluated for both ``h`` from the measured state, each with
  its own ``omega1``. Promise: the physical ``V2`` drops by at least ``delta`` at every jump, so
  with ``V2`` non-increasing along flows the number of jumps is finite. Measured on the paper's
  scenario it fires bursts of jumps in the first fraction of a second when ``K >= 2``.

Rule A is the default because it jumps rarely (once at the Section V start) and its promise
is the paper's own; both rules report the gap they compared with ``delta``.

In both rules a jump (gap >= ``delta > 0``) means the other value of ``h`` is the minimizer,
so the jump map (13d) is ``h -> -h``. Jumping takes priority on the common boundary of C and D.

Baselines (``tracker.kind``)
----------------------------
The paper argues its hysteresis against two alternatives that use the same backstepping
(eqs. (6)-(12), (14)) and differ only in how ``h`` moves; :func:`next_h` flies them on the same
loop, logs and review:

* ``continuous``: ``h`` stays at its initial value. The law is then a continuous quaternion
  feedback, which *unwinds*: from ``q1 = -1`` with ``h = +1`` (the Section V start) it turns the
  vehicle a full revolution towards ``q1 = +1``, the same attitude.
* ``discontinuous``: ``h = sign(eta1)`` (``+1`` at 0) at every step, the hysteresis-free
  switch: no unwinding, but near ``eta1 = 0`` every measurement error can flip ``h`` (chatter).

A change of ``h`` is reported as a jump (``jumped``) in every kind: for ``discontinuous`` it is
a switch of the sign rule, not a jump of (13).
"""

from __future__ import annotations

from base._jit import kernel
from tracking.gains import CONTROLLER_CONTINUOUS, CONTROLLER_DISCONTINUOUS, JUMP_RULE_PAPER


@kernel
def jump_gap(rule: int, h: float, eta1: float, V2_plus: float, V2_minus: float, k: float) -> float:
    """``V2(h) - min_h' V2(h')`` under the chosen rule (module notes)."""
    if rule == JUMP_RULE_PAPER:
        return max(0.0, -4.0 * k * h * eta1)
    own = V2_plus if h > 0.0 else V2_minus
    return own - min(V2_plus, V2_minus)


@kernel
def in_jump_set(gap: float, delta: float) -> bool:
    """``(ς, h) ∈ D`` of (13e)."""
    return gap >= delta


@kernel
def next_h(kind: int, h_prev: float, eta1: float, hybrid_jump: bool) -> tuple[float, bool]:
    """``(h, changed)`` after a step of the controller ``kind`` (module notes, baselines):
    the jump map (13d) when the hybrid logic's ``hybrid_jump``; ``h`` kept (continuous);
    ``sign(eta1)`` (discontinuous)."""
    if kind == CONTROLLER_CONTINUOUS:
        return h_prev, False
    if kind == CONTROLLER_DISCONTINUOUS:
        h = 1.0 if eta1 >= 0.0 else -1.0
        return h, h != h_prev
    return (-h_prev, True) if hybrid_jump else (h_prev, False)
