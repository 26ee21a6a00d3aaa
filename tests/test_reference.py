"""The compiled loop against a small pure-Python reference of one control step and one RK4 step.

The reference below is written from the paper's equations with numpy, the readable
fuzzy evaluation (``TakagiSugeno.evaluate`` / ``activations``) and
roboticstoolbox-python for every kinematic and dynamic quantity (nominal model in
the controller, perturbed model in the plant), so it shares no compiled code with
the package. The closed loop it produces must match ``simulate`` to 1e-9.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from fuzzy_impedance import scenario
from fuzzy_impedance.scenario import fuzzy_systems
from fuzzy_impedance.simulate import build, simulate

pytest.importorskip("roboticstoolbox")
from oracles import oracle  # noqa: E402

N_STEPS = 150


def unit(v):
    return v / np.linalg.norm(v)


class ReferenceController:
    """Equations (3), (4)-(6), (7), (9)-(13) and (14), one period at a time."""

    def __init__(self, system):
        sc = system.scenario
        c = sc["controller"]
        self.Md, self.Bd, self.Kd = (np.array(c[k]) for k in ("Md", "Bd", "Kd"))
        self.phi, self.Kv = np.array(c["phi"]), np.array(c["Kv"])
        self.T = sc.control_period
        ctrl = system.controller
        self.robust = {"impedance": None, "fsmc": "fuzzy", "fac": None, "fsmc+fac": "fuzzy",
                       "smc-bl": "bl"}[ctrl.name]
        self.fac = ctrl.name in ("fac", "fsmc+fac", "smc-bl")
        env = sc["environment"]
        self.task = SimpleNamespace(planned_normal=system.planned.normal,
                                    path_direction=system.path.direction,
                                    friction_mu=env["friction_mu"],
                                    friction_velocity=env["friction_velocity_m_s"],
                                    nominal_stiffness=env["nominal_stiffness"],
                                    force_threshold=sc["controller.force_threshold_N"])
        self.fz = fuzzy_systems(sc)
        self.robot = oracle(system.nominal)
        self.n_in = -np.asarray(self.task.planned_normal, float)
        self.int_f = np.zeros(3)
        self.int_e = np.zeros(3)
        self.int_de = np.zeros(3)
        self.centres = np.zeros(self.fz["flc"].shape)
        self.act_prev = None
        self.ef_prev = None
        # issue 11: the bumpless start and the dead zone's integral action
        self.bumpless = c["bumpless_start"]
        self.blend = c["bumpless_blend_s"] if self.bumpless else 0.0
        self.ki = c["fac"]["core_integral_m_per_Ns"]
        self.t = 0.0
        self.delta = None
        self.first = True

    def estimate_normal(self, f, v):
        task = self.task
        if np.linalg.norm(f) < task.force_threshold:
            return
        u = unit(f)
        w = v - (v @ u) * u
        wn = np.linalg.norm(w)
        if wn == 0.0:
            self.n_in = u
            return
        # solve |w|^2 = |v_t|^2 / (1 + mu_eff^2) for |v_t| with a bracketing solver
        mu, ve = task.friction_mu, task.friction_velocity
        lo, hi = wn, wn * np.sqrt(1 + mu * mu) + 1.0
        for _ in range(200):
            vt = 0.5 * (lo + hi)
            me = mu * vt / np.hypot(vt, ve)
            if vt / np.sqrt(1 + me * me) < wn:
                lo = vt
            else:
                hi = vt
        me = mu * vt / np.hypot(vt, ve)
        phi = np.arctan(me)
        self.n_in = unit(np.cos(phi) * u - np.sin(phi) * w / wn)

    def step(self, q, qd, f_meas, refs):
        rob = self.robot
        p = rob.fkine(q).t
        J = rob.jacob0(q)[:3]
        v = J @ qd
        jdq = rob.jacob0_dot(q, qd)[:3] @ qd
        H = rob.inertia(q)
        g = rob.gravload(q)
        self.estimate_normal(f_meas, v)
        e1 = self.n_in
        e2 = unit(self.task.path_direction - (self.task.path_direction @ e1) * e1)
        R = np.array([e1, e2, np.cross(e1, e2)])
        p_d, v_d, a_d, f_d, fd_rate = refs.p, refs.v, refs.a, refs.f_d, refs.f_d_rate
        n_plan = np.asarray(self.task.planned_normal, float)
        depth = 1.0 / self.task.nominal_stiffness + 1.0 / self.Kd[0]
        x, xd, fe = R @ p, R @ v, R @ f_meas
        if self.blend > 0:  # the force reference starts at the measured force
            if self.delta is None:
                self.delta = fe[0] - f_d
            if self.t < self.blend:
                f_d = f_d + self.delta * (1 - self.t / self.blend)
                fd_rate = fd_rate - self.delta / self.blend
            self.t += self.T
        x_r = np.r_[e1 @ (p_d - n_plan * f_d * depth), (R @ p_d)[1:]]
        xd_r = np.r_[e1 @ (v_d - n_plan * fd_rate * depth), (R @ v_d)[1:]]
        xdd_r = R @ a_d
        if self.fac:  # outer loop, equations (9)-(12)
            e_f = f_d - fe[0]
            inv, flc = self.fz["inverse_model"], self.fz["flc"]
            de = 0.0 if self.ef_prev is None else e_f - self.ef_prev
            if self.ef_prev is None and self.bumpless:  # u_FAC(0) = f_n(0) / K_d1
                self.centres = self.centres + fe[0] / (self.Kd[0] * flc.output_scale)
            if self.ef_prev is not None:
                pch = inv.evaluate(e_f, de)
                # inside Table 2's dead zone (cores of half-width 1/12): the integral action
                if abs(e_f) <= inv.input_scales[0] / 12 and abs(de) <= inv.input_scales[1] / 12:
                    pch += self.ki / flc.output_scale * e_f * self.T
                self.centres = self.centres + pch * (self.act_prev > 0)
            flc.centres = self.centres
            u = flc.evaluate(e_f, de)
            self.act_prev = flc.activations(e_f, de)
            self.ef_prev = e_f
            x_r[0], xd_r[0], xdd_r[0] = x[0] + u, 0.0, 0.0
        e, de = x - x_r, xd - xd_r
        self.int_f += fe * self.T
        self.int_e += e * self.T
        self.int_de += de * self.T
        e_damp = e.copy()
        if self.fac:
            e_damp[0] = self.int_de[0]
        s = de + (self.Bd * e_damp + self.int_f + self.Kd * self.int_e) / self.Md  # (3)
        if self.first and self.bumpless:  # int(e) starts where s(0) = 0
            self.int_e -= s * self.Md / self.Kd
            s = np.zeros(3)
        self.first = False
        xdd_s = xdd_r - (self.Bd * de + self.Kd * e + fe) / self.Md  # d/dt (6)
        sat = np.clip(s / self.phi, -1.0, 1.0)
        if self.robust == "fuzzy":  # (7), Table 1
            K = self.Kv * np.array([self.fz["fsmc"].evaluate(si) for si in sat])
        elif self.robust == "bl":  # (8)
            K = self.Kv * sat
        else:
            K = np.zeros(3)
        qdd_s = np.linalg.solve(J, R.T @ xdd_s - jdq)
        return np.diag(H) * qdd_s + g + J.T @ (R.T @ (fe - K))  # (14)


def contact_force(env, t, p, v):
    """Force of the surface on the tip (same model, written out)."""
    n = env.plane.normal
    depth = -n @ (p - env.plane.point)
    if depth <= 0:
        return np.zeros(3)
    fn = max(env.stiffness(t) * depth - env.damping * (n @ v), 0.0)
    vt = v - (v @ n) * n
    return fn * n - env.friction_mu * fn * vt / np.sqrt(vt @ vt + env.friction_velocity ** 2)


def reference_loop(system, n_steps):
    plant = oracle(system.plant)
    env = system.environment
    sc = system.scenario
    T = sc.control_period
    ctrl = ReferenceController(system)
    from fuzzy_impedance.trajectory import reference_at

    limits = np.asarray(system.plant.tau_max)

    def accel(t, q, qd, tau):
        J = plant.jacob0(q)[:3]
        f = contact_force(env, t, plant.fkine(q).t, J @ qd)
        return plant.accel(q, qd, tau + J.T @ f)

    q, qd = system.q0.copy(), np.zeros(3)
    qs, taus = [], []
    for k in range(n_steps):
        t = k * T
        J = plant.jacob0(q)[:3]
        f = contact_force(env, t, plant.fkine(q).t, J @ qd)
        refs = reference_at(system.path, system.force, t)
        tau = np.clip(ctrl.step(q, qd, -f, refs), -limits, limits)
        qs.append(q.copy())
        taus.append(tau)
        # one classical RK4 step, torque held
        k1q, k1v = qd, accel(t, q, qd, tau)
        k2q, k2v = qd + T / 2 * k1v, accel(t + T / 2, q + T / 2 * k1q, qd + T / 2 * k1v, tau)
        k3q, k3v = qd + T / 2 * k2v, accel(t + T / 2, q + T / 2 * k2q, qd + T / 2 * k2v, tau)
        k4q, k4v = qd + T * k3v, accel(t + T, q + T * k3q, qd + T * k3v, tau)
        q = q + T / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + T / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return np.array(qs), np.array(taus)


@pytest.mark.parametrize("controller", ["impedance", "fsmc+fac", "smc-bl"])
def test_compiled_loop_matches_pure_python_reference(controller):
    # exact Coulomb sign in the plant, as the toolbox models it; start the path at once
    sc = scenario.load(None, [f"duration_s={N_STEPS / 1000}", "plant.coulomb_velocity_rad_s=0.0",
                              "task.path_start_s=0.0", "task.path_duration_s=0.5",
                              f"controller.name={controller}"])
    system = build(sc)
    res = simulate(build(sc))
    q_ref, tau_ref = reference_loop(system, N_STEPS)
    np.testing.assert_allclose(res["q"], q_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["tau"], tau_ref, rtol=1e-9, atol=1e-8)
    assert np.ptp(res["q"][:, 0]) > 0 or np.ptp(res["q"][:, 1]) > 1e-4  # the arm really moved


def test_default_scenario_identical_to_the_pre_redesign_fingerprint():
    """Every signal of every controller on the default scenario and the metrics equal the
    recorded fingerprint (benchmarks/identity.py: taken before the block redesign,
    regenerated when issue 11 changed the defaults and when issue 10 added the guards'
    signals and the samples): bit for bit on the recording host, to 1e-9 relative on
    another (the C library's last bits)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.identity import differences

    assert differences() == []
