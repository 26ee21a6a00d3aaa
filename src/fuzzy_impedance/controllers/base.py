"""The controller of Figure 1, wired: task frame, outer loop, impedance law, robust term.

One compiled step serves every controller of the package; which blocks are
active is data (``C_ROBUST``, ``C_FAC``):

============  ==========================  =====================
name          inner robust term (7)-(8)   outer loop (9)-(13)
============  ==========================  =====================
impedance     none (uncompensated, 14)    none
fsmc          fuzzy, Table 1              none
fac           none                        FMRLC
fsmc+fac      fuzzy, Table 1              FMRLC (the paper's)
smc-bl        boundary layer, ``sat``     FMRLC
============  ==========================  =====================

:class:`Controller` is the deployable object: gains and state, ``reset()``,
and ``step(t, q, qd, f_meas, refs) -> tau``, one call per control period.

The step is :func:`controller_core` (scalars and tuples in, torques out); its
entry points are :func:`controller_step_kernel` (separate arrays),
:func:`controller_step_packed` (the one buffer of :class:`Controller`) and the
simulator's loop, which calls the core directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .. import robot as rb
from ..taskframe import ESTIMATED, NORMAL_MODES, estimate_normal_scalar, task_frame_rows
from ..trajectory import R_ACC, R_FORCE, R_FORCE_RATE, R_POS, R_SIZE, R_VEL
from .fac import SECOND_INPUTS, fac_step_flat
from .fsmc import ROBUST_BOUNDARY_LAYER, ROBUST_FUZZY, ROBUST_NONE, robust_term_1
from .impedance import impedance_error_1, inverse_dynamics_torque
from .._jit import JIT

CONTROLLERS = {
    "impedance": (ROBUST_NONE, False),
    "fsmc": (ROBUST_FUZZY, False),
    "fac": (ROBUST_NONE, True),
    "fsmc+fac": (ROBUST_FUZZY, True),
    "smc-bl": (ROBUST_BOUNDARY_LAYER, True),
}
"""Controller name -> (robust term, outer loop on)."""

# ---- packed gains and geometry (cp) -------------------------------------------------
C_MD = 0  # 3 desired inertia, kg
C_BD = 3  # 3 desired damping, N s/m
C_KD = 6  # 3 desired stiffness, N/m
C_PHI = 9  # 3 boundary layer, m/s
C_KV = 12  # 3 robust gains, N
C_ROBUST = 15  # ROBUST_* mode
C_FAC = 16  # 1 = outer loop on
C_NORMAL_MODE = 17  # KNOWN / ESTIMATED
C_MU = 18  # friction coefficient known to the normal estimator
C_VEPS = 19  # friction regularisation speed known to the estimator, m/s
C_FMIN = 20  # force magnitude below which the normal estimate is held, N
C_KNOM = 21  # nominal (planned) environment stiffness, N/m
C_T = 22  # control period, s
C_PLAN_N = 23  # 3 planned surface outward normal
C_PATH_D = 26  # 3 path direction
C_TRUE_N = 29  # 3 true surface outward normal (used in the "known" mode)
C_SECOND = 32  # FAC second input: difference / area
C_INV_SCALES = 33  # 3 inverse model [in1, in2, out]
C_FLC_SCALES = 36  # 3 FLC [in1, in2, out]
C_CONJ_MIN = 39  # 1 = min conjunction, 0 = product
C_SIZE = 40

# ---- packed fuzzy systems (fz): header then data ------------------------------------
F_NS, F_OS_CORES, F_OS_CENT = 0, 1, 2  # Table 1: labels, offsets
F_NI1, F_NI2, F_OI_C1, F_OI_C2, F_OI_CENT = 3, 4, 5, 6, 7  # Table 2
F_NL1, F_NL2, F_OL_C1, F_OL_C2 = 8, 9, 10, 11  # Table 3 antecedents
F_HEADER = 12

# ---- state (cs) ----------------------------------------------------------------------
S_INT_F = 0  # 3 integral of f_e, N s
S_INT_E = 3  # 3 integral of the position error, m s
S_NORMAL = 6  # 3 inward normal estimate
S_UFAC = 9  # FAC output u_FAC, m
S_EF_PREV = 10  # e_f(kT - T), N
S_HAS_PREV = 11  # 1 after the first step
S_P = 12  # last learning increment p(kT)
S_S = 13  # 3 sliding variable, m/s
S_KFZ = 16  # 3 robust term K_fz, N
S_E = 19  # 3 task-frame position error x - x_r, m
S_FN = 22  # measured normal force f_n, N
S_FD = 23  # desired normal force f_d, N
S_INT_DE = 24  # 3 integral of the velocity error, m (used along a re-sampled reference)
S_CENTRES = 27  # n_l1 * n_l2 FLC centres C_ij, then the same number of previous activations



def _state_size(n_flc):
    return S_CENTRES + 2 * n_flc


# Implementation note. Every callee of controller_core is inlined, by numba
# (``inline="always"``: the fuzzy look-ups, the FAC step, the robust term, the normal
# estimate) or by LLVM (the small scalar helpers). A call left in the function would
# keep an exception-propagation exit, and numba's reference-count pruning then fails
# for every array argument: two atomic operations per array per step. For the same
# reason each array's last use is unconditional (robust_term_1 evaluates Table 1 in
# every mode). The core itself is inlined into its callers (the three entry points),
# which saves passing ~40 scalars per step. Check: the callers' inspect_llvm() has no
# NRT_incref / NRT_decref left but at their entry and exit.
@nb.njit(inline="always", **JIT)
def controller_core(cp, rp, fz, cs, q, qd, f_meas, refs, kin):
    """One control period on scalars: the arithmetic of :func:`controller_step_kernel`.

    Parameters
    ----------
    cp, rp, fz, cs : float64 arrays
        As in :func:`controller_step_kernel` (``cs`` updated in place).
    q, qd, f_meas : 3-tuples of float
        Measured joint positions (rad), velocities (rad/s) and force (N).
    refs : (R_SIZE,) float64
        Path and force references.
    kin : tuple
        The nominal model's tip kinematics at ``(q, qd)``:
        ``robot.tip_state(rp, *q, *qd)`` (``trig, tip vectors, J, tip velocity``).

    Returns
    -------
    3-tuple of float
        Joint torques, N m.
    """
    trig, tv, J, v = kin
    # the two dynamic terms equation (14) keeps (diagonal inertia, gravity) and Jdot qd
    phi = rb.basis_values(trig[2], trig[3], trig[4], trig[5])
    h11, h22, h33 = rb.mass_diagonal(rp, phi)
    g = rb.gravity_torque(rp, trig, phi)
    jdq = rb.jdot_qd(rp, trig, qd[0], qd[1], qd[2])
    p0, p1, p2 = tv[0], tv[1], tv[2]
    v0, v1, v2 = v
    f0, f1, f2 = f_meas

    # task frame (section 2): x1 = inward normal, known or estimated from the force
    if int(cp[C_NORMAL_MODE]) == ESTIMATED:
        n0, n1, n2 = estimate_normal_scalar(f0, f1, f2, v0, v1, v2, cp[C_MU], cp[C_VEPS],
                                            cp[C_FMIN], cs[S_NORMAL], cs[S_NORMAL + 1],
                                            cs[S_NORMAL + 2])
    else:
        n0 = -cp[C_TRUE_N]
        n1 = -cp[C_TRUE_N + 1]
        n2 = -cp[C_TRUE_N + 2]
    cs[S_NORMAL] = n0
    cs[S_NORMAL + 1] = n1
    cs[S_NORMAL + 2] = n2
    R = task_frame_rows(n0, n1, n2, cp[C_PATH_D], cp[C_PATH_D + 1], cp[C_PATH_D + 2])

    # references: the path on the planned plane, pressed in along the planned normal by
    # f_d (1/k_nominal + 1/Kd1) so that the nominal surface would give exactly f_d
    depth = 1.0 / cp[C_KNOM] + 1.0 / cp[C_KD]
    fd = refs[R_FORCE]
    fdr = refs[R_FORCE_RATE]
    pr0 = refs[R_POS] - cp[C_PLAN_N] * fd * depth
    pr1 = refs[R_POS + 1] - cp[C_PLAN_N + 1] * fd * depth
    pr2 = refs[R_POS + 2] - cp[C_PLAN_N + 2] * fd * depth
    vr0 = refs[R_VEL] - cp[C_PLAN_N] * fdr * depth
    vr1 = refs[R_VEL + 1] - cp[C_PLAN_N + 1] * fdr * depth
    vr2 = refs[R_VEL + 2] - cp[C_PLAN_N + 2] * fdr * depth
    x = (R[0] * p0 + R[1] * p1 + R[2] * p2,
         R[3] * p0 + R[4] * p1 + R[5] * p2,
         R[6] * p0 + R[7] * p1 + R[8] * p2)
    xd = (R[0] * v0 + R[1] * v1 + R[2] * v2,
          R[3] * v0 + R[4] * v1 + R[5] * v2,
          R[6] * v0 + R[7] * v1 + R[8] * v2)
    fe = (R[0] * f0 + R[1] * f1 + R[2] * f2,
          R[3] * f0 + R[4] * f1 + R[5] * f2,
          R[6] * f0 + R[7] * f1 + R[8] * f2)
    # x1 takes the pressed-in reference; x2, x3 the path itself
    xr0 = R[0] * pr0 + R[1] * pr1 + R[2] * pr2
    xdr0 = R[0] * vr0 + R[1] * vr1 + R[2] * vr2
    a0, a1, a2 = refs[R_POS], refs[R_POS + 1], refs[R_POS + 2]
    xr1 = R[3] * a0 + R[4] * a1 + R[5] * a2
    xr2 = R[6] * a0 + R[7] * a1 + R[8] * a2
    a0, a1, a2 = refs[R_VEL], refs[R_VEL + 1], refs[R_VEL + 2]
    xdr1 = R[3] * a0 + R[4] * a1 + R[5] * a2
    xdr2 = R[6] * a0 + R[7] * a1 + R[8] * a2
    a0, a1, a2 = refs[R_ACC], refs[R_ACC + 1], refs[R_ACC + 2]
    xddr0 = R[0] * a0 + R[1] * a1 + R[2] * a2
    xddr1 = R[3] * a0 + R[4] * a1 + R[5] * a2
    xddr2 = R[6] * a0 + R[7] * a1 + R[8] * a2
    cs[S_FN] = fe[0]
    cs[S_FD] = fd

    # outer loop (section 3.2): x_c = x + u_FAC along x1 (12), held over the period
    fac = cp[C_FAC] > 0.0
    if fac:
        nl2 = int(fz[F_NL2])
        nl = int(fz[F_NL1]) * nl2
        e_f = fd - fe[0]
        u, pch = fac_step_flat(
            e_f, cs[S_EF_PREV], cs[S_HAS_PREV] > 0.0, int(cp[C_SECOND]), cp[C_T],
            fz, int(fz[F_OI_C1]), int(fz[F_OI_C2]), int(fz[F_OI_CENT]), int(fz[F_NI1]),
            int(fz[F_NI2]), (cp[C_INV_SCALES], cp[C_INV_SCALES + 1], cp[C_INV_SCALES + 2]),
            int(fz[F_OL_C1]), int(fz[F_OL_C2]), int(fz[F_NL1]), nl2,
            (cp[C_FLC_SCALES], cp[C_FLC_SCALES + 1], cp[C_FLC_SCALES + 2]),
            int(cp[C_CONJ_MIN]), cs, S_CENTRES, S_CENTRES + nl)
        cs[S_UFAC] = u
        cs[S_P] = pch
        cs[S_EF_PREV] = e_f
        cs[S_HAS_PREV] = 1.0
        xr0 = x[0] + u
        xdr0 = 0.0
        xddr0 = 0.0

    # inner loop (section 3.1): integrals of (3), sliding variable, reference acceleration
    T = cp[C_T]
    cs[S_INT_F] += fe[0] * T
    cs[S_INT_F + 1] += fe[1] * T
    cs[S_INT_F + 2] += fe[2] * T
    cs[S_INT_E] += (x[0] - xr0) * T
    cs[S_INT_E + 1] += (x[1] - xr1) * T
    cs[S_INT_E + 2] += (x[2] - xr2) * T
    cs[S_INT_DE] += (xd[0] - xdr0) * T
    cs[S_INT_DE + 1] += (xd[1] - xdr1) * T
    cs[S_INT_DE + 2] += (xd[2] - xdr2) * T
    e0, s0, xdds0 = impedance_error_1(cp[C_MD], cp[C_BD], cp[C_KD], x[0], xd[0], xr0, xdr0,
                                      xddr0, fe[0], cs[S_INT_F], cs[S_INT_E], cs[S_INT_DE],
                                      fac)
    e1, s1, xdds1 = impedance_error_1(cp[C_MD + 1], cp[C_BD + 1], cp[C_KD + 1], x[1], xd[1],
                                      xr1, xdr1, xddr1, fe[1], cs[S_INT_F + 1],
                                      cs[S_INT_E + 1], cs[S_INT_DE + 1], False)
    e2, s2, xdds2 = impedance_error_1(cp[C_MD + 2], cp[C_BD + 2], cp[C_KD + 2], x[2], xd[2],
                                      xr2, xdr2, xddr2, fe[2], cs[S_INT_F + 2],
                                      cs[S_INT_E + 2], cs[S_INT_DE + 2], False)
    cs[S_E] = e0
    cs[S_E + 1] = e1
    cs[S_E + 2] = e2
    cs[S_S] = s0
    cs[S_S + 1] = s1
    cs[S_S + 2] = s2
    # robust term (7)-(8), Table 1
    mode = int(cp[C_ROBUST])
    ns = int(fz[F_NS])
    oc = int(fz[F_OS_CORES])
    oz = int(fz[F_OS_CENT])
    k0 = robust_term_1(mode, s0, cp[C_PHI], cp[C_KV], fz, oc, oz, ns)
    k1 = robust_term_1(mode, s1, cp[C_PHI + 1], cp[C_KV + 1], fz, oc, oz, ns)
    k2 = robust_term_1(mode, s2, cp[C_PHI + 2], cp[C_KV + 2], fz, oc, oz, ns)
    cs[S_KFZ] = k0
    cs[S_KFZ + 1] = k1
    cs[S_KFZ + 2] = k2
    # equation (4): u = H xdd_s + h + f_e - K_fz, in joint space as in (14)
    return inverse_dynamics_torque(h11, h22, h33, g, J, R, (xdds0, xdds1, xdds2), jdq,
                                   (fe[0] - k0, fe[1] - k1, fe[2] - k2))


@nb.njit(**JIT)
def controller_step_kernel(cp, rp, fz, cs, t, q, qd, f_meas, refs, tau_out):
    """One control period: measured state and force in, joint torques out.

    Parameters
    ----------
    cp : float64 array
        Packed gains and geometry (``C_*``).
    rp : float64 array
        Packed *nominal* robot model (``RobotModel.params``).
    fz : float64 array
        Packed fuzzy systems (``F_*`` header).
    cs : float64 array
        Controller state (``S_*``), updated in place.
    t : float
        Time, s.
    q, qd : (3,) float64
        Measured joint positions (rad) and velocities (rad/s).
    f_meas : (3,) float64
        Force sensor: force the tip exerts on the environment, base frame, N.
    refs : (R_SIZE,) float64
        Path and force references, see :mod:`fuzzy_impedance.trajectory`.
    tau_out : (3,) float64
        Output joint torques, N m.
    """
    q3 = (q[0], q[1], q[2])
    qd3 = (qd[0], qd[1], qd[2])
    kin = rb.tip_state(rp, q3[0], q3[1], q3[2], qd3[0], qd3[1], qd3[2])
    tau = controller_core(cp, rp, fz, cs, q3, qd3, (f_meas[0], f_meas[1], f_meas[2]), refs,
                          kin)
    tau_out[0] = tau[0]
    tau_out[1] = tau[1]
    tau_out[2] = tau[2]


# ---- one buffer for the deployable step (Controller.step) ------------------------------
# Controller.step passes one array instead of five: numba's dispatch costs ~0.15 us per
# array argument. The buffer holds a header of offsets, then cp, rp, fz, cs and tau.
M_CP, M_RP, M_FZ, M_CS, M_TAU = 0, 1, 2, 3, 4  # header: offsets of the parts
M_HEADER = 5


@nb.njit(**JIT)
def controller_step_packed(mem, t, q, qd, f_meas, refs):
    """:func:`controller_step_kernel` on the :class:`Controller` buffer.

    ``mem`` starts with the offsets ``M_CP .. M_TAU`` of the parts ``cp, rp, fz,
    cs, tau``; the torques are written to its ``tau`` part. The other arguments
    are those of :func:`controller_step_kernel`.
    """
    o_cp = int(mem[M_CP])
    o_rp = int(mem[M_RP])
    o_fz = int(mem[M_FZ])
    o_cs = int(mem[M_CS])
    o_tau = int(mem[M_TAU])
    rp = mem[o_rp:o_fz]
    q3 = (q[0], q[1], q[2])
    qd3 = (qd[0], qd[1], qd[2])
    kin = rb.tip_state(rp, q3[0], q3[1], q3[2], qd3[0], qd3[1], qd3[2])
    tau = controller_core(mem[o_cp:o_rp], rp, mem[o_fz:o_cs], mem[o_cs:o_tau], q3, qd3,
                          (f_meas[0], f_meas[1], f_meas[2]), refs, kin)
    mem[o_tau] = tau[0]
    mem[o_tau + 1] = tau[1]
    mem[o_tau + 2] = tau[2]


def pack_fuzzy(fsmc, inverse_model, flc):
    """Pack the three compiled fuzzy systems into one float64 array (``F_*`` header).

    Returns
    -------
    fz : float64 array
    flc_centres : (n1, n2) float64
        The FLC's initial centres (they live in the controller state).
    """
    s = fsmc.compiled()
    i = inverse_model.compiled()
    fl = flc.compiled()
    if len(s.cores) != 1 or len(i.cores) != 2 or len(fl.cores) != 2:
        raise ValueError("fsmc needs one input; inverse_model and flc need two")
    s_cores, s_cent = s.cores[0], s.centres
    i_c1, i_c2, i_cent = i.cores[0], i.cores[1], i.centres
    l_c1, l_c2, l_cent = fl.cores[0], fl.cores[1], fl.centres
    parts = [np.zeros(F_HEADER)]
    head = parts[0]
    offset = F_HEADER

    def add(a):
        nonlocal offset
        a = np.ascontiguousarray(a, dtype=float).ravel()
        parts.append(a)
        offset += a.size
        return offset - a.size

    head[F_NS] = len(s_cent)
    head[F_OS_CORES] = add(s_cores)
    head[F_OS_CENT] = add(s_cent)
    head[F_NI1], head[F_NI2] = np.shape(i_cent)
    head[F_OI_C1] = add(i_c1)
    head[F_OI_C2] = add(i_c2)
    head[F_OI_CENT] = add(i_cent)
    head[F_NL1], head[F_NL2] = np.shape(l_cent)
    head[F_OL_C1] = add(l_c1)
    head[F_OL_C2] = add(l_c2)
    return np.concatenate(parts), np.array(l_cent, dtype=float)


@dataclass(frozen=True)
class TaskGeometry:
    """What the controller knows of the task.

    Parameters
    ----------
    planned_normal : (3,) array
        Outward normal of the planned surface.
    path_direction : (3,) array
        Unit direction of the planned path.
    true_normal : (3,) array
        Outward normal of the actual surface (used only with ``normal="known"``).
    normal : {"estimated", "known"}
        How the task frame's ``x1`` is obtained.
    friction_mu : float
        Friction coefficient known to the normal estimator.
    friction_velocity : float
        Friction regularisation speed known to the estimator, m/s.
    nominal_stiffness : float
        Planned environment stiffness, N/m (places the uncompensated reference).
    force_threshold : float
        Force magnitude (N) below which the normal estimate is held.
    """

    planned_normal: np.ndarray
    path_direction: np.ndarray
    true_normal: np.ndarray
    normal: str = "estimated"
    friction_mu: float = 0.1
    friction_velocity: float = 1e-3
    nominal_stiffness: float = 5000.0
    force_threshold: float = 0.5


@dataclass(frozen=True)
class Gains:
    """Controller gains, per task direction ``(x1, x2, x3)`` (paper, section 4).

    Parameters
    ----------
    Md, Bd, Kd : (3,) array
        Desired inertia (kg), damping (N s/m) and stiffness (N/m).
    phi : (3,) array
        Boundary-layer thickness of the sliding-mode term, m/s.
    Kv : (3,) array
        Robust-term gains, N.
    second_input : {"difference", "area"}
        FAC second input: ``delta e_f`` or the trapezoidal area of ``e_f``.

    The scaling factors and the conjunction of the outer loop belong to its
    fuzzy systems (``input_scales``, ``output_scale``, ``conjunction``).
    """

    Md: np.ndarray = field(default_factory=lambda: np.array([5.0, 5.0, 5.0]))
    Bd: np.ndarray = field(default_factory=lambda: np.array([316.0, 141.0, 141.0]))
    Kd: np.ndarray = field(default_factory=lambda: np.array([5000.0, 1000.0, 1000.0]))
    phi: np.ndarray = field(default_factory=lambda: np.array([0.05, 0.05, 0.05]))
    Kv: np.ndarray = field(default_factory=lambda: np.array([50.0, 20.0, 20.0]))
    second_input: str = "difference"


class Controller:
    """A force/impedance controller of Figure 1: gains and state, one step per period.

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLERS`.
    nominal : RobotModel
        The model the controller believes (never the true plant).
    task : TaskGeometry
        Planned surface, path direction, normal mode.
    gains : Gains
        Impedance, robust and outer-loop gains.
    fuzzy : dict
        ``{"fsmc", "inverse_model", "flc"}`` -> :class:`~fuzzy_impedance.fuzzy.TakagiSugeno`.
    control_period : float
        Sampling period ``T``, s.

    Examples
    --------
    >>> ctrl = Controller("fsmc+fac", puma560(), task, Gains(), load_systems(), 1e-3)
    >>> ctrl.reset()
    >>> tau = ctrl.step(t, q, qd, f_meas, refs)        # doctest: +SKIP
    """

    def __init__(self, name, nominal, task, gains, fuzzy, control_period):
        if name not in CONTROLLERS:
            raise ValueError(f"unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}")
        robust, fac = CONTROLLERS[name]
        self.name = name
        self.nominal = nominal
        self.task = task
        self.gains = gains
        cp = np.zeros(C_SIZE)
        cp[C_MD:C_MD + 3] = gains.Md
        cp[C_BD:C_BD + 3] = gains.Bd
        cp[C_KD:C_KD + 3] = gains.Kd
        cp[C_PHI:C_PHI + 3] = gains.phi
        cp[C_KV:C_KV + 3] = gains.Kv
        cp[C_ROBUST] = robust
        cp[C_FAC] = 1.0 if fac else 0.0
        cp[C_NORMAL_MODE] = NORMAL_MODES[task.normal]
        cp[C_MU] = task.friction_mu
        cp[C_VEPS] = task.friction_velocity
        cp[C_FMIN] = task.force_threshold
        cp[C_KNOM] = task.nominal_stiffness
        cp[C_T] = control_period
        cp[C_PLAN_N:C_PLAN_N + 3] = task.planned_normal
        cp[C_PATH_D:C_PATH_D + 3] = task.path_direction
        cp[C_TRUE_N:C_TRUE_N + 3] = task.true_normal
        cp[C_SECOND] = SECOND_INPUTS[gains.second_input]
        inv, flc = fuzzy["inverse_model"].compiled(), fuzzy["flc"].compiled()
        if inv.conj_min != flc.conj_min:
            raise ValueError("inverse_model and flc must use the same conjunction")
        cp[C_INV_SCALES:C_INV_SCALES + 3] = (*inv.input_scales, inv.output_scale)
        cp[C_FLC_SCALES:C_FLC_SCALES + 3] = (*flc.input_scales, flc.output_scale)
        cp[C_CONJ_MIN] = 1.0 if flc.conj_min else 0.0
        fz, self._centres0 = pack_fuzzy(fuzzy["fsmc"], fuzzy["inverse_model"], fuzzy["flc"])
        self.n_centres = self._centres0.size
        self.centres_shape = self._centres0.shape
        # cp, rp, fz, cs and tau are views of one buffer: step() passes one array
        parts = [cp, nominal.params, fz, np.zeros(_state_size(self.n_centres)), np.zeros(3)]
        offsets = M_HEADER + np.cumsum([0] + [a.size for a in parts])
        self._mem = np.zeros(offsets[-1])
        self._mem[:M_HEADER] = offsets[:M_HEADER]
        for a, lo, hi in zip(parts, offsets[:-1], offsets[1:]):
            self._mem[lo:hi] = a
        self._bind()
        self.reset()

    _VIEWS = ("cp", "rp", "fz", "cs", "tau")

    def _bind(self):
        """(Re)make ``cp``, ``rp``, ``fz``, ``cs``, ``tau`` as views of the buffer."""
        o = [int(x) for x in self._mem[:M_HEADER]] + [self._mem.size]
        for k, name in enumerate(self._VIEWS):
            setattr(self, name, self._mem[o[k]:o[k + 1]])

    def __getstate__(self):
        state = self.__dict__.copy()
        for name in self._VIEWS:
            state.pop(name, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind()  # copies and pickles keep the views on the buffer

    def reset(self):
        """Zero the integrals and the outer loop; restore the initial FLC centres."""
        self.cs[:] = 0.0
        self.cs[S_NORMAL:S_NORMAL + 3] = -np.asarray(self.task.planned_normal, float)
        self.cs[S_CENTRES:S_CENTRES + self.n_centres] = self._centres0.ravel()

    def step(self, t, q, qd, f_meas, refs):
        """Joint torques (3,) N m for one control period.

        Parameters
        ----------
        t : float
            Time, s.
        q, qd : (3,) float64 arrays
            Joint positions (rad) and velocities (rad/s).
        f_meas : (3,) float64 array
            Force the tip exerts on the environment, base frame, N.
        refs : (11,) float64 array
            ``[p_d (3), v_d (3), a_d (3), f_d, df_d/dt]`` (see
            :mod:`fuzzy_impedance.trajectory`).

        Returns
        -------
        (3,) float64 array
            The torque, written into and returned as ``self.tau`` (reused:
            copy it to keep it).
        """
        controller_step_packed(self._mem, t, q, qd, f_meas, refs)
        return self.tau

    @property
    def centres(self):
        """Current FLC centres ``C_ij`` (copy), rows e_f ascending (N, Z, P)."""
        return self.cs[S_CENTRES:S_CENTRES + self.n_centres].reshape(self.centres_shape).copy()

    def signals(self):
        """Internal signals after the last step, as a dict of floats/arrays."""
        cs = self.cs
        return {
            "s": cs[S_S:S_S + 3].copy(),
            "K_fz": cs[S_KFZ:S_KFZ + 3].copy(),
            "u_fac": cs[S_UFAC],
            "p": cs[S_P],
            "e": cs[S_E:S_E + 3].copy(),
            "normal": cs[S_NORMAL:S_NORMAL + 3].copy(),
            "centres": self.centres,
        }


__all__ = ["CONTROLLERS", "Controller", "Gains", "TaskGeometry", "controller_step_kernel",
           "R_SIZE"]
