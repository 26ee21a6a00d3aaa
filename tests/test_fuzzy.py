"""Tests of fuzzy_impedance.fuzzy (Tables 1-3 of the paper).

pyfuzzylite is used as an independent oracle for the readable and the
compiled evaluation.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fuzzy_impedance.fuzzy import (
    Partition,
    RuleTable,
    TakagiSugeno,
    Trapezoid,
    load_systems,
    partition_kernel,
    read_system_dicts,
    system_from_dict,
    ts1_kernel,
    ts2_kernel,
)

fl = pytest.importorskip("fuzzylite")

N_ORACLE = 1000
TOL = 1e-12


@pytest.fixture(scope="module")
def systems():
    return load_systems()


@pytest.fixture(scope="module")
def raw():
    return read_system_dicts()


# ---------------------------------------------------------------------------
# pyfuzzylite oracle
# ---------------------------------------------------------------------------


def _fl_terms(part: Partition):
    terms = []
    for t in part.terms():
        if t.is_triangle:
            terms.append(fl.Triangle(t.name, t.a, t.b, t.d))
        else:
            terms.append(fl.Trapezoid(t.name, t.a, t.b, t.c, t.d))
    return terms


def _fl_engine(ts: TakagiSugeno, conjunction: str | None = None, centres=None):
    """fuzzylite engine equivalent to ``ts`` on *normalised* inputs/outputs."""
    conjunction = conjunction or ts.conjunction
    names = ["e", "de"][: ts.n_inputs]
    ins = [
        fl.InputVariable(name=nm, minimum=-1.0, maximum=1.0, lock_range=True, terms=_fl_terms(p))
        for nm, p in zip(names, ts.inputs)
    ]
    cen = ts.centres if centres is None else np.asarray(centres)
    # one output term per rule cell so that arbitrary (adaptive) centres work
    out_terms, rules = [], []
    for idx in np.ndindex(*ts.shape):
        tname = "c" + "_".join(str(i) for i in idx)
        out_terms.append(fl.Constant(tname, float(cen[idx])))
        ants = " and ".join(f"{nm} is {p.labels[i]}" for nm, p, i in zip(names, ts.inputs, idx))
        rules.append(f"if {ants} then u is {tname}")
    out = fl.OutputVariable(
        name="u", minimum=-1e9, maximum=1e9, lock_range=False,
        aggregation=None, defuzzifier=fl.WeightedAverage(), terms=out_terms,
    )
    tnorm = fl.AlgebraicProduct() if conjunction == "product" else fl.Minimum()
    block = fl.RuleBlock(name="rules", conjunction=tnorm, activation=fl.General())
    engine = fl.Engine(name=ts.name, input_variables=ins, output_variables=[out], rule_blocks=[block])
    block.rules = [fl.Rule.create(r, engine) for r in rules]
    return engine


def _fl_engine_labelled(ts: TakagiSugeno):
    """Oracle written with the paper's consequent labels (``then u is Z``)."""
    names = ["e", "de"]
    ins = [
        fl.InputVariable(name=nm, minimum=-1.0, maximum=1.0, lock_range=True, terms=_fl_terms(p))
        for nm, p in zip(names, ts.inputs)
    ]
    out = fl.OutputVariable(
        name="u", minimum=-1.0, maximum=1.0, lock_range=False, aggregation=None,
        defuzzifier=fl.WeightedAverage(),
        terms=[fl.Constant(k, v) for k, v in ts.output_singletons.items()],
    )
    block = fl.RuleBlock(name="rules", conjunction=fl.AlgebraicProduct(), activation=fl.General())
    engine = fl.Engine(input_variables=ins, output_variables=[out], rule_blocks=[block])
    block.rules = [
        fl.Rule.create(f"if e is {rl} and de is {cl} then u is {lab}", engine)
        for _, _, rl, cl, lab in ts.table.cells()
    ]
    return engine


