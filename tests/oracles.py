"""Independent oracles shared by the tests: roboticstoolbox-python models of the plant."""

import numpy as np
import roboticstoolbox as rtb
from spatialmath import SE3

from fuzzy_impedance import robot as rb


def _parallel_axis(v):
    v = np.asarray(v, float)
    return (v @ v) * np.eye(3) - np.outer(v, v)


def oracle(model: rb.RobotModel):
    """3-link DHRobot: first three links of RTB's Puma560 with the model's
    inertial parameters (tip mass folded into link 3), tool at the wrist."""
    full = rtb.models.DH.Puma560()
    links = [full.links[i].copy() for i in range(3)]
    for i, link in enumerate(links):
        link.m = float(model.mass[i])
        link.r = np.array(model.com[i])
        link.I = np.array(model.inertia[i])
        link.Jm = float(model.Jm[i])
        link.G = float(model.G[i])
        link.B = float(model.B[i])
        link.Tc = np.array(model.Tc[i])
    if model.tip_mass > 0:
        l3 = links[2]
        m3, r3, i3 = float(l3.m), np.array(l3.r, float), np.array(l3.I, float)
        mt, pt = model.tip_mass, np.array([0.0, 0.0, model.tip_d])
        m = m3 + mt
        rc = (m3 * r3 + mt * pt) / m
        l3.I = i3 + m3 * _parallel_axis(r3 - rc) + mt * _parallel_axis(pt - rc)
        l3.m = m
        l3.r = rc
    return rtb.DHRobot(links, tool=SE3.Tz(model.tip_d))


