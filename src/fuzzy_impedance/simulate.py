"""The simulator: the diagram of Figure 1 wired and run.

``simulate(scenario)`` builds the blocks from a :class:`~fuzzy_impedance.scenario.Scenario`
(true plant, nominal model, environment, path planner, controller) and runs
the compiled loop :func:`simulate_kernel`:

* every control period ``T`` the force sensor and the joint encoders are
  sampled, the references evaluated, the controller stepped, and the torque
  saturated (optionally) and held (zero-order hold);
* within the period the true plant and the contact are integrated by
  ``rk4_substeps`` fixed classical Runge-Kutta steps.

Nothing runs in the interpreter per step. The log has one row per control
period, sampled at the start of the period, before the torque is applied.

The loop is fused: the state lives in registers (tuples), each derivative of the
plant evaluates the trigonometry once for the contact and the dynamics, the
first RK4 slope reuses the sensor's kinematics and contact force (same instant,
same state), and the controller reuses them too when its nominal model has the
plant's kinematic parameters (the perturbation changes only masses and
inertias). Every reuse is of a value computed by the same operations on the same
inputs, so the results are those of the separate kernels, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from . import robot as rb
from .controllers import Controller, Gains, TaskGeometry
from .controllers.base import controller_core
from .environment import (Environment, Plane, StiffnessSchedule, contact_force, mismatched_plane,
                          stiffness_kernel)
from .scenario import Scenario, ScenarioError, fuzzy_systems
from .trajectory import P_DIR, P_DURATION, P_LENGTH, P_SIZE, P_START, P_T0, R_FORCE, R_POS, R_SIZE, references_kernel
from .controllers import base as cb
from ._jit import JIT

# ---- log columns ---------------------------------------------------------------------
SIGNALS = [  # name, unit, width
    ("t", "s", 1), ("q", "rad", 3), ("qd", "rad/s", 3), ("tau", "N m", 3),
    ("p", "m", 3), ("p_d", "m", 3), ("f_contact", "N", 3), ("f_n", "N", 1), ("f_d", "N", 1),
    ("s", "m/s", 3), ("K_fz", "N", 3), ("u_fac", "m", 1), ("p_learn", "-", 1),
    ("e_task", "m", 3), ("normal", "-", 3), ("saturated", "-", 1),
]
COL = {}
_c = 0
for _name, _unit, _w in SIGNALS:
    COL[_name] = _c
    _c += _w
N_FIXED_COLS = _c
L_T, L_Q, L_QD, L_TAU = COL["t"], COL["q"], COL["qd"], COL["tau"]
L_P, L_PD, L_FC, L_FN, L_FD = COL["p"], COL["p_d"], COL["f_contact"], COL["f_n"], COL["f_d"]
L_S, L_KFZ, L_UFAC, L_PL = COL["s"], COL["K_fz"], COL["u_fac"], COL["p_learn"]
L_E, L_N, L_SAT = COL["e_task"], COL["normal"], COL["saturated"]


_INLINE = dict(JIT, inline="always")


@nb.njit(**_INLINE)
def _dynamics(rp, trig, tv, qd, tau, f):
    """Joint accelerations of the true robot once its kinematics and the contact are known.

    ``trig``, ``tv`` from :func:`robot.tip_state`; ``qd``, ``tau`` and the force on the
    tip ``f`` as 3-tuples. The arithmetic of :func:`robot.forward_dynamics_kernel`.
    """
    tf0, tf1, tf2 = rb.joint_friction(rp, qd[0], qd[1], qd[2])
    return rb.joint_accelerations(rp, trig, tv, qd, tau[0] + tf0, tau[1] + tf1, tau[2] + tf2,
                                  f[0], f[1], f[2])


@nb.njit(**_INLINE)
def _derivative(rp, ep, k_e, q, qd, tau):
    """Plant + contact: joint accelerations of the true robot at ``(q, qd)`` (3-tuples).

    ``k_e`` is the environment stiffness at the time of the evaluation. One
    evaluation of the trigonometry serves the tip position and velocity (the
    contact) and the dynamics.
    """
    trig, tv, J, pv = rb.tip_state(rp, q[0], q[1], q[2], qd[0], qd[1], qd[2])
    fx, fy, fz, fn = contact_force(ep, k_e, (tv[0], tv[1], tv[2]), pv)
    return _dynamics(rp, trig, tv, qd, tau, (fx, fy, fz))


@nb.njit(**_INLINE)
def _rk4(rp, ep, k_t, k_v, t, h, q, qd, tau, a1):
    """One classical RK4 step from ``(q, qd)`` (3-tuples) given its first slope ``a1``.

    ``a1`` is the joint acceleration at ``(t, q, qd)``; returns the new ``(q, qd)``.
    """
    hh = 0.5 * h
    k_mid = stiffness_kernel(ep, k_t, k_v, t + 0.5 * h)
    # k2 at t + h/2
    v2 = (qd[0] + hh * a1[0], qd[1] + hh * a1[1], qd[2] + hh * a1[2])
    a2 = _derivative(rp, ep, k_mid, (q[0] + hh * qd[0], q[1] + hh * qd[1], q[2] + hh * qd[2]),
                     v2, tau)
    # k3 at t + h/2
    v3 = (qd[0] + hh * a2[0], qd[1] + hh * a2[1], qd[2] + hh * a2[2])
    a3 = _derivative(rp, ep, k_mid, (q[0] + hh * v2[0], q[1] + hh * v2[1], q[2] + hh * v2[2]),
                     v3, tau)
    # k4 at t + h
    v4 = (qd[0] + h * a3[0], qd[1] + h * a3[1], qd[2] + h * a3[2])
    k_end = stiffness_kernel(ep, k_t, k_v, t + h)
    a4 = _derivative(rp, ep, k_end, (q[0] + h * v3[0], q[1] + h * v3[1], q[2] + h * v3[2]),
                     v4, tau)
    h6 = h / 6.0
    qn = (q[0] + h6 * (qd[0] + 2.0 * v2[0] + 2.0 * v3[0] + v4[0]),
          q[1] + h6 * (qd[1] + 2.0 * v2[1] + 2.0 * v3[1] + v4[1]),
          q[2] + h6 * (qd[2] + 2.0 * v2[2] + 2.0 * v3[2] + v4[2]))
    qdn = (qd[0] + h6 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
           qd[1] + h6 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]),
           qd[2] + h6 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]))
    return qn, qdn


@nb.njit(**JIT)
def rk4_step_kernel(rp, ep, k_t, k_v, t, h, q, qd, tau):
    """One classical RK4 step of ``(q, qd)`` over ``h`` with ``tau`` held; in place.

    The same step :func:`simulate_kernel` takes (there fused with the sensor
    sampling), for callers that drive the plant themselves.
    """
    q3 = (q[0], q[1], q[2])
    qd3 = (qd[0], qd[1], qd[2])
    tau3 = (tau[0], tau[1], tau[2])
    a1 = _derivative(rp, ep, stiffness_kernel(ep, k_t, k_v, t), q3, qd3, tau3)
    qn, qdn = _rk4(rp, ep, k_t, k_v, t, h, q3, qd3, tau3, a1)
    q[0] = qn[0]
    q[1] = qn[1]
    q[2] = qn[2]
    qd[0] = qdn[0]
    qd[1] = qdn[1]
    qd[2] = qdn[2]


@nb.njit(**JIT)
def simulate_kernel(rp_true, tau_max, limit_torque, ep, k_t, k_v, pp, f_t, f_v,
                    cp, rp_nom, fz, cs, T, substeps, q, qd, log):
    """Run ``log.shape[0]`` control periods from ``(q, qd)``; fill ``log`` (see ``SIGNALS``).

    ``q`` and ``qd`` end as the final state. Returns nothing; the controller
    state ``cs`` ends as after the last step.
    """
    n_steps = log.shape[0]
    refs = np.zeros(R_SIZE)  # scratch, allocated once per run
    tau = np.zeros(3)
    h = T / substeps
    ns = cs.shape[0]
    n_cent = (ns - cb.S_CENTRES) // 2
    # The controller's model has the plant's kinematics (the perturbation changes only
    # masses and inertias): then its tip kinematics at the sampled state are the sensor's,
    # bit for bit, and are computed once.
    same_kin = True
    for i in range(rb.P_TIP_D + 1):
        a = rp_true[i]
        b = rp_nom[i]
        if not (a == b and math.copysign(1.0, a) == math.copysign(1.0, b)):
            same_kin = False
    q3 = (q[0], q[1], q[2])
    qd3 = (qd[0], qd[1], qd[2])
    for k in range(n_steps):
        t = k * T
        # sensors: the true contact force at the sampling instant
        k_e = stiffness_kernel(ep, k_t, k_v, t)
        kin = rb.tip_state(rp_true, q3[0], q3[1], q3[2], qd3[0], qd3[1], qd3[2])
        trig, tv, J, pv = kin
        fcx, fcy, fcz, fn = contact_force(ep, k_e, (tv[0], tv[1], tv[2]), pv)
        references_kernel(pp, f_t, f_v, t, refs)
        if not same_kin:
            kin = rb.tip_state(rp_nom, q3[0], q3[1], q3[2], qd3[0], qd3[1], qd3[2])
        # the sensor reads the force the tip exerts on the surface
        tau3 = controller_core(cp, rp_nom, fz, cs, q3, qd3, (-fcx, -fcy, -fcz), refs, kin)
        tau[0] = tau3[0]
        tau[1] = tau3[1]
        tau[2] = tau3[2]
        sat = 0.0
        if limit_torque:
            for i in range(3):
                if tau[i] > tau_max[i]:
                    tau[i] = tau_max[i]
                    sat = 1.0
                elif tau[i] < -tau_max[i]:
                    tau[i] = -tau_max[i]
                    sat = 1.0
        log[k, L_T] = t
        for i in range(3):
            log[k, L_Q + i] = q3[i]
            log[k, L_QD + i] = qd3[i]
            log[k, L_TAU + i] = tau[i]
            log[k, L_PD + i] = refs[R_POS + i]
            log[k, L_S + i] = cs[cb.S_S + i]
            log[k, L_KFZ + i] = cs[cb.S_KFZ + i]
            log[k, L_E + i] = cs[cb.S_E + i]
            log[k, L_N + i] = cs[cb.S_NORMAL + i]
        log[k, L_P] = tv[0]
        log[k, L_P + 1] = tv[1]
        log[k, L_P + 2] = tv[2]
        log[k, L_FC] = fcx
        log[k, L_FC + 1] = fcy
        log[k, L_FC + 2] = fcz
        log[k, L_FN] = fn
        log[k, L_FD] = refs[R_FORCE]
        log[k, L_UFAC] = cs[cb.S_UFAC]
        log[k, L_PL] = cs[cb.S_P]
        log[k, L_SAT] = sat
        for j in range(n_cent):
            log[k, N_FIXED_COLS + j] = cs[cb.S_CENTRES + j]
        # the plant over the period: the first slope reuses the sensor's kinematics and
        # contact force (same instant, same state)
        tau3 = (tau[0], tau[1], tau[2])
        a1 = _dynamics(rp_true, trig, tv, qd3, tau3, (fcx, fcy, fcz))
        for j in range(substeps):
            tj = t + j * h
            if j > 0:
                a1 = _derivative(rp_true, ep, stiffness_kernel(ep, k_t, k_v, tj), q3, qd3, tau3)
            q3, qd3 = _rk4(rp_true, ep, k_t, k_v, tj, h, q3, qd3, tau3, a1)
    q[0] = q3[0]
    q[1] = q3[1]
    q[2] = q3[2]
    qd[0] = qd3[0]
    qd[1] = qd3[1]
    qd[2] = qd3[2]


# ---------------------------------------------------------------------------------------
# building the diagram from a scenario
# ---------------------------------------------------------------------------------------
@dataclass
class System:
    """The blocks of one run, built from a scenario (all public, all inspectable)."""

    scenario: Scenario
    plant: rb.RobotModel
    nominal: rb.RobotModel
    planned: Plane
    environment: Environment
    force_times: np.ndarray
    force_values: np.ndarray
    path: np.ndarray
    controller: Controller
    q0: np.ndarray
    qd0: np.ndarray = field(default_factory=lambda: np.zeros(3))


def gains(scenario, name=None):
    """:class:`Gains` from the ``controller`` section."""
    c = scenario["controller"]
    return Gains(Md=np.array(c["Md"]), Bd=np.array(c["Bd"]), Kd=np.array(c["Kd"]),
                 phi=np.array(c["phi"]), Kv=np.array(c["Kv"]),
                 second_input=c["fac"]["second_input"])


def build(scenario: Scenario, controller: str | None = None) -> System:
    """Build every block of the run described by ``scenario``.

    Raises
    ------
    ScenarioError
        If the start pose cannot be reached (the key ``task.start`` is named).
    """
    pl, env, task = scenario["plant"], scenario["environment"], scenario["task"]
    nominal = rb.puma560(tip_mass=pl["tip_mass_kg"])
    lo, hi = pl["perturbation"]
    plant = rb.perturbed(nominal, lo, hi, np.random.default_rng(pl["seed"]))
    plant = dataclasses.replace(plant, coulomb_velocity=pl["coulomb_velocity_rad_s"])
    if not pl["joint_friction"]:
        plant = dataclasses.replace(plant, B=np.zeros(3), Tc=np.zeros((3, 2)))
    start = np.array(task["start"])
    planned = Plane(start, task["surface_normal"])
    d = np.array(task["path_direction"], float)
    d = d - np.dot(d, planned.normal) * planned.normal
    d /= np.linalg.norm(d)
    actual = mismatched_plane(planned, d, env["mismatch_deg"])
    k = np.array(env["stiffness"])
    sched = StiffnessSchedule(k[:, 0], k[:, 1], env["stiffness_interpolation"])
    environment = Environment(actual, sched, env["damping_Ns_per_m"], env["friction_mu"],
                              env["friction_velocity_m_s"])
    ft = np.array(task["force"])
    path = np.zeros(P_SIZE)
    path[P_START:P_START + 3] = start
    path[P_DIR:P_DIR + 3] = d
    path[P_LENGTH] = task["path_length_m"]
    path[P_T0] = task["path_start_s"]
    path[P_DURATION] = task["path_duration_s"]
    # start in contact with the intended force: pressed into the actual surface
    f0 = float(np.interp(0.0, ft[:, 0], ft[:, 1]))
    p0 = start - actual.normal * f0 / sched(0.0)
    try:
        q0 = plant.inverse_kinematics(p0, elbow=task["elbow"])
    except ValueError as exc:
        raise ScenarioError(f"task.start: {exc}; allowed: a point in the PUMA's workspace "
                            "within its joint limits") from None
    name = controller or scenario["controller.name"]
    geometry = TaskGeometry(planned_normal=planned.normal, path_direction=d,
                            true_normal=actual.normal, normal=task["normal"],
                            friction_mu=env["friction_mu"],
                            friction_velocity=env["friction_velocity_m_s"],
                            nominal_stiffness=env["nominal_stiffness"],
                            force_threshold=scenario["controller.force_threshold_N"])
    ctrl = Controller(name, nominal, geometry, gains(scenario), fuzzy_systems(scenario),
                      scenario.control_period)
    return System(scenario, plant, nominal, planned, environment, ft[:, 0].copy(),
                  ft[:, 1].copy(), path, ctrl, q0)


@dataclass
class Result:
    """Logged signals of one run, one row per control period.

    Attributes
    ----------
    log : (n_steps, n_cols) float64
        The raw log; use :meth:`__getitem__` for named signals.
    system : System
        The blocks that produced it.
    wall_s : float
        Wall time of the compiled loop, s.
    """

    log: np.ndarray
    system: System
    wall_s: float

    @property
    def n_centres(self):
        return self.log.shape[1] - N_FIXED_COLS

    def __getitem__(self, name):
        """A named signal: ``(n,)`` for scalars, ``(n, w)`` for vectors; ``"centres"`` too."""
        if name == "centres":
            return self.log[:, N_FIXED_COLS:]
        for sname, _unit, w in SIGNALS:
            if sname == name:
                c = COL[name]
                return self.log[:, c] if w == 1 else self.log[:, c:c + w]
        raise KeyError(f"unknown signal {name!r}; known: {[s[0] for s in SIGNALS]} and 'centres'")

    @property
    def t(self):
        return self.log[:, L_T]

    def columns(self):
        """CSV column names with units, e.g. ``q1 [rad]``."""
        names = []
        for sname, unit, w in SIGNALS:
            names += [f"{sname} [{unit}]"] if w == 1 else [f"{sname}{i + 1} [{unit}]" for i in range(w)]
        shape = self.system.controller.centres_shape
        names += [f"C{i + 1}{j + 1} [-]" for i in range(shape[0]) for j in range(shape[1])]
        return names

    def to_csv(self, path):
        """Write the log as CSV, one column per signal with units in the header."""
        np.savetxt(path, self.log, delimiter=",", header=",".join(self.columns()), comments="",
                   fmt="%.10g")


def simulate(scenario: Scenario, *, controller: str | None = None, system: System | None = None) -> Result:
    """Run one scenario; return the log.

    Parameters
    ----------
    scenario : Scenario
        The run (see ``docs/scenario.md``).
    controller : str, optional
        Override ``controller.name``.
    system : System, optional
        Pre-built blocks (from :func:`build`) to reuse; the controller is reset.
    """
    system = system or build(scenario, controller)
    ctrl = system.controller
    ctrl.reset()
    pl = scenario["plant"]
    log = np.zeros((scenario.n_steps, N_FIXED_COLS + ctrl.n_centres))
    q = system.q0.copy()
    qd = system.qd0.copy()
    env = system.environment
    # everything the kernel needs is built before the timer starts (the plant's packed
    # parameters are a lazy property: their identification takes milliseconds)
    args = (system.plant.params, np.asarray(system.plant.tau_max, float), pl["torque_limits"],
            env.packed(), env.stiffness.times, env.stiffness.values, system.path,
            system.force_times, system.force_values, ctrl.cp, ctrl.rp, ctrl.fz, ctrl.cs,
            scenario.control_period, scenario["rk4_substeps"], q, qd, log)
    t0 = time.perf_counter()
    simulate_kernel(*args)
    wall = time.perf_counter() - t0
    return Result(log, system, wall)
