"""Scenarios as data: everything a run needs, loaded from TOML and validated.

A scenario is the built-in default (``data/default_scenario.toml``, the
paper's section 4 set-up as reconstructed) overlaid with a user's TOML file
and then with dotted command-line overrides (``environment.mismatch_deg=20``).
Every key is declared once in :data:`SCHEMA` (type, unit, allowed range,
meaning); ``docs/scenario.md`` is generated from it (``fuzzy-impedance
scenario --docs``) and a test keeps the two equal. Any unknown key, wrong
type or out-of-range value raises :class:`ScenarioError` naming the key.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from . import fuzzy


class ScenarioError(ValueError):
    """A scenario key or file is invalid; the message names it and what is allowed."""


# ---------------------------------------------------------------------------------------
# schema: key -> (kind, unit, allowed, meaning). Kinds are checked by _check below.
# ---------------------------------------------------------------------------------------
SCHEMA = {
    "duration_s": ("float>0", "s", "> 0", "Simulated time."),
    "control_rate_hz": ("float>0", "Hz", "> 0, at most 100000", "Controller sampling rate (the paper: 1 kHz)."),
    "rk4_substeps": ("int>=1", "-", "integer >= 1", "Fixed RK4 steps of the plant per control period (torque held)."),
    "plant.model": ("choice:puma560", "-", '"puma560"', "Robot model: the first three joints of Corke's PUMA 560, tip at the wrist centre."),
    "plant.perturbation": ("range>0", "-", "[low, high], 0 < low <= high", "True link masses and inertias are the nominal ones times factors drawn uniformly in this range (one per link for masses, one per link for inertias). [1, 1] gives the nominal plant."),
    "plant.seed": ("int>=0", "-", "integer >= 0", "Seed of the perturbation factors."),
    "plant.torque_limits": ("bool", "-", "true / false", "Clip joint torques at the PUMA's peak torques (97.6, 186.4, 89.4 N m) and count the time spent saturated."),
    "plant.joint_friction": ("bool", "-", "true / false", "Viscous and Coulomb joint friction in the true plant (the controllers never model it)."),
    "plant.tip_mass_kg": ("float>=0", "kg", ">= 0", "Point mass lumped at the tip (wrist and tool); known to the nominal model too."),
    "plant.coulomb_velocity_rad_s": ("float>=0", "rad/s", ">= 0", "Coulomb friction of the true plant uses tanh(qd / this) instead of sign(qd); 0 gives the exact, discontinuous sign of the Robotics Toolbox."),
    "environment.stiffness": ("breakpoints>0", "[s, N/m]", "[[t_s, k_N_per_m], ...], times non-decreasing, k > 0", "Stiffness schedule k_e(t) of the actual surface (Figure 5b, reconstructed)."),
    "environment.stiffness_interpolation": ("choice:step,linear", "-", '"step" or "linear"', "Hold each stiffness until the next breakpoint, or interpolate linearly."),
    "environment.nominal_stiffness": ("float>0", "N/m", "> 0", "The stiffness the planner assumes: it places the uncompensated normal reference."),
    "environment.damping_Ns_per_m": ("float>=0", "N s/m", ">= 0", "Normal damping of the surface (0: the paper's pure spring)."),
    "environment.friction_mu": ("float>=0", "-", ">= 0, at most 2", "Coulomb friction coefficient between tip and surface (also known to the normal estimator)."),
    "environment.friction_velocity_m_s": ("float>0", "m/s", "> 0", "Friction regularisation speed: f_t = -mu f_n v_t / sqrt(|v_t|^2 + v^2)."),
    "environment.mismatch_deg": ("float", "deg", "-60 to 60", "Actual plane = planned plane rotated about the axis across the path through the start point; positive rises ahead of the tip."),
    "task.start": ("vec3", "m", "3 numbers, reachable by the robot", "Tip start point on the planned surface, base frame."),
    "task.surface_normal": ("vec3!=0", "-", "non-zero 3-vector", "Outward normal of the planned plane."),
    "task.path_direction": ("vec3!=0", "-", "non-zero 3-vector, not along the surface normal", "Direction of the straight path (projected on the planned plane)."),
    "task.path_length_m": ("float>=0", "m", ">= 0", "Path length."),
    "task.path_start_s": ("float>=0", "s", ">= 0", "Time the path starts."),
    "task.path_duration_s": ("float>0", "s", "> 0", "Duration of the quintic time law."),
    "task.force": ("breakpoints>=0", "[s, N]", "[[t_s, f_N], ...], times non-decreasing, f >= 0", "Desired normal force f_d(t), linear between breakpoints (Figure 5a, reconstructed)."),
    "task.normal": ("choice:estimated,known", "-", '"estimated" or "known"', "Task-frame normal: estimated from the force sensor and mu (the paper, section 2) or the true normal given."),
    "task.elbow": ("choice:up,down", "-", '"up" or "down"', "Inverse-kinematics branch for the start pose."),
    "controller.name": ("choice:impedance,fsmc,fac,fsmc+fac,smc-bl", "-", "impedance, fsmc, fac, fsmc+fac, smc-bl", "Which controller runs (see docs/controllers in README)."),
    "controller.Md": ("vec3>0", "kg", "3 numbers > 0", "Desired inertia, per task direction (x1 normal, x2 path, x3 across)."),
    "controller.Bd": ("vec3>0", "N s/m", "3 numbers > 0", "Desired damping."),
    "controller.Kd": ("vec3>0", "N/m", "3 numbers > 0", "Desired stiffness."),
    "controller.phi": ("vec3>0", "m/s", "3 numbers > 0", "Boundary-layer thickness of the sliding-mode term."),
    "controller.Kv": ("vec3>0", "N", "3 numbers > 0", "Robust-term gains K_v of equation (7)."),
    "controller.force_threshold_N": ("float>0", "N", "> 0", "Below this measured force the normal estimate is held."),
    "controller.fac.inverse_model_scales": ("vec3>0", "[N, N, -]", "3 numbers > 0", "Fuzzy inverse model scaling [e_f half-width, delta e_f half-width, output scale]; paper [8 6; 0.25]."),
    "controller.fac.flc_scales": ("vec3>0", "[N, N, m]", "3 numbers > 0", "FLC scaling [e_f half-width, delta e_f half-width, output scale]; paper [6 6; 0.0005]."),
    "controller.fac.second_input": ("choice:difference,area", "-", '"difference" or "area"', "FAC second input: delta e_f = e_f(kT) - e_f(kT-T), or the trapezoidal area (e_f(kT) + e_f(kT-T)) T / 2."),
    "controller.fac.conjunction": ("choice:product,min", "-", '"product" or "min"', "T-norm of the two-input fuzzy systems."),
    "controller.fuzzy": ("table", "-", "tables fsmc / inverse_model / flc", "Optional overrides of the fuzzy systems (same layout as data/fuzzy_systems.toml): rule tables, centres, cores."),
}

_DEFAULT_FILE = "default_scenario.toml"


def _default_dict():
    text = resources.files("fuzzy_impedance.data").joinpath(_DEFAULT_FILE).read_text()
    d = tomllib.loads(text)
    d.setdefault("controller", {}).setdefault("fuzzy", {})
    return d


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and key not in SCHEMA:
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _set(d, dotted, value):
    parts = dotted.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
        if not isinstance(d, dict):
            raise ScenarioError(f"{dotted}: '{p}' is not a table")
    d[parts[-1]] = value


def _is_num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _check(key, kind, allowed, v):
    def bad(msg=None):
        return ScenarioError(f"{key}: {msg or f'got {v!r}'}; allowed: {allowed}")

    if kind == "bool":
        if not isinstance(v, bool):
            raise bad()
        return v
    if kind == "table":
        if not isinstance(v, dict):
            raise bad()
        return v
    if kind.startswith("choice:"):
        if v not in kind[7:].split(","):
            raise bad()
        return v
    if kind.startswith("int"):
        if not isinstance(v, int) or isinstance(v, bool) or v < int(kind[5:]):
            raise bad()
        return v
    if kind.startswith("float"):
        if not _is_num(v):
            raise bad()
        v = float(v)
        if (kind == "float>0" and v <= 0) or (kind == "float>=0" and v < 0):
            raise bad()
        return v
    if kind.startswith("vec3"):
        if not isinstance(v, list) or len(v) != 3 or not all(_is_num(x) for x in v):
            raise bad()
        v = [float(x) for x in v]
        if kind == "vec3>0" and min(v) <= 0:
            raise bad()
        if kind == "vec3!=0" and not any(v):
            raise bad()
        return v
    if kind == "range>0":
        if not isinstance(v, list) or len(v) != 2 or not all(_is_num(x) for x in v):
            raise bad()
        lo, hi = float(v[0]), float(v[1])
        if not 0 < lo <= hi:
            raise bad()
        return [lo, hi]
    if kind.startswith("breakpoints"):
        if (not isinstance(v, list) or not v
                or not all(isinstance(r, list) and len(r) == 2 and all(_is_num(x) for x in r)
                           for r in v)):
            raise bad()
        rows = [[float(a), float(b)] for a, b in v]
        if any(b[0] < a[0] for a, b in zip(rows, rows[1:])):
            raise bad("breakpoint times must be non-decreasing")
        vals = [r[1] for r in rows]
        if kind == "breakpoints>0" and min(vals) <= 0:
            raise bad(f"values must be > 0, got {min(vals)!r}")
        if kind == "breakpoints>=0" and min(vals) < 0:
            raise bad(f"values must be >= 0, got {min(vals)!r}")
        return rows
    raise AssertionError(kind)  # pragma: no cover - schema typo


_RANGES = {  # extra bounds beyond the kind
    "control_rate_hz": (None, 100000.0),
    "environment.friction_mu": (None, 2.0),
    "environment.mismatch_deg": (-60.0, 60.0),
}


def _validate(d):
    flat = _flatten(d)
    for key in flat:
        if key not in SCHEMA:
            near = [k for k in SCHEMA if k.rsplit(".", 1)[-1] == key.rsplit(".", 1)[-1]]
            hint = f" (did you mean {near[0]}?)" if near else ""
            raise ScenarioError(f"{key}: unknown scenario key{hint}; see docs/scenario.md")
    for key, (kind, _unit, allowed, _doc) in SCHEMA.items():
        if key not in flat:
            raise ScenarioError(f"{key}: missing; allowed: {allowed}")
        v = _check(key, kind, allowed, flat[key])
        lo, hi = _RANGES.get(key, (None, None))
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ScenarioError(f"{key}: got {v!r}; allowed: {allowed}")
        _set(d, key, v)
    n = np.asarray(d["task"]["surface_normal"], float)
    p = np.asarray(d["task"]["path_direction"], float)
    if np.linalg.norm(np.cross(n, p)) < 1e-6 * np.linalg.norm(n) * np.linalg.norm(p):
        raise ScenarioError("task.path_direction: is along task.surface_normal; allowed: a direction "
                            "with a component in the planned plane")
    fuzzy_systems(d)  # rule tables, partitions and scales are checked at load time
    T = d["duration_s"]
    if d["control_rate_hz"] * T < 1:
        raise ScenarioError(f"duration_s: {T} s is shorter than one control period; allowed: "
                            ">= 1 / control_rate_hz")
    return d


def fuzzy_systems(scenario):
    """The three fuzzy systems of a scenario (or its dict): the data file, the
    ``controller.fac`` scales and conjunction, then ``controller.fuzzy`` overrides.

    Returns
    -------
    dict
        ``{"fsmc", "inverse_model", "flc"}`` -> :class:`~fuzzy_impedance.fuzzy.TakagiSugeno`.
    """
    data = scenario.data if isinstance(scenario, Scenario) else scenario
    over = data["controller"]["fuzzy"]
    fac = data["controller"]["fac"]
    unknown = sorted(set(over) - {"fsmc", "inverse_model", "flc"})
    if unknown:
        raise ScenarioError(f"controller.fuzzy.{unknown[0]}: unknown fuzzy system; "
                            "allowed: fsmc, inverse_model, flc")
    base = fuzzy.read_system_dicts()
    # the scenario's outer-loop scaling factors and conjunction are the systems' own
    for name, key in (("inverse_model", "inverse_model_scales"), ("flc", "flc_scales")):
        base[name]["input_scales"] = fac[key][:2]
        base[name]["output_scale"] = fac[key][2]
        base[name]["conjunction"] = fac["conjunction"]
    out = {}
    for name in ("fsmc", "inverse_model", "flc"):
        try:
            out[name] = fuzzy.system_from_dict(name, _deep_update(base[name], over.get(name, {})))
        except ValueError as exc:
            raise ScenarioError(f"controller.fuzzy.{exc}") from None
    return out


def parse_override(text):
    """Parse ``KEY=VALUE``; the value as a TOML value, else as a plain string."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. environment.mismatch_deg=20")
    key, raw = text.split("=", 1)
    key = key.strip()
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def _merge(base, over, prefix=""):
    for k, v in over.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and isinstance(base.get(k), dict) and key not in SCHEMA:
            _merge(base[k], v, key + ".")
        elif isinstance(v, dict) and key == "controller.fuzzy":
            base[k] = _deep_update(base.get(k, {}), v)
        else:
            base[k] = v


