"""Named scenarios: a reference and the defaults of the ``[initial]`` table.

``paper`` is Section V of the paper: the ellipse ``f_d`` with ``nu0 = 0.9 rad/s``,
``p(0) = pd(0) + [1, 0, 1]``, ``v(0) = 0``, ``q(0) = -q0(0)``, ``omega(0) = 0``, ``h(0) = 1``.
``q(0) = -q0(0)`` is the same attitude as the reference but the other point of the double
cover, so ``q1(0) = [-1, 0, 0, 0]`` lies in the jump set and the tracker jumps at ``t = 0``.

The others show the tracker on the remaining references, each from a start that a
continuous controller could not handle globally (upside down, spinning).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    reference: Mapping[str, Any]
    initial: Mapping[str, Any]
    """Defaults of ``[initial]``; ``p`` may be given as ``p_offset`` from ``pd(0)``."""


def at_rest(p_m: tuple[float, float, float]) -> Mapping[str, Any]:
    """The ``[initial]`` defaults of a start at rest at ``p_m`` [m]: level (``q = 1``), not
    turning, ``h = 1``."""
    return {
        "p": p_m,
        "v": (0.0, 0.0, 0.0),
        "q": (1.0, 0.0, 0.0, 0.0),
        "omega": (0.0, 0.0, 0.0),
        "h": 1,
    }


SCENARIOS: Mapping[str, Scenario] = MappingProxyType(
    {
        s.name: s
        for s in (
            Scenario(
                "paper",
                "Section V: ellipse reference, start 1 m off in x and z, q(0) = -q0(0)",
                {"kind": "paper_ellipse"},
                {
                    "p_offset": (1.0, 0.0, 1.0),
                    "v": (0.0, 0.0, 0.0),
                    "q": "-q0",
                    "omega": (0.0, 0.0, 0.0),
                    "h": 1,
                },
            ),
            Scenario(
                "hover",
                "hover at (0, 0, 1) m from upside down, spinning, 2 m away",
                {"kind": "hover"},
                {
                    "p": (2.0, -1.0, 0.0),
                    "v": (0.0, 0.0, 0.0),
                    "q": (0.0, 1.0, 0.0, 0.0),
                    "omega": (1.0, -2.0, 3.0),
                    "h": 1,
                },
            ),
            Scenario(
                "circle",
                "horizontal circle of 1 m radius at 1 m height, from rest at the origin",
                {"kind": "circle"},
                at_rest((0.0, 0.0, 0.0)),
            ),
            Scenario(
                "figure_eight",
                "horizontal figure eight at 1 m height, from rest at the origin",
                {"kind": "figure_eight"},
                at_rest((0.0, 0.0, 0.0)),
            ),
            Scenario(
                "line",
                "straight line at 0.5 m/s, from rest 1 m below and beside it",
                {"kind": "line"},
                at_rest((0.0, 1.0, 0.0)),
            ),
        )
    }
)
