"""The controllers, by name: each one a composition of blocks.

A controller is the impedance law of section 3.1 with one block in each of the
two open slots of Figure 1: an **outer loop** (reshapes the normal reference
from the force error) and a **robust term** (equations 7-8). An entry here
names the two builders; everything else (the CLI's choices, the scenario key
``controller.name``, ``reproduce``, ``robustness``, the docs) reads this table.

A builder takes the :class:`~fuzzy_impedance.controllers.controller.BuildContext`
of a scenario and returns the block's compiled parameters (and, for outer
loops, its initial state and its signals). ``docs/extending.md`` shows how to
add a controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import baselines, fac, fsmc


@dataclass(frozen=True)
class Composition:
    """One controller: a description and the builders of its two slot blocks."""

    description: str
    outer: Callable
    robust: Callable
    paper: bool = True  # one of the paper's controllers (section 4 comparison)


CONTROLLERS: dict[str, Composition] = {
    "impedance": Composition("uncompensated impedance control, equation (14)",
                             fac.build_none, fsmc.build_none),
    "fsmc": Composition("fuzzy sliding-mode inner loop only (Table 1)",
                        fac.build_none, fsmc.build_fuzzy),
    "fac": Composition("fuzzy adaptive outer loop only (Tables 2-3)",
                       fac.build_fac, fsmc.build_none),
    "fsmc+fac": Composition("the paper's integrated controller: FAC outer loop + fuzzy "
                            "sliding-mode inner loop", fac.build_fac, fsmc.build_fuzzy),
    "smc-bl": Composition("boundary-layer sliding mode (equation 8) + FAC outer loop",
                          fac.build_fac, fsmc.build_boundary_layer),
    # the literature's force-tracking baselines (docs/baselines.md): no robust term
    "impedance-pi": Composition("impedance control with an explicit PI force loop on the normal "
                                "reference (Seraji and Colbaugh 1997)", baselines.build_pi,
                                fsmc.build_none, paper=False),
    "seraji-adaptive": Composition("impedance control with an adaptive reference from the force "
                                   "error (Seraji and Colbaugh 1997)", baselines.build_seraji,
                                   fsmc.build_none, paper=False),
    "jung-adaptive": Composition("force-tracking impedance control, adaptive reference velocity "
                                 "(Jung, Hsia and Bonitz 2004)", baselines.build_jung,
                                 fsmc.build_none, paper=False),
    "lee-buss": Composition("force-tracking impedance control with variable target stiffness "
                            "(Lee and Buss 2008)", baselines.build_lee_buss, fsmc.build_none,
                            paper=False),
}
"""Controller name -> :class:`Composition`."""


def names(paper=None):
    """The registered controller names, in registry order (``paper=True``: only the paper's
    controllers, ``paper=False``: only the others)."""
    return [n for n, c in CONTROLLERS.items() if paper is None or c.paper == paper]


def get(name):
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}") from None
