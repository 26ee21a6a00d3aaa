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
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from . import robot as rb
from .controllers import Controller, Gains, TaskGeometry, controller_step_kernel
from .environment import Environment, Plane, StiffnessSchedule, contact_force_kernel, mismatched_plane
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


@nb.njit(**JIT)
def _derivative(rp, ep, k_t, k_v, t, q, qd, tau, qdd, p, v, f, J, rws):
    """Plant + contact: joint accelerations of the true robot at ``(t, q, qd)``."""
    rb.fk_kernel(rp, q, p)
    rb.jacobian_kernel(rp, q, J)
    for i in range(3):
        v[i] = J[i, 0] * qd[0] + J[i, 1] * qd[1] + J[i, 2] * qd[2]
    contact_force_kernel(ep, k_t, k_v, t, p, v, f)
    rb.forward_dynamics_kernel(rp, q, qd, tau, f, qdd, rws)


@nb.njit(**JIT)
def rk4_step_kernel(rp, ep, k_t, k_v, t, h, q, qd, tau, sw, rws):
    """One classical RK4 step of ``(q, qd)`` over ``h`` with ``tau`` held; in place.

    ``sw`` is scratch of shape (14, 3).
    """
    q0, qd0 = sw[0], sw[1]
    k1q, k1v, k2q, k2v, k3q, k3v, k4q, k4v = sw[2], sw[3], sw[4], sw[5], sw[6], sw[7], sw[8], sw[9]
    qs, p, v, f = sw[10], sw[11], sw[12], sw[13]
    J = rws[rb.WS_SIZE:rb.WS_SIZE + 9].reshape((3, 3))
    for i in range(3):
        q0[i] = q[i]
        qd0[i] = qd[i]
    _derivative(rp, ep, k_t, k_v, t, q0, qd0, tau, k1v, p, v, f, J, rws)
    for i in range(3):
        k1q[i] = qd0[i]
        qs[i] = q0[i] + 0.5 * h * k1q[i]
        qd[i] = qd0[i] + 0.5 * h * k1v[i]
    _derivative(rp, ep, k_t, k_v, t + 0.5 * h, qs, qd, tau, k2v, p, v, f, J, rws)
    for i in range(3):
        k2q[i] = qd[i]
        qs[i] = q0[i] + 0.5 * h * k2q[i]
        qd[i] = qd0[i] + 0.5 * h * k2v[i]
    _derivative(rp, ep, k_t, k_v, t + 0.5 * h, qs, qd, tau, k3v, p, v, f, J, rws)
    for i in range(3):
        k3q[i] = qd[i]
        qs[i] = q0[i] + h * k3q[i]
        qd[i] = qd0[i] + h * k3v[i]
    _derivative(rp, ep, k_t, k_v, t + h, qs, qd, tau, k4v, p, v, f, J, rws)
    for i in range(3):
        k4q[i] = qd[i]
        q[i] = q0[i] + h / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i])
        qd[i] = qd0[i] + h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i])


@nb.njit(**JIT)
def simulate_kernel(rp_true, tau_max, limit_torque, ep, k_t, k_v, pp, f_t, f_v,
                    cp, rp_nom, fz, cs, cws, T, substeps, q, qd, log):
    """Run ``log.shape[0]`` control periods from ``(q, qd)``; fill ``log`` (see ``SIGNALS``).

    ``q`` and ``qd`` end as the final state. Returns nothing; the controller
    state ``cs`` ends as after the last step.
    """
    n_steps = log.shape[0]
    sw = np.zeros((14, 3))  # scratch, allocated once per run
    rws = np.zeros(rb.WS_SIZE + 9)
    refs = np.zeros(R_SIZE)
    tau = np.zeros(3)
    f_meas = np.zeros(3)
    p = sw[11]
    v = sw[12]
    f = sw[13]
    J = rws[rb.WS_SIZE:rb.WS_SIZE + 9].reshape((3, 3))
    h = T / substeps
    ns = cs.shape[0]
    n_cent = (ns - cb.S_CENTRES) // 2
    for k in range(n_steps):
        t = k * T
        # sensors: the true contact force at the sampling instant
        rb.fk_kernel(rp_true, q, p)
        rb.jacobian_kernel(rp_true, q, J)
        for i in range(3):
            v[i] = J[i, 0] * qd[0] + J[i, 1] * qd[1] + J[i, 2] * qd[2]
        fn = contact_force_kernel(ep, k_t, k_v, t, p, v, f)
        for i in range(3):
            f_meas[i] = -f[i]  # the sensor reads the force the tip exerts on the surface
        references_kernel(pp, f_t, f_v, t, refs)
        controller_step_kernel(cp, rp_nom, fz, cs, cws, t, q, qd, f_meas, refs, tau)
        sat = 0.0
        if limit_torque:
            for i in range(3):
                if tau[i] > tau_max[i]:
                    tau[i] = tau_max[i]
                    sat = 1.0
                elif tau[i] < -tau_max[i]:
                    tau[i] = -tau_max[i]
                    sat = 1.0
        row = log[k]
        row[L_T] = t
        for i in range(3):
            row[L_Q + i] = q[i]
            row[L_QD + i] = qd[i]
            row[L_TAU + i] = tau[i]
            row[L_P + i] = p[i]
            row[L_PD + i] = refs[R_POS + i]
            row[L_FC + i] = f[i]
            row[L_S + i] = cs[cb.S_S + i]
            row[L_KFZ + i] = cs[cb.S_KFZ + i]
            row[L_E + i] = cs[cb.S_E + i]
            row[L_N + i] = cs[cb.S_NORMAL + i]
        row[L_FN] = fn
        row[L_FD] = refs[R_FORCE]
        row[L_UFAC] = cs[cb.S_UFAC]
        row[L_PL] = cs[cb.S_P]
        row[L_SAT] = sat
        for j in range(n_cent):
            row[N_FIXED_COLS + j] = cs[cb.S_CENTRES + j]
        for j in range(substeps):
            rk4_step_kernel(rp_true, ep, k_t, k_v, t + j * h, h, q, qd, tau, sw, rws)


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
    t0 = time.perf_counter()
    simulate_kernel(system.plant.params, np.asarray(system.plant.tau_max, float), pl["torque_limits"],
                    env.packed(), env.stiffness.times, env.stiffness.values, system.path,
                    system.force_times, system.force_values, ctrl.cp, ctrl.rp, ctrl.fz, ctrl.cs,
                    ctrl.ws, scenario.control_period, scenario["rk4_substeps"], q, qd, log)
    wall = time.perf_counter() - t0
    return Result(log, system, wall)
