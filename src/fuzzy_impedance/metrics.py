"""Metrics: pure functions over a logged run (one row per control period).

Every metric is a function of a :class:`~fuzzy_impedance.simulate.Result`;
:func:`compute` gathers them into the dict written as ``metrics.json``.
"""

from __future__ import annotations

import numpy as np


def force_error(result):
    """``f_d - f_n`` over the run, N."""
    return result["f_d"] - result["f_n"]


def tangential_error(result):
    """Tangential tip error against the desired path, (n, 3) m.

    The error ``p - p_d`` with its component along the *actual* surface
    normal removed: the ``x2`` and ``x3`` task-frame directions together.
    The normal direction is force-controlled, so its position is not an error.
    """
    n = result.system.environment.plane.normal
    e = result["p"] - result["p_d"]
    return e - np.outer(e @ n, n)


def rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis))


def chattering_index(result):
    """Mean absolute change of the joint torques per control step, N m (sum over joints)."""
    tau = result["tau"]
    if len(tau) < 2:
        return 0.0
    return float(np.mean(np.abs(np.diff(tau, axis=0)).sum(axis=1)))


def compute(result):
    """All metrics of one run as a JSON-ready dict (see README for the keys)."""
    sc = result.system.scenario
    T = sc.control_period
    ef = force_error(result)
    et = np.linalg.norm(tangential_error(result), axis=1)
    tau = result["tau"]
    simulated = sc.n_steps * T
    return {
        "controller": result.system.controller.name,
        "force_rms_error_N": float(rms(ef)),
        "force_max_error_N": float(np.max(np.abs(ef))),
        "position_rms_error_mm": float(rms(et) * 1e3),
        "position_max_error_mm": float(np.max(et) * 1e3),
        "torque_rms_Nm": [float(x) for x in rms(tau)],
        "max_abs_torque_Nm": float(np.max(np.abs(tau))),
        "chattering_Nm_per_step": chattering_index(result),
        "contact_lost_s": float(np.count_nonzero(result["f_n"] <= 0.0) * T),
        "torque_saturated_s": float(np.count_nonzero(result["saturated"] > 0) * T),
        "final_centres": [float(x) for x in result["centres"][-1]] if result.n_centres else [],
        "simulated_s": float(simulated),
        "wall_s": float(result.wall_s),
        "realtime_factor": float(simulated / result.wall_s) if result.wall_s > 0 else float("inf"),
        "perturbation_factors": result.system.plant.perturbation,
        "scenario": sc.to_dict(),
    }


TIMING_KEYS = ("wall_s", "realtime_factor")
"""Keys that depend on the machine, not on the scenario: excluded from reproducibility checks."""
