"""Figures of a run (matplotlib, Agg backend; never calls ``show``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import metrics  # noqa: E402


def _save(fig, path, formats=("png",)):
    paths = []
    for ext in formats:
        p = f"{path}.{ext}"
        fig.savefig(p, dpi=110, metadata={"Software": None} if ext == "png" else None)
        paths.append(p)
    plt.close(fig)
    return paths


def force(result, ax=None, label=None):
    """Desired and measured normal force against time."""
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(7, 3.2))
    t = result.t
    if own or label is None:
        ax.plot(t, result["f_d"], "k--", lw=1.2, label="desired $f_d$")
    ax.plot(t, result["f_n"], lw=1.2, label=label or f"measured $f_n$ ({result.system.controller.name})")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normal force [N]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def position_error(result, ax=None, label=None):
    """Tangential tip error (x2 and x3 together) against time, mm."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.2))
    e = np.linalg.norm(metrics.tangential_error(result), axis=1) * 1e3
    ax.plot(result.t, e, lw=1.2, label=label or result.system.controller.name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("tangential error [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def torques(result, ax=None):
    """Joint torques against time, with the torque limits."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.2))
    tau = result["tau"]
    for i in range(3):
        ax.plot(result.t, tau[:, i], lw=1.0, label=f"$\\tau_{i + 1}$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint torque [N m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return ax


def run_figures(result, out_dir, formats=("png",)):
    """The three figures of ``fuzzy-impedance run``; returns the written paths."""
    paths = []
    for name, fn in (("force", force), ("position_error", position_error), ("torques", torques)):
        fig, ax = plt.subplots(figsize=(7, 3.2))
        fn(result, ax=ax)
        ax.set_title(f"{name.replace('_', ' ')} - {result.system.controller.name}", fontsize=10)
        fig.tight_layout()
        paths += _save(fig, f"{out_dir}/{name}", formats)
    return paths
