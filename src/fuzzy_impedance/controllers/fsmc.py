"""The robust term of the fuzzy sliding-mode impedance controller (equations 7-8).

``K_fz = K_v u_fz(sat(s / phi))`` per task direction, where ``u_fz`` is the
one-input Takagi-Sugeno system of Table 1 (input centres drawn towards the
origin, output centres pushed to the extremes: slope above 1 near ``s = 0``,
below 1 near the edge of the boundary layer; Figure 2). The plain
boundary-layer sliding-mode term of equation (8), ``K_v sat(s / phi)``, is the
comparison baseline ``smc-bl``.
"""

from __future__ import annotations

import numba as nb

from ..fuzzy import ts1_flat, ts1_kernel
from .._jit import JIT

ROBUST_NONE = 0
ROBUST_FUZZY = 1
ROBUST_BOUNDARY_LAYER = 2


@nb.njit(**JIT)
def sat(x):
    """Saturation: ``x`` clipped to [-1, 1]."""
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


@nb.njit(**JIT)
def robust_term_kernel(mode, s, phi, Kv, cores, centres, mu_ws, k_out):
    """Robust term ``K_fz`` (N, task frame) from the sliding variable ``s`` (m/s).

    Parameters
    ----------
    mode : int
        ``ROBUST_NONE`` (zero), ``ROBUST_FUZZY`` (equation 7 with Table 1) or
        ``ROBUST_BOUNDARY_LAYER`` (equation 8).
    s : (3,) float64
        Sliding variable, m/s.
    phi : (3,) float64
        Boundary-layer thickness, m/s.
    Kv : (3,) float64
        Gains, N.
    cores, centres : float64 arrays
        Compiled Table 1 system (input partition cores, output singletons),
        normalised to [-1, 1].
    mu_ws : float64 array
        Scratch for the memberships.
    k_out : (3,) float64
        Output ``K_fz``, N.
    """
    for i in range(3):
        if mode == ROBUST_NONE:
            k_out[i] = 0.0
        elif mode == ROBUST_FUZZY:
            # sat(s/phi) is the normalised input: input scale 1, output scale 1
            k_out[i] = Kv[i] * ts1_kernel(cores, centres, 1.0, 1.0, sat(s[i] / phi[i]), mu_ws)
        else:
            k_out[i] = Kv[i] * sat(s[i] / phi[i])


@nb.njit(inline="always", **JIT)
def robust_term_1(mode, s, phi, Kv, fz, o_cores, o_centres, n):
    """One direction of :func:`robust_term_kernel` (scalars), Table 1 read from ``fz``.

    ``fz[o_cores:o_cores + 2 n]`` holds the partition cores and
    ``fz[o_centres:o_centres + n]`` the singletons (flat layout of
    :func:`~fuzzy_impedance.fuzzy.ts1_flat`). Returns ``K_fz`` for this direction, N.
    Inlined into the caller (see the note in :mod:`.base`).
    """
    x = sat(s / phi)
    # evaluated whatever the mode: the table is then read on one path only
    u = ts1_flat(fz, o_cores, o_centres, n, 1.0, 1.0, x)
    if mode == ROBUST_NONE:
        return 0.0
    if mode == ROBUST_FUZZY:
        return Kv * u
    return Kv * x
