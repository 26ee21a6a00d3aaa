"""The controller of Figure 1, wired: task frame, outer loop, impedance law, robust term.

One compiled step, :func:`controller_step_kernel`, serves every controller of
the package; which blocks are active is data (``C_ROBUST``, ``C_FAC``):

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
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .. import robot as rb
from ..taskframe import ESTIMATED, NORMAL_MODES, estimate_normal_kernel, task_frame_kernel
from ..trajectory import R_ACC, R_FORCE, R_FORCE_RATE, R_POS, R_SIZE, R_VEL
from .fac import SECOND_INPUTS, fac_step_kernel
from .fsmc import ROBUST_BOUNDARY_LAYER, ROBUST_FUZZY, ROBUST_NONE, robust_term_kernel
from .impedance import impedance_error_kernel, inverse_dynamics_torque_kernel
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

# ---- workspace (ws) ------------------------------------------------------------------
W_P, W_V, W_JDQ, W_G, W_X, W_XD, W_XR, W_XDR, W_XDDR = 0, 3, 6, 9, 12, 15, 18, 21, 24
W_FE, W_E, W_XDDS, W_FT, W_T1, W_T2, W_PREF, W_VREF = 27, 30, 33, 36, 39, 42, 45, 48
W_J, W_H, W_R = 51, 60, 69
W_ROBOT = 78


def _state_size(n_flc):
    return S_CENTRES + 2 * n_flc


@nb.njit(**JIT)
def controller_step_kernel(cp, rp, fz, cs, ws, t, q, qd, f_meas, refs, tau_out):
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
    ws : float64 array
        Scratch, see :func:`workspace_size`.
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
    p = ws[W_P:W_P + 3]
    v = ws[W_V:W_V + 3]
    jdq = ws[W_JDQ:W_JDQ + 3]
    g = ws[W_G:W_G + 3]
    x = ws[W_X:W_X + 3]
    xd = ws[W_XD:W_XD + 3]
    x_r = ws[W_XR:W_XR + 3]
    xd_r = ws[W_XDR:W_XDR + 3]
    xdd_r = ws[W_XDDR:W_XDDR + 3]
    fe = ws[W_FE:W_FE + 3]
    e = ws[W_E:W_E + 3]
    xdd_s = ws[W_XDDS:W_XDDS + 3]
    ftask = ws[W_FT:W_FT + 3]
    t1 = ws[W_T1:W_T1 + 3]
    t2 = ws[W_T2:W_T2 + 3]
    pref = ws[W_PREF:W_PREF + 3]
    vref = ws[W_VREF:W_VREF + 3]
    J = ws[W_J:W_J + 9].reshape((3, 3))
    H = ws[W_H:W_H + 9].reshape((3, 3))
    R = ws[W_R:W_R + 9].reshape((3, 3))
    rws = ws[W_ROBOT:W_ROBOT + rb.WS_SIZE]

    # nominal kinematics and the two dynamic terms equation (14) keeps
    rb.fk_kernel(rp, q, p)
    rb.jacobian_kernel(rp, q, J)
    for i in range(3):
        v[i] = J[i, 0] * qd[0] + J[i, 1] * qd[1] + J[i, 2] * qd[2]
    rb.jdot_qd_kernel(rp, q, qd, jdq)
    rb.mass_matrix_kernel(rp, q, H, rws)
    rb.gravity_kernel(rp, q, g, rws)

    # task frame (section 2): x1 = inward normal, known or estimated from the force
    n_in = cs[S_NORMAL:S_NORMAL + 3]
    if int(cp[C_NORMAL_MODE]) == ESTIMATED:
        estimate_normal_kernel(f_meas, v, cp[C_MU], cp[C_VEPS], cp[C_FMIN], n_in)
    else:
        for i in range(3):
            n_in[i] = -cp[C_TRUE_N + i]
    task_frame_kernel(n_in, cp[C_PATH_D:C_PATH_D + 3], R)

    # references: the path on the planned plane, pressed in along the planned normal by
    # f_d (1/k_nominal + 1/Kd1) so that the nominal surface would give exactly f_d
    depth = 1.0 / cp[C_KNOM] + 1.0 / cp[C_KD]
    fd = refs[R_FORCE]
    for i in range(3):
        pref[i] = refs[R_POS + i] - cp[C_PLAN_N + i] * fd * depth
        vref[i] = refs[R_VEL + i] - cp[C_PLAN_N + i] * refs[R_FORCE_RATE] * depth
    for i in range(3):
        x[i] = R[i, 0] * p[0] + R[i, 1] * p[1] + R[i, 2] * p[2]
        xd[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]
        fe[i] = R[i, 0] * f_meas[0] + R[i, 1] * f_meas[1] + R[i, 2] * f_meas[2]
    # x1 takes the pressed-in reference; x2, x3 the path itself
    x_r[0] = R[0, 0] * pref[0] + R[0, 1] * pref[1] + R[0, 2] * pref[2]
    xd_r[0] = R[0, 0] * vref[0] + R[0, 1] * vref[1] + R[0, 2] * vref[2]
    for i in range(1, 3):
        x_r[i] = R[i, 0] * refs[R_POS] + R[i, 1] * refs[R_POS + 1] + R[i, 2] * refs[R_POS + 2]
        xd_r[i] = R[i, 0] * refs[R_VEL] + R[i, 1] * refs[R_VEL + 1] + R[i, 2] * refs[R_VEL + 2]
    for i in range(3):
        xdd_r[i] = (R[i, 0] * refs[R_ACC] + R[i, 1] * refs[R_ACC + 1]
                    + R[i, 2] * refs[R_ACC + 2])
    cs[S_FN] = fe[0]
    cs[S_FD] = fd

    # outer loop (section 3.2): x_c = x + u_FAC along x1 (12), held over the period
    if cp[C_FAC] > 0.0:
        ns = int(fz[F_NS])
        ni1 = int(fz[F_NI1])
        ni2 = int(fz[F_NI2])
        nl1 = int(fz[F_NL1])
        nl2 = int(fz[F_NL2])
        o = int(fz[F_OI_C1])
        inv_c1 = fz[o:o + 2 * ni1].reshape((ni1, 2))
        o = int(fz[F_OI_C2])
        inv_c2 = fz[o:o + 2 * ni2].reshape((ni2, 2))
        o = int(fz[F_OI_CENT])
        inv_cent = fz[o:o + ni1 * ni2].reshape((ni1, ni2))
        o = int(fz[F_OL_C1])
        flc_c1 = fz[o:o + 2 * nl1].reshape((nl1, 2))
        o = int(fz[F_OL_C2])
        flc_c2 = fz[o:o + 2 * nl2].reshape((nl2, 2))
        nl = nl1 * nl2
        centres = cs[S_CENTRES:S_CENTRES + nl].reshape((nl1, nl2))
        act_prev = cs[S_CENTRES + nl:S_CENTRES + 2 * nl].reshape((nl1, nl2))
        o = W_ROBOT + rb.WS_SIZE
        nmax = max(ns, max(max(ni1, ni2), max(nl1, nl2)))
        mu1 = ws[o:o + nmax]
        mu2 = ws[o + nmax:o + 2 * nmax]
        o += 2 * nmax
        act = ws[o:o + nl].reshape((nl1, nl2))
        o += nl
        inv_act = ws[o:o + ni1 * ni2].reshape((ni1, ni2))
        e_f = fd - fe[0]
        u, pch = fac_step_kernel(e_f, cs[S_EF_PREV], cs[S_HAS_PREV] > 0.0, int(cp[C_SECOND]),
                                 cp[C_T], inv_c1, inv_c2, inv_cent, cp[C_INV_SCALES:C_INV_SCALES + 3],
                                 flc_c1, flc_c2, centres, cp[C_FLC_SCALES:C_FLC_SCALES + 3],
                                 int(cp[C_CONJ_MIN]), act_prev, act, mu1, mu2, inv_act)
        cs[S_UFAC] = u
        cs[S_P] = pch
        cs[S_EF_PREV] = e_f
        cs[S_HAS_PREV] = 1.0
        x_r[0] = x[0] + u
        xd_r[0] = 0.0
        xdd_r[0] = 0.0

    # inner loop (section 3.1): integrals of (3), sliding variable, reference acceleration
    T = cp[C_T]
    for i in range(3):
        cs[S_INT_F + i] += fe[i] * T
        cs[S_INT_E + i] += (x[i] - x_r[i]) * T
        cs[S_INT_DE + i] += (xd[i] - xd_r[i]) * T
    n_held = 1 if cp[C_FAC] > 0.0 else 0
    impedance_error_kernel(cp[C_MD:C_MD + 3], cp[C_BD:C_BD + 3], cp[C_KD:C_KD + 3], x, xd,
                           x_r, xd_r, xdd_r, fe, cs[S_INT_F:S_INT_F + 3],
                           cs[S_INT_E:S_INT_E + 3], cs[S_INT_DE:S_INT_DE + 3], n_held, e,
                           cs[S_S:S_S + 3], xdd_s)
    for i in range(3):
        cs[S_E + i] = e[i]
    kfz = cs[S_KFZ:S_KFZ + 3]
    ns = int(fz[F_NS])
    o = int(fz[F_OS_CORES])
    s_cores = fz[o:o + 2 * ns].reshape((ns, 2))
    o = int(fz[F_OS_CENT])
    s_cent = fz[o:o + ns]
    o = W_ROBOT + rb.WS_SIZE
    robust_term_kernel(int(cp[C_ROBUST]), cs[S_S:S_S + 3], cp[C_PHI:C_PHI + 3],
                       cp[C_KV:C_KV + 3], s_cores, s_cent, ws[o:o + ns], kfz)
    # equation (4): u = H xdd_s + h + f_e - K_fz, in joint space as in (14)
    for i in range(3):
        ftask[i] = fe[i] - kfz[i]
    inverse_dynamics_torque_kernel(H, g, J, R, xdd_s, jdq, ftask, t1, t2, tau_out)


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


def workspace_size(fz):
    """Length of the scratch array :func:`controller_step_kernel` needs."""
    n = [int(fz[k]) for k in (F_NS, F_NI1, F_NI2, F_NL1, F_NL2)]
    nmax = max(n)
    return W_ROBOT + rb.WS_SIZE + 2 * nmax + n[3] * n[4] + n[1] * n[2]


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
        self.cp = cp
        self.rp = nominal.params
        self.fz, self._centres0 = pack_fuzzy(fuzzy["fsmc"], fuzzy["inverse_model"], fuzzy["flc"])
        self.n_centres = self._centres0.size
        self.centres_shape = self._centres0.shape
        self.cs = np.zeros(_state_size(self.n_centres))
        self.ws = np.zeros(workspace_size(self.fz))
        self.tau = np.zeros(3)
        self.reset()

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
        controller_step_kernel(self.cp, self.rp, self.fz, self.cs, self.ws, t, q, qd,
                               f_meas, refs, self.tau)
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
