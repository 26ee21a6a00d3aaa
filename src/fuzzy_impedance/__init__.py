"""fuzzy-impedance: robust impedance force control of robot manipulators.

Fuzzy sliding-mode impedance control (inner loop) with a fuzzy adaptive
outer loop after Layne and Passino's FMRLC, simulated on a 3-DOF PUMA 560.
"""

__version__ = "0.1.0"
