"""The impedance law of section 3.1 (equations 2-6) and its joint-space form (14).

Everything here works in the task frame (``x1`` normal into the surface,
``x2`` along the path, ``x3`` across it) with diagonal impedance matrices, so
each direction is a scalar law. The reference ``x_r`` is the desired position
``x_d`` along ``x2, x3``; along ``x1`` it is ``x_d`` placed from the planned
surface and the nominal stiffness (uncompensated / ``fsmc``) or the commanded
position ``x_c`` of the fuzzy adaptive outer loop (equation 12).
"""

from __future__ import annotations

import numba as nb
from .._jit import JIT


@nb.njit(**JIT)
def impedance_error_1(Md, Bd, Kd, x, xd, x_r, xd_r, xdd_r, f_e, int_f, int_e, int_de, held):
    """One direction of :func:`impedance_error_kernel` (scalars); returns ``(e, s, xdd_s)``.

    ``held`` is true for a direction whose reference is re-sampled every period.
    """
    e = x - x_r
    de = xd - xd_r
    e_damp = int_de if held else e
    return (e, de + (Bd * e_damp + int_f + Kd * int_e) / Md,
            xdd_r - (Bd * de + Kd * e + f_e) / Md)


@nb.njit(**JIT)
def impedance_error_kernel(Md, Bd, Kd, x, xd, x_r, xd_r, xdd_r, f_e, int_f, int_e, int_de, n_held,
                           e_out, s_out, xdd_s_out):
    """Sliding variable (3) and reference acceleration (time derivative of 6).

    With ``e = x - x_r`` (per direction, diagonal gains):

    * equation (3): ``s = de + Bd/Md e + 1/Md int(f_e) + Kd/Md int(e)``
    * equation (6): ``xd_s = xd - s``; its derivative, the acceleration the
      inverse-dynamics law (4) commands, is
      ``xdd_s = xdd_r - (Bd de + Kd e + f_e) / Md``.

    With a perfect model the closed loop is ``xdd = xdd_s``, i.e. the target
    impedance ``Md de' + Bd de + Kd e = -f_e`` (``sigma = 0`` of equation 2),
    and ``s`` stays constant: ``sigma = -Md ds/dt``.

    The first ``n_held`` directions have a reference that is re-sampled every
    period (the outer loop's ``x_c = x + u_FAC``, equation 12): there ``e``
    jumps and is not the integral of ``de``, so equation (3) is used with
    ``int(de)`` in place of ``e`` in its damping term. This keeps
    ``ds/dt = -sigma / Md`` exactly; with ``e`` itself the sliding surface
    would demand the undamped ``Md xdd = Kd u_FAC + Bd du_FAC/dt - f_e``.

    Parameters
    ----------
    Md, Bd, Kd : (3,) float64
        Diagonals of the desired inertia (kg), damping (N s/m), stiffness (N/m).
    x, xd : (3,) float64
        Tip position (m) and velocity (m/s), task frame.
    x_r, xd_r, xdd_r : (3,) float64
        Reference position, velocity, acceleration, task frame.
    f_e : (3,) float64
        Force exerted by the tip on the environment, task frame, N.
    int_f, int_e, int_de : (3,) float64
        Running integrals of ``f_e`` (N s), ``e`` (m s) and ``de`` (m).
    n_held : int
        Number of leading directions with a re-sampled reference (0 or 1).
    e_out, s_out, xdd_s_out : (3,) float64
        Outputs: ``e`` (m), ``s`` (m/s), ``xdd_s`` (m/s^2).
    """
    for i in range(3):
        e, s, xdd_s = impedance_error_1(Md[i], Bd[i], Kd[i], x[i], xd[i], x_r[i], xd_r[i],
                                        xdd_r[i], f_e[i], int_f[i], int_e[i], int_de[i],
                                        i < n_held)
        e_out[i] = e
        s_out[i] = s
        xdd_s_out[i] = xdd_s


