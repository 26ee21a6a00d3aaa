"""Path planning: the desired tip trajectory and the desired normal force.

The path is a straight segment on the planned plane, ``p_d(t) = p_0 + L d
sigma(tau)``, with the quintic time law ``sigma = 10 tau^3 - 15 tau^4 + 6
tau^5`` over ``tau = (t - t_0) / T_p`` clipped to [0, 1] (zero velocity and
acceleration at both ends). The desired normal force ``f_d(t)`` is a
piecewise-linear breakpoint table (Figure 5a, reconstructed).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .environment import LINEAR, breakpoints_slope, breakpoints_value
from ._jit import JIT

# Packed path parameters
P_START = 0  # 3: start point p_0, base frame, m
P_DIR = 3  # 3: unit path direction d
P_LENGTH = 6  # L, m
P_T0 = 7  # start time t_0, s
P_DURATION = 8  # T_p, s
P_SIZE = 9

# Layout of the reference vector handed to a controller every period
R_POS = 0  # 3: desired tip position, base frame, m
R_VEL = 3  # 3: desired velocity, m/s
R_ACC = 6  # 3: desired acceleration, m/s^2
R_FORCE = 9  # desired normal force, N
R_FORCE_RATE = 10  # its time derivative, N/s
R_SIZE = 11


@nb.njit(**JIT)
def references_kernel(pp, f_times, f_values, t, refs_out):
    """Fill ``refs_out`` (``R_SIZE``) with the path and force references at ``t``."""
    T = pp[P_DURATION]
    tau = (t - pp[P_T0]) / T
    if tau <= 0.0:
        s = 0.0
        ds = 0.0
        dds = 0.0
    elif tau >= 1.0:
        s = 1.0
        ds = 0.0
        dds = 0.0
    else:
        t2 = tau * tau
        t3 = t2 * tau
        s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
        ds = 30.0 * t2 * (1.0 - tau) * (1.0 - tau) / T
        dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (T * T)
    L = pp[P_LENGTH]
    for i in range(3):
        d = pp[P_DIR + i]
        refs_out[R_POS + i] = pp[P_START + i] + L * s * d
        refs_out[R_VEL + i] = L * ds * d
        refs_out[R_ACC + i] = L * dds * d
    refs_out[R_FORCE] = breakpoints_value(f_times, f_values, LINEAR, t)
    refs_out[R_FORCE_RATE] = breakpoints_slope(f_times, f_values, t)


def references(pp, f_times, f_values, t):
    """Python wrapper of :func:`references_kernel`."""
    out = np.zeros(R_SIZE)
    references_kernel(pp, np.asarray(f_times, float), np.asarray(f_values, float), float(t), out)
    return out