def _deep_update(a, b):
    a = copy.deepcopy(a)
    for k, v in b.items():
        a[k] = _deep_update(a.get(k, {}), v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return a


@dataclass(frozen=True)
class Scenario:
    """A resolved, validated scenario: the nested dict of :data:`SCHEMA` keys.

    Use :func:`load` to make one. ``scenario["environment.mismatch_deg"]``
    reads a dotted key; :meth:`to_dict` gives a deep copy, :meth:`to_toml`
    the TOML text that loads back to the same scenario.
    """

    data: dict

    def __getitem__(self, dotted):
        d = self.data
        for p in dotted.split("."):
            d = d[p]
        return copy.deepcopy(d) if isinstance(d, (dict, list)) else d

    @property
    def control_period(self):
        """Control period ``T``, s."""
        return 1.0 / self.data["control_rate_hz"]

    @property
    def n_steps(self):
        """Number of control periods in the run."""
        return int(round(self.data["duration_s"] * self.data["control_rate_hz"]))

    def to_dict(self):
        return copy.deepcopy(self.data)

    def to_toml(self):
        return dumps_toml(self.data)

    def with_overrides(self, **dotted):
        """A new scenario with dotted keys replaced (``"a.b"`` written ``a__b``)."""
        return load(None, [f"{k.replace('__', '.')}={_toml_value(v)}" for k, v in dotted.items()],
                    base=self.data)


def load(path=None, overrides=(), base=None):
    """Load and validate a scenario.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file overlaid on the default (or on ``base``).
    overrides : iterable of str
        ``"dotted.key=VALUE"`` strings applied last (VALUE parsed as TOML).
    base : dict, optional
        Start from this resolved scenario instead of the built-in default.

    Raises
    ------
    ScenarioError
        Unreadable or malformed file, unknown key, wrong type or range.
    """
    d = copy.deepcopy(base) if base is not None else _default_dict()
    if path is not None:
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ScenarioError(f"{path}: cannot read scenario file ({exc.strerror})") from None
        try:
            user = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path}: malformed TOML ({exc})") from None
        _merge(d, user)
    for item in overrides:
        key, value = parse_override(item)
        if key not in SCHEMA and not key.startswith("controller.fuzzy."):
            raise ScenarioError(f"{key}: unknown scenario key; see docs/scenario.md")
        over = {}
        _set(over, key, value)
        _merge(d, over)
    return Scenario(_validate(d))