@nb.njit(**JIT)
def inverse_dynamics_torque(H11, H22, H33, g, J, R, xdd_s, jdot_qd, f_task):
    """Scalar core of :func:`inverse_dynamics_torque_kernel`; returns ``tau`` (3-tuple).

    ``H11, H22, H33`` the diagonal of the nominal inertia; ``g``, ``xdd_s``,
    ``jdot_qd``, ``f_task`` 3-tuples; ``J`` and ``R`` row-major 9-tuples.
    """
    # base-frame acceleration demand a = R^T xdd_s - Jdot qd, and force R^T f_task
    a0 = R[0] * xdd_s[0] + R[3] * xdd_s[1] + R[6] * xdd_s[2] - jdot_qd[0]
    a1 = R[1] * xdd_s[0] + R[4] * xdd_s[1] + R[7] * xdd_s[2] - jdot_qd[1]
    a2 = R[2] * xdd_s[0] + R[5] * xdd_s[1] + R[8] * xdd_s[2] - jdot_qd[2]
    f0 = R[0] * f_task[0] + R[3] * f_task[1] + R[6] * f_task[2]
    f1 = R[1] * f_task[0] + R[4] * f_task[1] + R[7] * f_task[2]
    f2 = R[2] * f_task[0] + R[5] * f_task[1] + R[8] * f_task[2]
    # qdd_s = J^-1 a by Cramer's rule (3x3)
    c00 = J[4] * J[8] - J[5] * J[7]
    c01 = J[5] * J[6] - J[3] * J[8]
    c02 = J[3] * J[7] - J[4] * J[6]
    det = J[0] * c00 + J[1] * c01 + J[2] * c02
    c10 = J[2] * J[7] - J[1] * J[8]
    c11 = J[0] * J[8] - J[2] * J[6]
    c12 = J[1] * J[6] - J[0] * J[7]
    c20 = J[1] * J[5] - J[2] * J[4]
    c21 = J[2] * J[3] - J[0] * J[5]
    c22 = J[0] * J[4] - J[1] * J[3]
    qdd0 = (c00 * a0 + c10 * a1 + c20 * a2) / det
    qdd1 = (c01 * a0 + c11 * a1 + c21 * a2) / det
    qdd2 = (c02 * a0 + c12 * a1 + c22 * a2) / det
    return (H11 * qdd0 + g[0] + J[0] * f0 + J[3] * f1 + J[6] * f2,
            H22 * qdd1 + g[1] + J[1] * f0 + J[4] * f1 + J[7] * f2,
            H33 * qdd2 + g[2] + J[2] * f0 + J[5] * f1 + J[8] * f2)


@nb.njit(**JIT)
def inverse_dynamics_torque_kernel(H, g, J, R, xdd_s, jdot_qd, f_task, tmp3a, tmp3b, tau_out):
    """Joint torques of the inverse-dynamics law (4)-(5) in its simulation form (14).

    ``tau = diag(H_hat) qdd_s + g_hat + J^T R^T f_task`` with
    ``qdd_s = J^-1 (R^T xdd_s - Jdot qd)``: only the diagonal of the nominal
    joint-space inertia and the nominal gravity are modelled, as in section 4
    of the paper (Coriolis and friction are left to the robust term).
    ``f_task = f_e - K_fz`` carries the force feed-forward of (4) and the
    robust term (7), mapped to the joints by the transposed Jacobian.

    Parameters
    ----------
    H : (3, 3) float64
        Nominal joint-space inertia (only its diagonal is used), kg m^2.
    g : (3,) float64
        Nominal gravity torque, N m.
    J : (3, 3) float64
        Nominal translational Jacobian, base frame, m/rad.
    R : (3, 3) float64
        Base -> task rotation (rows ``x1, x2, x3``).
    xdd_s : (3,) float64
        Reference acceleration, task frame, m/s^2.
    jdot_qd : (3,) float64
        ``Jdot qd``, base frame, m/s^2.
    f_task : (3,) float64
        Task-frame force to apply through ``J^T``, N.
    tmp3a, tmp3b : (3,) float64
        Scratch.
    tau_out : (3,) float64
        Output joint torques, N m.
    """
    tau = inverse_dynamics_torque(
        H[0, 0], H[1, 1], H[2, 2], (g[0], g[1], g[2]),
        (J[0, 0], J[0, 1], J[0, 2], J[1, 0], J[1, 1], J[1, 2], J[2, 0], J[2, 1], J[2, 2]),
        (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2]),
        (xdd_s[0], xdd_s[1], xdd_s[2]), (jdot_qd[0], jdot_qd[1], jdot_qd[2]),
        (f_task[0], f_task[1], f_task[2]))
    tau_out[0] = tau[0]
    tau_out[1] = tau[1]
    tau_out[2] = tau[2]