def _fl_eval(engine, ts: TakagiSugeno, *x):
    for var, xv, s in zip(engine.input_variables, x, ts.input_scales):
        var.value = min(1.0, max(-1.0, xv / s))  # clipped normalised input
    engine.process()
    return float(engine.output_variables[0].value) * ts.output_scale


def _random_inputs(ts: TakagiSugeno, rng):
    # cover the universe and a bit outside (saturation)
    return [rng.uniform(-1.3, 1.3, N_ORACLE) * s for s in ts.input_scales]


def _variant(ts: TakagiSugeno, conjunction: str, centres=None) -> TakagiSugeno:
    return TakagiSugeno(
        ts.inputs, ts.table, ts.output_singletons if centres is None else centres,
        input_scales=ts.input_scales, output_scale=ts.output_scale,
        conjunction=conjunction, name=ts.name,
    )


def _compiled_eval(ts: TakagiSugeno, *x):
    c = ts.compiled()
    ws = c.workspace()
    if ts.n_inputs == 1:
        return ts1_kernel(c.cores[0], c.centres, c.input_scales[0], c.output_scale, x[0], ws[0])
    return ts2_kernel(
        c.cores[0], c.cores[1], c.centres, c.input_scales[0], c.input_scales[1],
        c.output_scale, c.conj_min, x[0], x[1], ws[0], ws[1], ws[2],
    )