def default():
    """The built-in default scenario (the paper's section 4, reconstructed)."""
    return load()


# ---------------------------------------------------------------------------------------
# a small TOML writer (the scenario's value types only: tables, str, bool, int, float, lists)
# ---------------------------------------------------------------------------------------
def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k):
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def dumps_toml(d, prefix=""):
    """TOML text for a nested dict (scalars first, then sub-tables)."""
    lines = [f"{_key(k)} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            name = f"{prefix}{_key(k)}"
            body = dumps_toml(v, name + ".")
            if any(not isinstance(x, dict) for x in v.values()) or not v:
                lines.append(f"\n[{name}]")
            lines.append(body)
    return "\n".join(x for x in lines if x != "").strip() + "\n"


def schema_markdown():
    """The scenario reference, ``docs/scenario.md``, generated from :data:`SCHEMA`."""
    dflt = _flatten(_default_dict())
    out = [
        "# Scenario reference",
        "",
        "A scenario is everything one run needs. `fuzzy-impedance scenario --show` prints the",
        "resolved default; a user file (`fuzzy-impedance run my.toml`) overrides any subset of",
        "its keys, and `--set KEY=VALUE` (VALUE parsed as TOML; a bare word is a string)",
        "overrides single keys last. Unknown keys, wrong types and out-of-range values stop",
        "the run with a one-line error naming the key, exit status 2.",
        "",
        "This page is generated from `fuzzy_impedance.scenario.SCHEMA`",
        "(`fuzzy-impedance scenario --docs > docs/scenario.md`); a test keeps it current.",
        "",
        "| key | unit | default | allowed | meaning |",
        "|---|---|---|---|---|",
    ]
    for key, (_kind, unit, allowed, doc) in SCHEMA.items():
        dv = dflt.get(key, {})
        dv = "(none)" if dv == {} else _toml_value(dv)
        out.append(f"| `{key}` | {unit} | `{dv}` | {allowed} | {doc} |")
    out += ["", _RECONSTRUCTION, ""]
    return "\n".join(out)


_RECONSTRUCTION = """## The default scenario: what was reconstructed

The paper's Figures 4 and 5 (trajectory, force profile, stiffness) are lost; the
default rebuilds section 4 so that it exercises everything the text names:

- **Robot**: the 3-DOF PUMA 560 (Corke), true link masses and inertias 10-30 % heavier
  than the model (seeded factors, recorded in `metrics.json`), joint friction in the
  plant only, torque limits on.
- **Surface**: planned as the horizontal plane through the start point
  `[0.4, -0.15, 0.3]` m (joint 1 near 0, the arm in its plane); the real plane is
  rotated 15 degrees about the axis across the path (the y axis here), rising ahead
  of the tip: about 27 mm higher than planned after the 0.1 m path.
- **Path**: 0.1 m radially outwards along +x, quintic time law from t = 1 s to
  t = 7 s. A path along y (a waist rotation) was tried first: the waist's Coulomb
  friction (about 25 N m, some 50 N at the tip) exceeds the robust term's authority
  (K_v = 20 N), so no controller with the paper's gains can hold that path; along x
  the shoulder and elbow carry the motion and the friction is within reach.
- **Force** (Fig. 5a): 5 N at the start (the run starts in contact with that force),
  ramping to 10 N by 1 s, a step to 20 N between 5.0 and 5.2 s.
- **Stiffness** (Fig. 5b): 5000 N/m, stepping to 12000 N/m at 3 s and to 3000 N/m at
  6.5 s; the planner assumes 5000 N/m.
- **Friction**: mu = 0.1 on the surface, regularised below 1 mm/s; the plant's Coulomb
  joint friction is smoothed below 0.01 rad/s.
- **Outer-loop learning rate**: the fuzzy inverse model's output scale is 0.05, not
  the paper's 0.25: with 0.25 the learning loop's integral gain exceeds the stability
  bound of the target impedance and the force limit-cycles (docs/paper-notes.md,
  equation 9). `--set controller.fac.inverse_model_scales=[8,6,0.25]` restores it.
- **Gains**: the paper's, section 4."""
