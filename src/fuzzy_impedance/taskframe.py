"""Task frame attached to the contact surface (paper, section 2).

``x1`` is along the surface normal, pointing *into* the surface (the direction
in which the robot presses: force controlled), ``x2`` along the path
(position controlled), ``x3 = x1 x x2`` completes a right-handed frame
(position controlled). A task-frame vector is ``R @ v_base`` with the rows of
``R`` being ``x1, x2, x3``.

The normal is either *known* (the true surface normal is given to the
controller) or *estimated* from the force sensor knowing the friction
coefficient ``mu``, as in section 2 of the paper: the measured force the tip
exerts on the surface is ``F = f_n (n_in + mu_eff t)`` with ``t`` the unit
sliding direction, so it leans from the inward normal ``n_in`` towards the
motion by ``atan(mu_eff)``; rotating ``F`` back by that angle in the plane of
``F`` and the tip velocity recovers ``n_in`` exactly.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from ._jit import JIT

KNOWN = 0
ESTIMATED = 1
NORMAL_MODES = {"known": KNOWN, "estimated": ESTIMATED}


@nb.njit(**JIT)
def task_frame_rows(n0, n1, n2, d0, d1, d2):
    """Scalar core of :func:`task_frame_kernel`: ``R`` row-major as a 9-tuple."""
    dn = d0 * n0 + d1 * n1 + d2 * n2
    a0 = d0 - dn * n0
    a1 = d1 - dn * n1
    a2 = d2 - dn * n2
    na = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    a0 /= na
    a1 /= na
    a2 /= na
    return (n0, n1, n2,
            a0, a1, a2,
            n1 * a2 - n2 * a1, n2 * a0 - n0 * a2, n0 * a1 - n1 * a0)


@nb.njit(**JIT)
def task_frame_kernel(n_in, path_dir, R_out):
    """Rotation base -> task frame from the inward normal and the path direction.

    Parameters
    ----------
    n_in : (3,) float64
        Unit normal pointing into the surface (becomes ``x1``).
    path_dir : (3,) float64
        Planned path direction; its component normal to ``n_in`` becomes ``x2``.
    R_out : (3, 3) float64
        Output, rows ``x1, x2, x3`` in base coordinates.
    """
    R = task_frame_rows(n_in[0], n_in[1], n_in[2], path_dir[0], path_dir[1], path_dir[2])
    R_out[0, 0] = R[0]
    R_out[0, 1] = R[1]
    R_out[0, 2] = R[2]
    R_out[1, 0] = R[3]
    R_out[1, 1] = R[4]
    R_out[1, 2] = R[5]
    R_out[2, 0] = R[6]
    R_out[2, 1] = R[7]
    R_out[2, 2] = R[8]


@nb.njit(inline="always", **JIT)
def estimate_normal_scalar(f0, f1, f2, v0, v1, v2, mu, v_eps, f_min, p0, p1, p2):
    """Scalar core of :func:`estimate_normal_kernel`: the new estimate as a 3-tuple.

    ``f`` the measured force, ``v`` the tip velocity, ``p`` the previous
    estimate (returned unchanged below ``f_min``). Inlined into the caller.
    """
    fm = np.sqrt(f0 ** 2 + f1 ** 2 + f2 ** 2)
    if fm < f_min:
        return p0, p1, p2
    u0 = f0 / fm
    u1 = f1 / fm
    u2 = f2 / fm
    vu = v0 * u0 + v1 * u1 + v2 * u2
    w0 = v0 - vu * u0
    w1 = v1 - vu * u1
    w2 = v2 - vu * u2
    wn = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if wn > 0.0 and mu > 0.0:
        # the sliding speed |v_t| from |w| = |v_t| / sqrt(1 + mu_eff^2), with
        # mu_eff = mu |v_t| / sqrt(|v_t|^2 + v_eps^2): a quadratic in |v_t|^2
        ww = wn * wn
        e2 = v_eps * v_eps
        b = e2 - ww * (1.0 + mu * mu)
        vt2 = 0.5 * (-b + np.sqrt(b * b + 4.0 * ww * e2))
        mu_eff = mu * np.sqrt(vt2 / (vt2 + e2)) if vt2 + e2 > 0.0 else mu
        c = 1.0 / np.sqrt(1.0 + mu_eff * mu_eff)
        s = mu_eff * c
        n0 = c * u0 - s * w0 / wn
        n1 = c * u1 - s * w1 / wn
        n2 = c * u2 - s * w2 / wn
    else:
        n0 = u0
        n1 = u1
        n2 = u2
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    return n0 / nn, n1 / nn, n2 / nn


@nb.njit(**JIT)
def estimate_normal_kernel(f_meas, v, mu, v_eps, f_min, n_io):
    """Estimate the inward surface normal from the force sensor (paper, section 2).

    Parameters
    ----------
    f_meas : (3,) float64
        Force the tip exerts on the surface, base frame, N.
    v : (3,) float64
        Tip velocity, base frame, m/s.
    mu : float
        Known Coulomb friction coefficient.
    v_eps : float
        Known friction regularisation speed (m/s): the friction the sensor
        sees is ``mu |v_t| / sqrt(|v_t|^2 + v_eps^2)`` times ``f_n``.
    f_min : float
        Below this force magnitude (N) there is no usable measurement and the
        previous estimate is kept.
    n_io : (3,) float64
        In: previous estimate. Out: new estimate (unit, inward).
    """
    n0, n1, n2 = estimate_normal_scalar(f_meas[0], f_meas[1], f_meas[2], v[0], v[1], v[2],
                                        mu, v_eps, f_min, n_io[0], n_io[1], n_io[2])
    n_io[0] = n0
    n_io[1] = n1
    n_io[2] = n2


def task_frame(n_in, path_dir):
    """Python wrapper of :func:`task_frame_kernel`; returns ``R`` (3, 3)."""
    R = np.zeros((3, 3))
    task_frame_kernel(np.asarray(n_in, float), np.asarray(path_dir, float), R)
    return R


def estimate_normal(f_meas, v, mu, v_eps=1e-3, f_min=0.1, previous=(0.0, 0.0, -1.0)):
    """Python wrapper of :func:`estimate_normal_kernel`; returns the inward normal."""
    n = np.array(previous, dtype=float)
    estimate_normal_kernel(np.asarray(f_meas, float), np.asarray(v, float),
                           float(mu), float(v_eps), float(f_min), n)
    return n