def _check_against_oracle(ts: TakagiSugeno, engine, seed: int):
    rng = np.random.default_rng(seed)
    xs = _random_inputs(ts, rng)
    c = ts.compiled()
    ws = c.workspace()
    ref = np.array([_fl_eval(engine, ts, *p) for p in zip(*xs)])
    readable = np.array([ts.evaluate(*p) for p in zip(*xs)])
    comp = np.array([c.evaluate(*p, ws=ws) for p in zip(*xs)])
    vec = np.asarray(ts.evaluate(*xs))
    assert np.all(np.isfinite(ref))
    np.testing.assert_allclose(readable, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(comp, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(vec, readable, rtol=0, atol=TOL)


@pytest.mark.parametrize("conjunction", ["product", "min"])
def test_fsmc_matches_fuzzylite(systems, conjunction):
    ts = _variant(systems["fsmc"], conjunction)
    _check_against_oracle(ts, _fl_engine(ts), seed=1)


@pytest.mark.parametrize("conjunction", ["product", "min"])
def test_inverse_model_matches_fuzzylite(systems, conjunction):
    ts = _variant(systems["inverse_model"], conjunction)
    _check_against_oracle(ts, _fl_engine(ts), seed=2)


def test_inverse_model_matches_fuzzylite_with_paper_labels(systems):
    ts = systems["inverse_model"]
    _check_against_oracle(ts, _fl_engine_labelled(ts), seed=3)


@pytest.mark.parametrize("conjunction", ["product", "min"])
def test_flc_random_centres_match_fuzzylite(systems, conjunction):
    rng = np.random.default_rng(4)
    centres = rng.uniform(-1.0, 1.0, systems["flc"].shape)
    ts = _variant(systems["flc"], conjunction, centres=centres)
    _check_against_oracle(ts, _fl_engine(ts), seed=5)
    # the same through the centres setter of the loaded (labelled) system
    ts2 = copy.deepcopy(systems["flc"])
    ts2.centres = centres
    _check_against_oracle(ts2, _fl_engine(ts2, conjunction="product"), seed=6)


# ---------------------------------------------------------------------------
# Table 2 and Table 3 structure
# ---------------------------------------------------------------------------

PAPER_TABLE2 = {
    "PH": "Z  Z  PL PL PM PH PH",
    "PM": "NL Z  PL PL PM PM PH",
    "PL": "NM NL Z  PL PL PH PH",
    "Z": "NH NM NL Z  PL PM PH",
    "NL": "NH NM NL NL Z  PL PM",
    "NM": "NH NM NM NL NL Z  PL",
    "NH": "NH NH NM NL NL Z  Z",
}
LABELS7 = ["NH", "NM", "NL", "Z", "PL", "PM", "PH"]
VAL7 = dict(zip(LABELS7, [-1, -2 / 3, -1 / 3, 0, 1 / 3, 2 / 3, 1]))


def test_inverse_model_core_outputs_are_consequents(systems):
    ts = systems["inverse_model"]
    c = ts.compiled()
    ws = c.workspace()
    for rl, row in PAPER_TABLE2.items():
        for cl, lab in zip(LABELS7, row.split()):
            i, j = ts.inputs[0].index(rl), ts.inputs[1].index(cl)
            cores1, cores2 = ts.inputs[0].cores, ts.inputs[1].cores
            want = VAL7[lab] * 0.25
            # core centre and both core ends (in physical units)
            for t in (0.0, 0.5, 1.0):
                x1 = ((1 - t) * cores1[i, 0] + t * cores1[i, 1]) * 8.0
                x2 = 0.5 * (cores2[j, 0] + cores2[j, 1]) * 6.0
                assert ts.evaluate(x1, x2) == want
                assert c.evaluate(x1, x2, ws=ws) == want
                assert ws[0][i, j] == 1.0 and ws[0].sum() == 1.0
            assert ts.table.cell(rl, cl) == lab
            assert ts.rule_labels[i, j] == lab


def test_inverse_model_layout(systems):
    ts = systems["inverse_model"]
    assert ts.input_scales == (8.0, 6.0) and ts.output_scale == 0.25
    assert ts.inputs[0].labels == tuple(LABELS7)
    np.testing.assert_allclose(ts.inputs[0].cores[3], [-1 / 12, 1 / 12], atol=1e-15)
    np.testing.assert_allclose(ts.inputs[0].cores[0], [-1, -11 / 12], atol=1e-15)
    # internal row 0 is NH (last row of the paper's table)
    assert list(ts.rule_labels[0]) == PAPER_TABLE2["NH"].split()
    assert list(ts.rule_labels[-1]) == PAPER_TABLE2["PH"].split()
    s = str(ts)
    assert "PH         | Z  Z  PL PL PM PH PH" in s


def test_flc_layout(systems):
    ts = systems["flc"]
    assert ts.adaptive and ts.shape == (3, 3)
    assert np.all(ts.centres == 0.0)
    assert ts.inputs[0].labels == ("N", "Z", "P")
    np.testing.assert_array_equal(ts.inputs[0].cores, [[-1, -0.6], [-0.2, 0.2], [0.6, 1]])
    # C11: e_f is P (internal row 2), delta e_f is N (column 0)
    assert ts.rule_labels[2, 0] == "C11" and ts.rule_labels[0, 2] == "C33"
    assert ts.input_scales == (6.0, 6.0) and ts.output_scale == 0.0005
    with pytest.raises(ValueError):
        ts.centres[0, 0] = 1.0  # read-only view


# ---------------------------------------------------------------------------
# Table 1 transfer characteristic
# ---------------------------------------------------------------------------


def test_fsmc_transfer_characteristic(systems):
    ts = systems["fsmc"]
    x, y = ts.transfer_curve(4001, span=1.5)
    np.testing.assert_allclose(y, -y[::-1], rtol=0, atol=1e-15)  # odd
    assert np.all(np.diff(y) >= 0.0)  # monotone non-decreasing
    assert np.all(y[np.abs(x) >= 1.0] == np.sign(x[np.abs(x) >= 1.0]))  # exact saturation
    for v in (1.0, 1.5, 10.0, math.inf):
        assert ts.evaluate(v) == 1.0 and ts.evaluate(-v) == -1.0
        assert _compiled_eval(ts, v) == 1.0 and _compiled_eval(ts, -v) == -1.0
    h = 1e-4
    slope0 = (ts.evaluate(h) - ts.evaluate(-h)) / (2 * h)
    slope1 = (ts.evaluate(1 - h) - ts.evaluate(1 - 3 * h)) / (2 * h)
    assert slope0 > 1.0 and slope1 < 1.0
    assert slope0 == pytest.approx(2.2) and slope1 == pytest.approx(0.375)
    assert np.all(np.abs(y) <= 1.0)


# ---------------------------------------------------------------------------
# Memberships
# ---------------------------------------------------------------------------

reals = st.floats(allow_nan=False, allow_infinity=True)


@settings(max_examples=200, deadline=None)
@given(x=reals)
def test_memberships_partition_of_unity(systems, x):
    for name in ("fsmc", "inverse_model", "flc"):
        for p in systems[name].inputs:
            mu = p.memberships(x)
            assert mu.shape == (len(p),)
            assert np.all((mu >= 0.0) & (mu <= 1.0))
            assert abs(mu.sum() - 1.0) <= 1e-15
            assert np.count_nonzero(mu) <= 2
            ws = np.empty(len(p))
            k = partition_kernel(np.ascontiguousarray(p.cores), x, ws)
            np.testing.assert_array_equal(ws, mu)  # bit-identical
            assert mu[k] > 0.0
            np.testing.assert_array_equal(p.memberships(np.array([x, x]))[1], mu)  # vectorised


@st.composite
def partitions(draw):
    n = draw(st.integers(1, 9))
    pts = sorted(draw(st.lists(st.floats(-1, 1), min_size=2 * n, max_size=2 * n, unique=True)))
    cores = np.array(pts).reshape(n, 2)
    if draw(st.booleans()):
        cores[:, 1] = cores[:, 0]  # triangles
    return Partition([f"L{i}" for i in range(n)], cores)


@settings(max_examples=200, deadline=None)
@given(p=partitions(), x=reals)
def test_random_partitions_sum_to_one(p, x):
    mu = p.memberships(x)
    assert np.all((mu >= 0.0) & (mu <= 1.0))
    assert abs(mu.sum() - 1.0) <= 1e-12
    ws = np.empty(len(p))
    partition_kernel(np.ascontiguousarray(p.cores), x, ws)
    np.testing.assert_array_equal(ws, mu)


def test_trapezoid_nan_and_inf():
    t = Trapezoid(-0.5, -0.1, 0.1, 0.5)
    assert math.isnan(t.membership(math.nan))
    assert t.membership(math.inf) == 0.0 and t.membership(-math.inf) == 0.0
    assert t.membership(0.3) == pytest.approx(0.5)
    left = Trapezoid(-math.inf, -1.0, -0.5, 0.0)
    right = Trapezoid(0.0, 0.5, 1.0, math.inf)
    assert left.membership(-math.inf) == 1.0 and left.membership(math.inf) == 0.0
    assert right.membership(math.inf) == 1.0 and right.membership(-math.inf) == 0.0
    mu = right.membership(np.array([np.nan, -np.inf, 0.25, 0.75, np.inf]))
    assert math.isnan(mu[0])
    np.testing.assert_array_equal(mu[1:], [0.0, 0.5, 1.0, 1.0])
    # same values as fuzzylite's Trapezoid
    ft = fl.Trapezoid("t", -0.5, -0.1, 0.1, 0.5)
    for x in np.linspace(-0.7, 0.7, 57):
        assert t.membership(x) == ft.membership(float(x))
    with pytest.raises(ValueError):
        Trapezoid(0.0, -1.0, 0.5, 1.0)


def test_nan_propagates(systems):
    p = systems["inverse_model"].inputs[0]
    assert np.all(np.isnan(p.memberships(math.nan)))
    ws = np.zeros(len(p))
    assert partition_kernel(np.ascontiguousarray(p.cores), math.nan, ws) == -1
    assert np.all(np.isnan(ws))
    for name in ("inverse_model", "flc"):
        ts = systems[name]
        assert math.isnan(ts.evaluate(math.nan, 0.0))
        assert math.isnan(_compiled_eval(ts, 0.0, math.nan))
        assert np.all(np.isnan(ts.activations(math.nan, 1.0)))
    assert math.isnan(systems["fsmc"].evaluate(math.nan))
    assert math.isnan(_compiled_eval(systems["fsmc"], math.nan))


# ---------------------------------------------------------------------------
# Activations
# ---------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(x1=st.floats(-20, 20), x2=st.floats(-20, 20), conj=st.sampled_from(["product", "min"]))
def test_activations(systems, x1, x2, conj):
    for name in ("inverse_model", "flc"):
        ts = _variant(systems[name], conj) if conj != "product" else systems[name]
        act = ts.activations(x1, x2)
        mu1 = ts.inputs[0].memberships(x1 / ts.input_scales[0])
        mu2 = ts.inputs[1].memberships(x2 / ts.input_scales[1])
        fired = (mu1[:, None] > 0) & (mu2[None, :] > 0)
        np.testing.assert_array_equal(act > 0, fired)
        assert np.all(act >= 0) and np.all(act <= 1)
        if conj == "product":
            assert abs(act.sum() - 1.0) <= 1e-12
        c = ts.compiled()
        ws = c.workspace()
        y = c.evaluate(x1, x2, ws=ws)
        np.testing.assert_allclose(ws[0], act, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(ws[0] > 0, fired)
        assert abs(y - ts.evaluate(x1, x2)) <= TOL


def test_conj_min_accepts_int(systems):
    ts = _variant(systems["inverse_model"], "min")
    c = ts.compiled()
    act, m1, m2 = c.workspace()
    for x1, x2 in [(1.3, -2.2), (-7.9, 0.4), (3.0, 5.9)]:
        y_int = ts2_kernel(c.cores[0], c.cores[1], c.centres, 8.0, 6.0, 0.25, 1, x1, x2, act, m1, m2)
        assert abs(y_int - ts.evaluate(x1, x2)) <= TOL


# ---------------------------------------------------------------------------
# Construction and loading errors
# ---------------------------------------------------------------------------


def test_load_default_systems(systems):
    assert set(systems) == {"fsmc", "inverse_model", "flc"}
    assert systems["fsmc"].n_inputs == 1 and systems["inverse_model"].shape == (7, 7)
    for ts in systems.values():
        assert isinstance(str(ts), str) and ts.name in str(ts)


def test_unknown_label(raw):
    d = copy.deepcopy(raw["inverse_model"])
    d["rules"][2][3] = "PX"
    with pytest.raises(ValueError, match=r"^inverse_model\.rules\[2\]\[3\]: unknown label 'PX'; allowed: NH, NM"):
        system_from_dict("inverse_model", d)
    d = copy.deepcopy(raw["fsmc"])
    d["rules"][4] = "PX"
    with pytest.raises(ValueError, match=r"^fsmc\.rules\[4\]: unknown label 'PX'"):
        system_from_dict("fsmc", d)
    d = copy.deepcopy(raw["flc"])
    d["rule_rows"][1] = "Q"
    with pytest.raises(ValueError, match=r"^flc\.rule_rows\[1\]: unknown label 'Q'"):
        system_from_dict("flc", d)


def test_wrong_shape(raw):
    d = copy.deepcopy(raw["inverse_model"])
    del d["rules"][-1]
    with pytest.raises(ValueError, match=r"^inverse_model\.rules: expected 7 rows"):
        system_from_dict("inverse_model", d)
    d = copy.deepcopy(raw["inverse_model"])
    d["rules"][4].append("Z")
    with pytest.raises(ValueError, match=r"^inverse_model\.rules\[4\]: expected 7 entries"):
        system_from_dict("inverse_model", d)
    d = copy.deepcopy(raw["flc"])
    d["inputs"][1]["cores"] = [[-1.0, -0.6], [0.6, 1.0]]
    with pytest.raises(ValueError, match=r"^flc\.inputs\[1\]\.cores: expected 3"):
        system_from_dict("flc", d)
    d = copy.deepcopy(raw["flc"])
    d["inputs"][0]["cores"][1] = [-0.7, 0.2]
    with pytest.raises(ValueError, match=r"^flc\.inputs\[0\]\.cores\[1\]: cores must be sorted"):
        system_from_dict("flc", d)
    d = copy.deepcopy(raw["flc"])
    d["input_scales"] = [6.0]
    with pytest.raises(ValueError, match=r"^flc\.input_scales: expected 2"):
        system_from_dict("flc", d)


@pytest.mark.parametrize(
    "key, value, pattern",
    [
        ("input_scales", [8.0, 0.0], r"^inverse_model\.input_scales\[1\]: scaling factor must be a positive"),
        ("input_scales", [-8.0, 6.0], r"^inverse_model\.input_scales\[0\]: scaling factor must be a positive"),
        ("output_scale", -0.25, r"^inverse_model\.output_scale: scaling factor must be a positive"),
        ("output_scale", "abc", r"^inverse_model\.output_scale: scaling factor"),
        ("conjunction", "max", r"^inverse_model\.conjunction: expected one of product, min"),
        ("ouput_scale", 1.0, r"^inverse_model: unknown key\(s\) ouput_scale"),
    ],
)
def test_bad_scalars(raw, key, value, pattern):
    d = copy.deepcopy(raw["inverse_model"])
    d[key] = value
    with pytest.raises(ValueError, match=pattern):
        system_from_dict("inverse_model", d)


def test_load_systems_from_path(tmp_path):
    src = (tmp_path / "ok.toml")
    src.write_text(
        '[one]\ninput_scales = [2.0]\noutput_scale = 3.0\nrule_rows = ["N", "P"]\n'
        'rules = ["N", "P"]\noutput_singletons = { N = -1, P = "1/2" }\n'
        '[[one.inputs]]\nlabels = ["N", "P"]\ncentres = [-1, 1]\n'
    )
    ts = load_systems(src)["one"]
    assert ts.evaluate(0.0) == pytest.approx(3.0 * (-0.5 + 0.25))
    bad = tmp_path / "bad.toml"
    bad.write_text(src.read_text().replace('rules = ["N", "P"]', 'rules = ["N", "X"]'))
    with pytest.raises(ValueError, match=r"^one\.rules\[1\]: unknown label 'X'"):
        load_systems(bad)


def test_direct_construction():
    p = Partition.from_centres(["N", "Z", "P"], [-1, 0, 1], 0.25, name="x")
    np.testing.assert_array_equal(p.cores, [[-1, -0.75], [-0.25, 0.25], [0.75, 1]])
    table = RuleTable(["P", "Z", "N"], None, ["N", "Z", "P"])  # reversed rows: u = -x
    ts = TakagiSugeno([p], table, {"N": -1.0, "Z": 0.0, "P": 1.0}, input_scales=[2.0])
    assert ts.evaluate(2.0) == -1.0 and ts.evaluate(0.0) == 0.0
    np.testing.assert_array_equal(ts.centres, [1.0, 0.0, -1.0])
    with pytest.raises(ValueError, match="cores"):
        Partition(["A", "B"], [[-1, 0.5], [0.5, 1]])  # touching cores
    with pytest.raises(ValueError, match="within"):
        Partition(["A"], [[-1.5, 1]])
    with pytest.raises(ValueError, match="duplicate"):
        Partition(["A", "A"], [[-1, -1], [1, 1]])
    X1, X2, Y = load_systems()["inverse_model"].surface(9)
    assert Y.shape == (9, 9) and Y[0, 0] == -0.25 and Y[-1, -1] == 0.25
