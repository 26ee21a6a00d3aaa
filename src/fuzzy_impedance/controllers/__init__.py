"""Controllers of Figure 1: the impedance law, the FSMC robust term, the FAC outer loop.

* :mod:`.impedance` -- equations (2)-(6) and the joint-space law (14);
* :mod:`.fsmc` -- the robust term, equations (7)-(8), Table 1;
* :mod:`.fac` -- the fuzzy adaptive outer loop, equations (9)-(13), Tables 2-3;
* :mod:`.base` -- the wiring, :class:`Controller` and the controller names.
"""

from .base import CONTROLLERS, Controller, Gains, TaskGeometry, controller_step_kernel

__all__ = ["CONTROLLERS", "Controller", "Gains", "TaskGeometry", "controller_step_kernel"]
