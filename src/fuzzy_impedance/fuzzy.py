"""Zero-order Takagi-Sugeno fuzzy systems (one or two inputs).

This module provides the fuzzy systems of Marques, Baptista and Sa da Costa
(2004), "A fuzzy integrated approach to impedance control of robot
manipulators":

* Table 1 -- the fuzzy sliding-mode controller (FSMC), one input
  ``s~ = sat(s/phi)``, seven labels, ``IF s~ is X THEN u~ is X``;
* Table 2 -- the fuzzy inverse model of the FMRLC learning mechanism,
  7 x 7 rules over ``e_f`` (rows) and ``delta e_f`` (columns);
* Table 3 -- the adaptive fuzzy logic controller (FLC), 3 x 3 rules whose
  consequent singletons ``C11 .. C33`` are changed at run time.

"All the fuzzy systems are Takagi-Sugeno type, with a fuzzy partition at the
antecedents, trapezoidal shape and singletons at the consequents."

The module has two layers.

Readable layer (pure numpy, fuzzylite-style)
    :class:`Trapezoid` terms, :class:`Partition` (a fuzzy partition of the
    normalised universe ``[-1, 1]``), :class:`RuleTable` (rule table laid out
    as in the paper) and :class:`TakagiSugeno` (the inference system, with
    :meth:`TakagiSugeno.evaluate` as the reference implementation).
    :func:`load_systems` reads ``data/fuzzy_systems.toml``.

Compiled layer (the simulation hot path)
    :func:`partition_kernel`, :func:`ts1_kernel` and :func:`ts2_kernel` are
    allocation-free ``numba.njit`` functions over plain ``float64`` arrays.
    :meth:`TakagiSugeno.compiled` returns the arrays they need.
    :func:`ts1_flat` and :func:`ts2_flat` are the same evaluations over tables
    packed in one flat array at given offsets (the controller's layout),
    inlined into their callers.

Conventions
-----------
Fuzzy partition
    A partition of ``n`` labels is given by its *cores*, an ``(n, 2)`` array
    of rows ``[a_i, b_i]`` with ``-1 <= a_i <= b_i < a_{i+1} <= 1``
    (triangles have ``a_i == b_i``). Term ``i`` is 1 on ``[a_i, b_i]``, rises
    linearly from ``b_{i-1}`` to ``a_i`` and falls linearly from ``b_i`` to
    ``a_{i+1}``; the first term is 1 for ``x <= b_0`` and the last one is 1
    for ``x >= a_{n-1}`` (shoulders). Memberships therefore sum to one
    everywhere and at most two adjacent terms are non-zero.
Normalisation
    Physical inputs are divided by their input scaling factor and clipped to
    ``[-1, 1]`` (the system saturates outside its universe). The normalised
    output is multiplied by the output scaling factor.
Non-finite inputs
    ``+inf``/``-inf`` saturate like any out-of-universe value (shoulder term
    1, the others 0). ``nan`` propagates: every membership, every rule
    activation and the output are ``nan`` (this matches fuzzylite).
Rule order
    Internally every array indexed by labels (memberships, activations,
    consequent centres) follows the *partition's label order*, which is
    ascending along the universe (``NH, NM, ..., PH``). The paper lists the
    rows of Tables 2 and 3 from ``PH``/``P`` down to ``NH``/``N``; the TOML
    file stores the tables exactly as printed in the paper, together with the
    row and column label lists, and :class:`TakagiSugeno` re-orders them.
    ``centres[i, j]`` is the consequent of the rule
    ``IF x1 is inputs[0].labels[i] AND x2 is inputs[1].labels[j]``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import numba
import numpy as np

__all__ = [
    "Trapezoid",
    "Partition",
    "RuleTable",
    "TakagiSugeno",
    "CompiledTS",
    "partition_kernel",
    "ts1_kernel",
    "ts2_kernel",
    "system_from_dict",
    "read_system_dicts",
    "load_systems",
    "DEFAULT_TOML",
]

#: Name of the packaged TOML file holding Tables 1-3.
DEFAULT_TOML = "fuzzy_systems.toml"

_CONJUNCTIONS = ("product", "min")


# ---------------------------------------------------------------------------
# Readable layer
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Trapezoid:
    """Trapezoidal membership function with vertices ``a <= b <= c <= d``.

    Parameters
    ----------
    a, b : float
        Bottom-left and top-left vertices. ``a = -inf`` makes a left
        shoulder (membership 1 for every ``x <= c``).
    c, d : float
        Top-right and bottom-right vertices. ``d = +inf`` makes a right
        shoulder (membership 1 for every ``x >= b``).
    name : str, optional
        Linguistic label of the term.

    Notes
    -----
    A triangle is the special case ``b == c``. The definition is the one of
    fuzzylite's ``Trapezoid``::

        mu(x) = 0                    x < a or x > d
                (x - a) / (b - a)    a <= x < b      (1 if a == -inf)
                1                    b <= x <= c
                (d - x) / (d - c)    c < x <= d      (1 if d == +inf)

    ``mu(nan)`` is ``nan``; ``mu(-inf)`` is 1 only for a left shoulder and
    ``mu(+inf)`` is 1 only for a right shoulder, 0 otherwise.
    """

    a: float
    b: float
    c: float
    d: float
    name: str = ""

    def __post_init__(self) -> None:
        v = (self.a, self.b, self.c, self.d)
        if any(math.isnan(float(t)) for t in v):
            raise ValueError(f"Trapezoid {self.name!r}: vertices must not be nan, got {v}")
        if not (self.a <= self.b <= self.c <= self.d):
            raise ValueError(
                f"Trapezoid {self.name!r}: vertices must satisfy a <= b <= c <= d, got {v}"
            )
        if math.isinf(self.b) or math.isinf(self.c):
            raise ValueError(f"Trapezoid {self.name!r}: core vertices b, c must be finite, got {v}")

    @property
    def is_triangle(self) -> bool:
        """True when the core reduces to a single point (``b == c``)."""
        return self.b == self.c

    def membership(self, x: Any) -> np.ndarray | float:
        """Evaluate the membership degree at ``x``.

        Parameters
        ----------
        x : float or array_like
            Point(s) of the universe (any real, ``+-inf`` or ``nan``).

        Returns
        -------
        float or numpy.ndarray
            Membership degree(s) in ``[0, 1]`` (``nan`` where ``x`` is
            ``nan``); a float for scalar input.
        """
        xa = np.asarray(x, dtype=float)
        a, b, c, d = float(self.a), float(self.b), float(self.c), float(self.d)
        if xa.ndim == 0:
            return self._scalar(float(xa), a, b, c, d)
        mu = np.zeros_like(xa)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            mu = np.where((xa >= b) & (xa <= c), 1.0, mu)
            if a == -math.inf:
                mu = np.where(xa < b, 1.0, mu)
            else:
                mu = np.where((xa >= a) & (xa < b), (xa - a) / (b - a), mu)
            if d == math.inf:
                mu = np.where(xa > c, 1.0, mu)
            else:
                mu = np.where((xa > c) & (xa <= d), (d - xa) / (d - c), mu)
        return np.where(np.isnan(xa), np.nan, mu)

    @staticmethod
    def _scalar(x: float, a: float, b: float, c: float, d: float) -> float:
        """Scalar membership, same arithmetic as the vectorised branch."""
        if math.isnan(x):
            return math.nan
        if b <= x <= c:
            return 1.0
        if x < b:
            if a == -math.inf:
                return 1.0
            return (x - a) / (b - a) if x >= a else 0.0
        if d == math.inf:
            return 1.0
        return (d - x) / (d - c) if x <= d else 0.0


class Partition:
    """Fuzzy partition of the normalised universe ``[-1, 1]``.

    Parameters
    ----------
    labels : sequence of str
        Linguistic labels in ascending order along the universe
        (e.g. ``["NH", "NM", "NL", "Z", "PL", "PM", "PH"]``).
    cores : array_like, shape (n, 2)
        Core interval ``[a_i, b_i]`` of each label, with
        ``-1 <= a_0 <= b_0 < a_1 <= b_1 < ... <= b_{n-1} <= 1``.
        Triangles have ``a_i == b_i``.
    name : str, optional
        Name of the (normalised) linguistic variable, e.g. ``"e_f"``.

    Raises
    ------
    ValueError
        If labels are empty/duplicated or cores are not an ordered, strictly
        separated set of intervals inside ``[-1, 1]``. Messages start with the
        offending key (``labels``, ``cores[i]``).

    Notes
    -----
    Term ``i`` equals ``Trapezoid(b_{i-1}, a_i, b_i, a_{i+1})`` with
    ``b_{-1} = -inf`` and ``a_n = +inf`` (shoulders), so that memberships sum
    to one for every ``x``. :meth:`memberships` clips ``x`` to ``[-1, 1]``.
    """

    def __init__(self, labels: Sequence[str], cores: Any, name: str = "") -> None:
        labels = tuple(labels)
        if len(labels) == 0:
            raise ValueError("labels: a partition needs at least one label")
        for i, lab in enumerate(labels):
            if not isinstance(lab, str) or not lab:
                raise ValueError(f"labels[{i}]: label must be a non-empty string, got {lab!r}")
        dup = sorted({lab for lab in labels if labels.count(lab) > 1})
        if dup:
            raise ValueError(f"labels: duplicate label(s) {', '.join(dup)}")
        try:
            arr = np.array(cores, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"cores: must be numeric [a, b] pairs ({exc})") from None
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError(f"cores: expected shape (n, 2) of [a, b] pairs, got shape {arr.shape}")
        if arr.shape[0] != len(labels):
            raise ValueError(
                f"cores: expected {len(labels)} [a, b] pairs (one per label), got {arr.shape[0]}"
            )
        for i, (a, b) in enumerate(arr):
            if not (np.isfinite(a) and np.isfinite(b)):
                raise ValueError(f"cores[{i}]: core of {labels[i]!r} must be finite, got [{a}, {b}]")
            if a < -1.0 or b > 1.0:
                raise ValueError(
                    f"cores[{i}]: core of {labels[i]!r} must lie within [-1, 1], got [{a}, {b}]"
                )
            if a > b:
                raise ValueError(f"cores[{i}]: core of {labels[i]!r} needs a <= b, got [{a}, {b}]")
            if i > 0 and not (arr[i - 1, 1] < a):
                raise ValueError(
                    f"cores[{i}]: cores must be sorted and separated: core of {labels[i]!r} "
                    f"starts at {a}, not after the end {arr[i - 1, 1]} of {labels[i - 1]!r}"
                )
        arr.setflags(write=False)
        self.labels: tuple[str, ...] = labels
        self.cores: np.ndarray = arr
        self.name: str = str(name)
        self._terms = self._make_terms()

    @classmethod
    def from_centres(
        cls,
        labels: Sequence[str],
        centres: Sequence[float],
        core_halfwidth: float = 0.0,
        name: str = "",
    ) -> Partition:
        """Build a partition from label centres and a common core half-width.

        Parameters
        ----------
        labels : sequence of str
            Labels in ascending order.
        centres : sequence of float
            Strictly increasing centre of each label in ``[-1, 1]``.
        core_halfwidth : float, default 0.0
            Half-width ``h`` of the flat cores: core ``i`` is
            ``[c_i - h, c_i + h]`` clipped to ``[-1, 1]``. ``h = 0`` gives
            triangles.
        name : str, optional
            Variable name.

        Returns
        -------
        Partition
        """
        c = np.array(centres, dtype=float)
        if c.ndim != 1 or c.size != len(tuple(labels)):
            raise ValueError(
                f"centres: expected {len(tuple(labels))} numbers (one per label), got shape {c.shape}"
            )
        if not np.all(np.isfinite(c)) or np.any(np.diff(c) <= 0.0):
            raise ValueError(f"centres: must be finite and strictly increasing, got {c.tolist()}")
        h = float(core_halfwidth)
        if not (np.isfinite(h) and h >= 0.0):
            raise ValueError(f"core_halfwidth: must be a finite number >= 0, got {core_halfwidth!r}")
        cores = np.column_stack([np.clip(c - h, -1.0, 1.0), np.clip(c + h, -1.0, 1.0)])
        return cls(labels, cores, name=name)

    def __len__(self) -> int:
        return len(self.labels)

    def __repr__(self) -> str:
        return f"Partition({list(self.labels)!r}, {self.cores.tolist()!r}, name={self.name!r})"

    def index(self, label: str) -> int:
        """Position of ``label`` in the (ascending) label order."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise ValueError(
                f"unknown label {label!r}; allowed: {', '.join(self.labels)}"
            ) from None

    def terms(self) -> list[Trapezoid]:
        """The membership functions as :class:`Trapezoid` terms.

        Returns
        -------
        list of Trapezoid
            ``Trapezoid(b_{i-1}, a_i, b_i, a_{i+1}, label_i)`` with
            ``-inf``/``+inf`` outer vertices for the two shoulders.
        """
        return list(self._terms)

    def _make_terms(self) -> tuple[Trapezoid, ...]:
        n = len(self.labels)
        out = []
        for i, lab in enumerate(self.labels):
            a = -math.inf if i == 0 else float(self.cores[i - 1, 1])
            d = math.inf if i == n - 1 else float(self.cores[i + 1, 0])
            out.append(Trapezoid(a, float(self.cores[i, 0]), float(self.cores[i, 1]), d, lab))
        return tuple(out)

    def memberships(self, x: Any) -> np.ndarray:
        """Membership degree of every label at normalised input ``x``.

        Parameters
        ----------
        x : float or array_like
            Normalised input(s); clipped to ``[-1, 1]`` first.

        Returns
        -------
        numpy.ndarray, shape ``np.shape(x) + (n,)``
            Degrees in ``[0, 1]`` summing to one (``nan`` for ``nan`` input).
        """
        xc = np.clip(np.asarray(x, dtype=float), -1.0, 1.0)
        if xc.ndim == 0:
            xf = float(xc)
            return np.array([t.membership(xf) for t in self._terms])
        return np.stack([t.membership(xc) for t in self._terms], axis=-1)

    def __str__(self) -> str:
        rows = []
        for t in self.terms():
            kind = "triangle" if t.is_triangle else "trapezoid"
            core = f"{t.b:g}" if t.is_triangle else f"[{t.b:g}, {t.c:g}]"
            rows.append(f"    {t.name:>4}: {kind:9} support ({t.a:g}, {t.d:g}), core {core}")
        head = f"  {self.name or 'input'} (fuzzy partition of [-1, 1], {len(self)} labels)"
        return "\n".join([head, *rows])


class RuleTable:
    """Rule table laid out as printed in the paper.

    Parameters
    ----------
    row_labels : sequence of str
        Labels of the first input (``e_f``), in the order of the table rows
        (the paper starts with ``PH``).
    col_labels : sequence of str or None
        Labels of the second input (``delta e_f``), in the order of the
        table columns; ``None`` for a one-input system.
    consequents : sequence of sequence of str
        ``consequents[r][c]`` is the consequent label of the rule
        ``IF x1 is row_labels[r] AND x2 is col_labels[c]``. For one input, a
        flat list of labels (one per row) or a single-column 2-D list.

    Raises
    ------
    ValueError
        On wrong shape or non-string consequents; messages name the TOML
        keys ``rule_rows``, ``rule_columns`` and ``rules[r][c]``.
    """

    def __init__(
        self,
        row_labels: Sequence[str],
        col_labels: Sequence[str] | None,
        consequents: Sequence[Any],
    ) -> None:
        rows = _label_list(row_labels, "rule_rows")
        cols = None if col_labels is None else _label_list(col_labels, "rule_columns")
        if isinstance(consequents, (str, bytes)) or not isinstance(consequents, Sequence):
            raise ValueError(f"rules: expected a list of rows, got {type(consequents).__name__}")
        if len(consequents) != len(rows):
            raise ValueError(
                f"rules: expected {len(rows)} rows (one per entry of rule_rows), "
                f"got {len(consequents)}"
            )
        table: list[tuple[str, ...]] = []
        for r, row in enumerate(consequents):
            if cols is None:
                if isinstance(row, str):
                    row = [row]
                if not isinstance(row, Sequence) or len(row) != 1:
                    raise ValueError(
                        f"rules[{r}]: a one-input table needs one consequent label per row, got {row!r}"
                    )
                if not isinstance(row[0], str):
                    raise ValueError(f"rules[{r}]: consequent must be a label string, got {row[0]!r}")
                table.append((row[0],))
                continue
            if isinstance(row, str) or not isinstance(row, Sequence):
                raise ValueError(f"rules[{r}]: expected a list of {len(cols)} labels, got {row!r}")
            if len(row) != len(cols):
                raise ValueError(
                    f"rules[{r}]: expected {len(cols)} entries (one per entry of rule_columns), "
                    f"got {len(row)}"
                )
            for c, lab in enumerate(row):
                if not isinstance(lab, str):
                    raise ValueError(
                        f"rules[{r}][{c}]: consequent must be a label string, got {lab!r}"
                    )
            table.append(tuple(row))
        self.row_labels: tuple[str, ...] = rows
        self.col_labels: tuple[str, ...] | None = cols
        self.consequents: tuple[tuple[str, ...], ...] = tuple(table)

    @property
    def n_inputs(self) -> int:
        """1 for a one-input table, 2 otherwise."""
        return 1 if self.col_labels is None else 2

    def key(self, r: int, c: int = 0) -> str:
        """TOML-style key of a table cell (``rules[r][c]`` or ``rules[r]``)."""
        return f"rules[{r}]" if self.col_labels is None else f"rules[{r}][{c}]"

    def cells(self):
        """Iterate over ``(r, c, row_label, col_label, consequent)`` in table order."""
        for r, row in enumerate(self.consequents):
            for c, lab in enumerate(row):
                cl = None if self.col_labels is None else self.col_labels[c]
                yield r, c, self.row_labels[r], cl, lab

    def cell(self, row_label: str, col_label: str | None = None) -> str:
        """Consequent label of the rule with the given antecedent labels."""
        r = self.row_labels.index(row_label)
        c = 0 if self.col_labels is None else self.col_labels.index(col_label)
        return self.consequents[r][c]

    def format(self, row_name: str = "x1", col_name: str = "x2", out_name: str = "u") -> str:
        """Text rendering of the table, rows and columns as given."""
        if self.col_labels is None:
            w = max(len(s) for s in self.row_labels)
            return "\n".join(
                f"  IF {row_name} is {rl:<{w}} THEN {out_name} is {row[0]}"
                for rl, row in zip(self.row_labels, self.consequents)
            )
        corner = f"{row_name} \\ {col_name}"
        w0 = max(len(corner), *(len(s) for s in self.row_labels))
        w = max(*(len(s) for s in self.col_labels), *(len(s) for row in self.consequents for s in row))
        lines = [f"  {corner:<{w0}} | " + " ".join(f"{s:<{w}}" for s in self.col_labels)]
        lines.append("  " + "-" * w0 + "-+-" + "-" * ((w + 1) * len(self.col_labels) - 1))
        for rl, row in zip(self.row_labels, self.consequents):
            lines.append(f"  {rl:<{w0}} | " + " ".join(f"{s:<{w}}" for s in row))
        return "\n".join(line.rstrip() for line in lines)

    def __str__(self) -> str:
        return self.format()

    def __repr__(self) -> str:
        return (
            f"RuleTable({list(self.row_labels)!r}, "
            f"{None if self.col_labels is None else list(self.col_labels)!r}, "
            f"{[list(r) for r in self.consequents]!r})"
        )


class CompiledTS(NamedTuple):
    """Plain arrays of a :class:`TakagiSugeno` system for the numba kernels.

    All arrays are fresh, C-contiguous ``float64`` copies owned by the caller
    (an adaptive controller can update ``centres`` in place).

    Attributes
    ----------
    cores : tuple of numpy.ndarray
        ``(n_k, 2)`` cores of each input partition.
    centres : numpy.ndarray
        Consequent singletons, shape ``(n1,)`` or ``(n1, n2)``, rows/columns
        in the partitions' (ascending) label order.
    input_scales : tuple of float
        Input scaling factors (normalised input = value / scale).
    output_scale : float
        Output scaling factor.
    conj_min : bool
        True for the minimum t-norm, False for the algebraic product.
    """

    cores: tuple[np.ndarray, ...]
    centres: np.ndarray
    input_scales: tuple[float, ...]
    output_scale: float
    conj_min: bool

    def workspace(self) -> tuple[np.ndarray, ...]:
        """Allocate scratch arrays once: ``(mu_ws,)`` or ``(act, mu1_ws, mu2_ws)``."""
        if len(self.cores) == 1:
            return (np.zeros(self.cores[0].shape[0]),)
        n1, n2 = self.cores[0].shape[0], self.cores[1].shape[0]
        return np.zeros((n1, n2)), np.zeros(n1), np.zeros(n2)

    def evaluate(self, x1: float, x2: float | None = None, ws: tuple | None = None) -> float:
        """Convenience call of :func:`ts1_kernel` / :func:`ts2_kernel`."""
        ws = self.workspace() if ws is None else ws
        if len(self.cores) == 1:
            return ts1_kernel(
                self.cores[0], self.centres, self.input_scales[0], self.output_scale, x1, ws[0]
            )
        return ts2_kernel(
            self.cores[0], self.cores[1], self.centres, self.input_scales[0],
            self.input_scales[1], self.output_scale, self.conj_min, x1, x2, ws[0], ws[1], ws[2],
        )


class TakagiSugeno:
    """Zero-order Takagi-Sugeno fuzzy system with one or two inputs.

    Inference: normalised inputs ``x_k / input_scales[k]`` clipped to
    ``[-1, 1]``; rule firing degree ``w_ij = T(mu1_i, mu2_j)`` with ``T``
    the algebraic product or the minimum; output
    ``y = output_scale * sum(w_ij * c_ij) / sum(w_ij)`` (weighted average of
    the consequent singletons ``c_ij``).

    Parameters
    ----------
    inputs : sequence of Partition
        One or two antecedent partitions (``inputs[0]`` indexes rows).
    table : RuleTable or None
        Rule table (any row/column order: it is matched by label). Required
        when ``output_singletons`` is a mapping.
    output_singletons : mapping of str to float, or array_like
        Either the value of each consequent label used in ``table``, or
        (adaptive systems) the numeric consequent array itself, shape
        ``(n1,)``/``(n1, n2)`` in the partitions' label order.
    input_scales : sequence of float, optional
        Positive input scaling factors (default all 1).
    output_scale : float, default 1.0
        Positive output scaling factor.
    conjunction : {"product", "min"}, default "product"
        T-norm for the ``AND`` of the antecedents.
    name : str, optional
        System name (e.g. ``"inverse_model"``).
    output_name : str, default "u"
        Name of the output variable (for printing).
    description : str, optional
        Free text (for printing).
    adaptive : bool, default False
        Marks systems whose singletons are changed at run time (Table 3);
        informational only.

    Raises
    ------
    ValueError
        On inconsistent tables, unknown consequent labels, bad scales or
        conjunction. Messages start with the TOML key (``rules[r][c]``,
        ``rule_rows``, ``input_scales[k]``, ``output_scale``, ...).
    """

    def __init__(
        self,
        inputs: Sequence[Partition],
        table: RuleTable | None,
        output_singletons: Mapping[str, float] | Any,
        input_scales: Sequence[float] | None = None,
        output_scale: float = 1.0,
        conjunction: str = "product",
        name: str = "",
        output_name: str = "u",
        description: str = "",
        adaptive: bool = False,
    ) -> None:
        inputs = tuple(inputs)
        if len(inputs) not in (1, 2) or not all(isinstance(p, Partition) for p in inputs):
            raise ValueError(f"inputs: expected one or two Partition objects, got {len(inputs)}")
        shape = tuple(len(p) for p in inputs)
        if conjunction not in _CONJUNCTIONS:
            raise ValueError(
                f"conjunction: expected one of {', '.join(_CONJUNCTIONS)}, got {conjunction!r}"
            )
        if input_scales is None:
            input_scales = [1.0] * len(inputs)
        input_scales = list(input_scales)
        if len(input_scales) != len(inputs):
            raise ValueError(
                f"input_scales: expected {len(inputs)} scaling factor(s) (one per input), "
                f"got {len(input_scales)}"
            )
        scales = tuple(
            _positive(s, f"input_scales[{k}]") for k, s in enumerate(input_scales)
        )
        out_scale = _positive(output_scale, "output_scale")

        if table is not None:
            if table.n_inputs != len(inputs):
                raise ValueError(
                    f"rules: a {table.n_inputs}-input rule table for a {len(inputs)}-input system"
                )
            _check_permutation(table.row_labels, inputs[0].labels, "rule_rows")
            if table.col_labels is not None:
                _check_permutation(table.col_labels, inputs[1].labels, "rule_columns")

        labels_int = np.empty(shape, dtype=object)
        if isinstance(output_singletons, Mapping):
            if table is None:
                raise ValueError("rules: a rule table is needed with labelled output singletons")
            singles = {}
            for lab, v in output_singletons.items():
                singles[str(lab)] = _finite(v, f"output_singletons.{lab}")
            centres = np.empty(shape, dtype=float)
            allowed = ", ".join(singles)
            for r, c, rl, cl, lab in table.cells():
                if lab not in singles:
                    raise ValueError(f"{table.key(r, c)}: unknown label {lab!r}; allowed: {allowed}")
                idx = (inputs[0].index(rl),) if cl is None else (inputs[0].index(rl), inputs[1].index(cl))
                centres[idx] = singles[lab]
                labels_int[idx] = lab
        else:
            singles = None
            try:
                centres = np.array(output_singletons, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"output_singletons: must be a mapping or numeric array ({exc})") from None
            if centres.shape != shape:
                raise ValueError(
                    f"output_singletons: expected a consequent array of shape {shape}, got {centres.shape}"
                )
            if not np.all(np.isfinite(centres)):
                raise ValueError("output_singletons: consequents must be finite")
            for idx in np.ndindex(*shape):
                if table is not None:
                    rl = inputs[0].labels[idx[0]]
                    cl = None if len(idx) == 1 else inputs[1].labels[idx[1]]
                    labels_int[idx] = table.cell(rl, cl)
                else:
                    labels_int[idx] = "C" + "".join(str(i + 1) for i in idx)

        self.inputs: tuple[Partition, ...] = inputs
        self.table: RuleTable | None = table
        self.output_singletons: dict[str, float] | None = singles
        self.input_scales: tuple[float, ...] = scales
        self.output_scale: float = out_scale
        self.conjunction: str = conjunction
        self.name: str = str(name)
        self.output_name: str = str(output_name)
        self.description: str = str(description)
        self.adaptive: bool = bool(adaptive)
        self.rule_labels: np.ndarray = labels_int
        self._centres = np.ascontiguousarray(centres)

    # -- properties -------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        """Number of inputs (1 or 2)."""
        return len(self.inputs)

    @property
    def shape(self) -> tuple[int, ...]:
        """Rule-grid shape ``(n1,)`` or ``(n1, n2)``."""
        return self._centres.shape

    @property
    def centres(self) -> np.ndarray:
        """Numeric consequent array (read-only view), partitions' label order.

        Assign a new array of the same shape to change the consequents (e.g.
        after a learning step): ``ts.centres = new``. After an assignment
        ``output_singletons`` is set to ``None`` (the label -> value mapping
        no longer describes the consequents); ``rule_labels`` are kept.
        """
        v = self._centres.view()
        v.setflags(write=False)
        return v

    @centres.setter
    def centres(self, value: Any) -> None:
        arr = np.array(value, dtype=float)
        if arr.shape != self._centres.shape:
            raise ValueError(f"centres: expected shape {self._centres.shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("centres: consequents must be finite")
        self._centres = np.ascontiguousarray(arr)
        self.output_singletons = None

    # -- readable inference ----------------------------------------------
    def _normalised(self, x1: Any, x2: Any) -> list[np.ndarray]:
        if self.n_inputs == 1:
            if x2 is not None:
                raise TypeError(f"{self.name or 'system'}: one-input system got two inputs")
            return [np.asarray(x1, dtype=float) / self.input_scales[0]]
        if x2 is None:
            raise TypeError(f"{self.name or 'system'}: two-input system needs x1 and x2")
        a, b = np.broadcast_arrays(np.asarray(x1, dtype=float), np.asarray(x2, dtype=float))
        return [a / self.input_scales[0], b / self.input_scales[1]]

    def activations(self, x1: Any, x2: Any = None) -> np.ndarray:
        """Firing degree of every rule.

        Parameters
        ----------
        x1, x2 : float or array_like
            Physical inputs (``x2`` only for two-input systems); arrays
            broadcast together.

        Returns
        -------
        numpy.ndarray
            Shape ``batch + (n1,)`` or ``batch + (n1, n2)``, label order of the
            partitions. With the product conjunction they sum to one.
        """
        xs = self._normalised(x1, x2)
        mus = [p.memberships(x) for p, x in zip(self.inputs, xs)]
        if self.n_inputs == 1:
            return mus[0]
        m1 = mus[0][..., :, None]
        m2 = mus[1][..., None, :]
        return m1 * m2 if self.conjunction == "product" else np.minimum(m1, m2)

    def evaluate(self, x1: Any, x2: Any = None) -> float | np.ndarray:
        """Crisp output of the system (readable numpy reference).

        Parameters
        ----------
        x1, x2 : float or array_like
            Physical inputs (``x2`` only for two-input systems).

        Returns
        -------
        float or numpy.ndarray
            ``output_scale * sum(w * c) / sum(w)``; a float for scalar
            inputs, ``nan`` where an input is ``nan``.
        """
        act = self.activations(x1, x2)
        axes = tuple(range(-self.n_inputs, 0))
        num = np.sum(act * self._centres, axis=axes)
        den = np.sum(act, axis=axes)
        y = num / den * self.output_scale
        return float(y) if np.ndim(y) == 0 else y

    __call__ = evaluate

    def transfer_curve(self, n: int = 201, span: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Input/output characteristic of a one-input system.

        Parameters
        ----------
        n : int, default 201
            Number of points.
        span : float, default 1.0
            Half-range in units of the input scale (``> 1`` shows saturation).

        Returns
        -------
        x, y : numpy.ndarray
            Physical input samples in ``[-span*scale, span*scale]`` and outputs.
        """
        if self.n_inputs != 1:
            raise TypeError("transfer_curve: only for one-input systems (use surface)")
        s = span * self.input_scales[0]
        x = np.linspace(-s, s, int(n))
        return x, np.asarray(self.evaluate(x))

    def surface(
        self, n: int = 41, span: float = 1.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Control surface of a two-input system.

        Parameters
        ----------
        n : int, default 41
            Points per axis.
        span : float, default 1.0
            Half-range in units of each input scale.

        Returns
        -------
        X1, X2, Y : numpy.ndarray, shape (n, n)
            Grids (``indexing="ij"``: ``X1`` varies along axis 0) and outputs.
        """
        if self.n_inputs != 2:
            raise TypeError("surface: only for two-input systems (use transfer_curve)")
        g1 = np.linspace(-span * self.input_scales[0], span * self.input_scales[0], int(n))
        g2 = np.linspace(-span * self.input_scales[1], span * self.input_scales[1], int(n))
        X1, X2 = np.meshgrid(g1, g2, indexing="ij")
        return X1, X2, np.asarray(self.evaluate(X1, X2))

    # -- compiled form ---------------------------------------------------
    def compiled(self) -> CompiledTS:
        """Arrays for :func:`ts1_kernel` / :func:`ts2_kernel` (fresh copies).

        Returns
        -------
        CompiledTS
            ``cores`` per input, ``centres`` (partitions' label order, i.e.
            row ``i`` is ``inputs[0].labels[i]``), ``input_scales``,
            ``output_scale`` and ``conj_min``.
        """
        return CompiledTS(
            cores=tuple(np.ascontiguousarray(p.cores, dtype=np.float64).copy() for p in self.inputs),
            centres=np.ascontiguousarray(self._centres, dtype=np.float64).copy(),
            input_scales=self.input_scales,
            output_scale=self.output_scale,
            conj_min=self.conjunction == "min",
        )

    # -- printing --------------------------------------------------------
    def __repr__(self) -> str:
        return (
            f"TakagiSugeno(name={self.name!r}, inputs={[p.name for p in self.inputs]!r}, "
            f"shape={self.shape}, conjunction={self.conjunction!r})"
        )

    def __str__(self) -> str:
        names = [p.name or f"x{k + 1}" for k, p in enumerate(self.inputs)]
        lines = [
            f"Takagi-Sugeno system {self.name!r} (zero order, {self.conjunction} conjunction, "
            f"weighted average{', adaptive consequents' if self.adaptive else ''})"
        ]
        if self.description:
            lines.append(f"  {self.description}")
        sc = ", ".join(f"{n}/{s:g}" for n, s in zip(names, self.input_scales))
        lines.append(f"  scaling: inputs {sc} (clipped to [-1, 1]); output {self.output_name} = "
                     f"{self.output_scale:g} * normalised output")
        lines.append("Antecedents:")
        lines.extend(str(p) for p in self.inputs)
        if self.table is not None:
            cols = f", columns {names[1]}" if self.n_inputs == 2 else ""
            lines.append(f"Rules (rows {names[0]}{cols}):")
            lines.append(
                self.table.format(names[0], names[1] if self.n_inputs == 2 else "", self.output_name)
            )
        lines.append("Consequent singletons:")
        if self.output_singletons is not None and not self.adaptive:
            lines.append("  " + ", ".join(f"{k} = {v:.6g}" for k, v in self.output_singletons.items()))
        else:
            for idx in np.ndindex(*self.shape):
                ants = " and ".join(f"{n} is {p.labels[i]}" for n, p, i in zip(names, self.inputs, idx))
                where = ", ".join(str(i) for i in idx)
                lines.append(
                    f"  {self.rule_labels[idx]} = centres[{where}] ({ants}) = {self._centres[idx]:.6g}"
                )
        return "\n".join(lines)


# ---------------------------------------------------------------------------
# Compiled layer
# ---------------------------------------------------------------------------


# Implementation note. The kernels are written so that no array is read or
# written inside a conditional block (and without ``for ... break``): numba's
# reference-count pruning fails on such control flow and would then wrap every
# call in atomic incref/decref of all array arguments (~100 ns per call here).
# Conditional writes are replaced by writes to clamped indices in an order
# that makes the last (correct) value win, and nan inputs poison the values
# instead of taking an early-return branch.


@numba.njit(cache=True, error_model="numpy")
def _locate(cores, xn):
    """First non-zero term ``k`` and memberships of terms ``k`` and ``k + 1``.

    ``xn`` must already be clipped to ``[-1, 1]``. The arithmetic is exactly
    that of :meth:`Trapezoid.membership`, so results are bit-identical.
    For ``nan`` the result is ``(0, 1.0, 0.0)`` (callers poison it).
    """
    n = cores.shape[0]
    k = 0
    while k < n - 1 and xn > cores[k, 1]:
        k += 1
    # now xn <= b_k (or k == n - 1): either in core k or in the gap before it
    hi = cores[k, 0]
    lo = cores[max(k - 1, 0), 1]
    kk = k
    wl = 1.0
    wh = 0.0
    if k > 0 and xn < hi:
        kk = k - 1
        wl = (hi - xn) / (hi - lo)
        wh = (xn - lo) / (hi - lo)
    return kk, wl, wh


@numba.njit(cache=True, error_model="numpy")
def _fill1(a, v):
    """Set every entry of a 1-D array (explicit loop: no view)."""
    for i in range(a.shape[0]):
        a[i] = v


@numba.njit(cache=True, error_model="numpy")
def _clip_unit(x):
    """Clip a float to ``[-1, 1]`` (``nan`` passes through)."""
    y = x
    if x < -1.0:
        y = -1.0
    elif x > 1.0:
        y = 1.0
    return y


@numba.njit(cache=True, error_model="numpy")
def partition_kernel(cores, x_norm, mu_out):
    """Fill ``mu_out`` with the memberships of a fuzzy partition.

    Parameters
    ----------
    cores : float64[:, 2]
        Cores ``[a_i, b_i]`` of the partition (see :class:`Partition`).
    x_norm : float
        Normalised input; clipped to ``[-1, 1]`` here.
    mu_out : float64[:]
        Output, length ``n`` (written in place; at most two entries non-zero).

    Returns
    -------
    int
        Index ``k`` of the first non-zero term (only ``k`` and ``k + 1`` can
        be non-zero); ``-1`` with an all-``nan`` output for ``nan`` input.
    """
    bad = x_norm != x_norm
    k, wl, wh = _locate(cores, _clip_unit(x_norm))
    fill = 0.0
    if bad:
        fill = np.nan
        wl = np.nan
        wh = np.nan
    _fill1(mu_out, fill)
    mu_out[min(k + 1, cores.shape[0] - 1)] = wh   # overwritten below if k is last
    mu_out[k] = wl
    if bad:
        k = -1
    return k


@numba.njit(cache=True, error_model="numpy")
def ts1_kernel(cores, centres, in_scale, out_scale, x, mu_ws):
    """One-input zero-order Takagi-Sugeno output (allocation-free).

    Parameters
    ----------
    cores : float64[:, 2]
        Partition cores.
    centres : float64[:]
        Consequent singletons in label order.
    in_scale, out_scale : float
        Scaling factors (normalised input ``x / in_scale``).
    x : float
        Physical input.
    mu_ws : float64[:]
        Scratch, length ``n``; receives the memberships.

    Returns
    -------
    float
        ``out_scale * sum(mu * c) / sum(mu)`` (``nan`` for ``nan`` input).
    """
    xn = x / in_scale
    bad = xn != xn
    k, wl, wh = _locate(cores, _clip_unit(xn))
    fill = 0.0
    if bad:
        fill = np.nan
        wl = np.nan
        wh = np.nan
    k1 = min(k + 1, cores.shape[0] - 1)   # == k only when wh == 0
    _fill1(mu_ws, fill)
    mu_ws[k1] = wh
    mu_ws[k] = wl
    num = wl * centres[k] + wh * centres[k1]
    den = wl + wh
    return num / den * out_scale


@numba.njit(cache=True, error_model="numpy")
def ts2_kernel(
    cores1, cores2, centres2d, in_scale1, in_scale2, out_scale, conj_min, x1, x2,
    act_out, mu1_ws, mu2_ws,
):
    """Two-input zero-order Takagi-Sugeno output (allocation-free).

    Parameters
    ----------
    cores1, cores2 : float64[:, 2]
        Cores of the row (``x1``) and column (``x2``) partitions.
    centres2d : float64[:, :]
        Consequent singletons, shape ``(n1, n2)``, partitions' label order.
    in_scale1, in_scale2, out_scale : float
        Scaling factors.
    conj_min : bool or int
        True/1: minimum t-norm; False/0: algebraic product.
    x1, x2 : float
        Physical inputs.
    act_out : float64[:, :]
        Output ``(n1, n2)``: firing degree of every rule (at most four
        non-zero; all ``nan`` if an input is ``nan``).
    mu1_ws, mu2_ws : float64[:]
        Scratch of lengths ``n1`` and ``n2``; receive the memberships.

    Returns
    -------
    float
        ``out_scale * sum(act * c) / sum(act)`` (``nan`` for ``nan`` input).

    Notes
    -----
    Only the (at most) 2 x 2 block of rules with non-zero antecedents is
    visited; the result equals :meth:`TakagiSugeno.evaluate` up to the
    summation order (a few ulp).
    """
    xn1 = x1 / in_scale1
    xn2 = x2 / in_scale2
    bad = (xn1 != xn1) or (xn2 != xn2)
    k1, a1, b1 = _locate(cores1, _clip_unit(xn1))
    k2, a2, b2 = _locate(cores2, _clip_unit(xn2))
    fill = 0.0
    if bad:
        fill = np.nan
        a1 = np.nan
        b1 = np.nan
        a2 = np.nan
        b2 = np.nan
    # next index, clamped: equals k only for the last term, where b == 0
    h1 = min(k1 + 1, cores1.shape[0] - 1)
    h2 = min(k2 + 1, cores2.shape[0] - 1)
    if conj_min:
        w00 = min(a1, a2)
        w01 = min(a1, b2)
        w10 = min(b1, a2)
        w11 = min(b1, b2)
    else:
        w00 = a1 * a2
        w01 = a1 * b2
        w10 = b1 * a2
        w11 = b1 * b2
    if bad:
        w00 = np.nan
        w01 = np.nan
        w10 = np.nan
        w11 = np.nan
    _fill1(mu1_ws, fill)
    _fill1(mu2_ws, fill)
    for i in range(act_out.shape[0]):   # (a helper call here defeats refcount pruning)
        for j in range(act_out.shape[1]):
            act_out[i, j] = fill
    # write order: the entry of the (k, k) rule wins when indices coincide
    mu1_ws[h1] = b1
    mu1_ws[k1] = a1
    mu2_ws[h2] = b2
    mu2_ws[k2] = a2
    act_out[h1, h2] = w11
    act_out[h1, k2] = w10
    act_out[k1, h2] = w01
    act_out[k1, k2] = w00
    num = (
        w00 * centres2d[k1, k2] + w01 * centres2d[k1, h2]
        + w10 * centres2d[h1, k2] + w11 * centres2d[h1, h2]
    )
    den = w00 + w01 + w10 + w11
    return num / den * out_scale


# Flat-layout variants for callers that keep several tables in one packed
# array (the controller): a partition of ``n`` terms is ``a[o + 2 k + j] ==
# cores[k, j]``, a table of singletons ``a[o + n2 i + j] == centres[i, j]``.
# Same arithmetic as the kernels above (bit-identical results); they return
# the output and the fired rules instead of filling scratch arrays. ts1_flat
# and ts2_flat are inlined by numba into the caller (a call would leave an
# exception exit in it, which defeats the reference-count pruning of the
# caller's arrays); locate_flat is small enough for LLVM to inline.


@numba.njit(cache=True, error_model="numpy")
def locate_flat(a, o, n, xn):
    """:func:`_locate` for the partition ``a[o:o + 2 n]`` (flat cores)."""
    k = 0
    while k < n - 1 and xn > a[o + 2 * k + 1]:
        k += 1
    hi = a[o + 2 * k]
    lo = a[o + 2 * max(k - 1, 0) + 1]
    kk = k
    wl = 1.0
    wh = 0.0
    if k > 0 and xn < hi:
        kk = k - 1
        wl = (hi - xn) / (hi - lo)
        wh = (xn - lo) / (hi - lo)
    return kk, wl, wh


@numba.njit(cache=True, error_model="numpy", inline="always")
def ts1_flat(a, o_cores, o_centres, n, in_scale, out_scale, x):
    """:func:`ts1_kernel` over flat tables in ``a`` (cores at ``o_cores``, centres at ``o_centres``).

    Returns the output only (no memberships are written).
    """
    xn = x / in_scale
    bad = xn != xn
    k, wl, wh = locate_flat(a, o_cores, n, _clip_unit(xn))
    if bad:
        wl = np.nan
        wh = np.nan
    k1 = min(k + 1, n - 1)   # == k only when wh == 0
    num = wl * a[o_centres + k] + wh * a[o_centres + k1]
    den = wl + wh
    return num / den * out_scale


@numba.njit(cache=True, error_model="numpy", inline="always")
def ts2_flat(a1, o1, n1, a2, o2, n2, c, oc, in_scale1, in_scale2, out_scale, conj_min, x1, x2):
    """:func:`ts2_kernel` over flat tables; returns the output and the fired rules.

    The partitions are ``a1[o1:o1 + 2 n1]`` and ``a2[o2:o2 + 2 n2]``, the
    singletons ``c[oc:oc + n1 n2]`` (row-major ``(n1, n2)``).

    Returns
    -------
    (y, k1, h1, k2, h2, w00, w01, w10, w11, fill)
        The output; the rows ``k1, h1`` and columns ``k2, h2`` of the (at most)
        2 x 2 fired block and the firing degrees of rules ``(k1, k2), (k1, h2),
        (h1, k2), (h1, h2)``; ``fill`` the activation of every other rule (0,
        or ``nan`` for a ``nan`` input). Writing ``fill`` everywhere, then
        ``w11, w10, w01, w00`` in this order reproduces ``ts2_kernel``'s
        ``act_out``.
    """
    xn1 = x1 / in_scale1
    xn2 = x2 / in_scale2
    bad = (xn1 != xn1) or (xn2 != xn2)
    k1, a_1, b_1 = locate_flat(a1, o1, n1, _clip_unit(xn1))
    k2, a_2, b_2 = locate_flat(a2, o2, n2, _clip_unit(xn2))
    fill = 0.0
    if bad:
        fill = np.nan
        a_1 = np.nan
        b_1 = np.nan
        a_2 = np.nan
        b_2 = np.nan
    h1 = min(k1 + 1, n1 - 1)
    h2 = min(k2 + 1, n2 - 1)
    if conj_min:
        w00 = min(a_1, a_2)
        w01 = min(a_1, b_2)
        w10 = min(b_1, a_2)
        w11 = min(b_1, b_2)
    else:
        w00 = a_1 * a_2
        w01 = a_1 * b_2
        w10 = b_1 * a_2
        w11 = b_1 * b_2
    if bad:
        w00 = np.nan
        w01 = np.nan
        w10 = np.nan
        w11 = np.nan
    num = (
        w00 * c[oc + k1 * n2 + k2] + w01 * c[oc + k1 * n2 + h2]
        + w10 * c[oc + h1 * n2 + k2] + w11 * c[oc + h1 * n2 + h2]
    )
    den = w00 + w01 + w10 + w11
    return num / den * out_scale, k1, h1, k2, h2, w00, w01, w10, w11, fill


# ---------------------------------------------------------------------------
# TOML loading
# ---------------------------------------------------------------------------

_SYSTEM_KEYS = {
    "description", "conjunction", "input_scales", "output_scale", "output_name",
    "output_singletons", "adaptive", "rule_rows", "rule_columns", "rules", "inputs",
}
_INPUT_KEYS = {"name", "labels", "cores", "centres", "core_halfwidth"}


def _finite(v: Any, key: str) -> float:
    """Parse a number (int, float or fraction string such as ``"-2/3"``)."""
    if isinstance(v, bool):
        raise ValueError(f"{key}: expected a number, got {v!r}")
    if isinstance(v, (int, float)):
        f = float(v)
    elif isinstance(v, str):
        try:
            f = float(Fraction(v.strip()))
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"{key}: expected a number or fraction string like '-2/3', got {v!r}") from None
    else:
        raise ValueError(f"{key}: expected a number, got {v!r}")
    if not math.isfinite(f):
        raise ValueError(f"{key}: expected a finite number, got {v!r}")
    return f


def _positive(v: Any, key: str) -> float:
    try:
        f = _finite(v, key)
    except ValueError:
        raise ValueError(f"{key}: scaling factor must be a positive finite number, got {v!r}") from None
    if f <= 0.0:
        raise ValueError(f"{key}: scaling factor must be a positive finite number, got {v!r}")
    return f


def _label_list(v: Any, key: str) -> tuple[str, ...]:
    if isinstance(v, str) or not isinstance(v, Sequence):
        raise ValueError(f"{key}: expected a list of label strings, got {v!r}")
    for i, s in enumerate(v):
        if not isinstance(s, str) or not s:
            raise ValueError(f"{key}[{i}]: label must be a non-empty string, got {s!r}")
    dup = sorted({s for s in v if list(v).count(s) > 1})
    if dup:
        raise ValueError(f"{key}: duplicate label(s) {', '.join(dup)}")
    return tuple(v)


def _check_permutation(given: Sequence[str], labels: Sequence[str], key: str) -> None:
    if set(given) != set(labels) or len(given) != len(labels):
        for i, s in enumerate(given):
            if s not in labels:
                raise ValueError(f"{key}[{i}]: unknown label {s!r}; allowed: {', '.join(labels)}")
        missing = [s for s in labels if s not in given]
        raise ValueError(f"{key}: must list every input label once; missing {', '.join(missing)}")


def _numbers(v: Any, key: str) -> list:
    if isinstance(v, str) or not isinstance(v, Sequence):
        raise ValueError(f"{key}: expected a list of numbers, got {v!r}")
    return [_finite(t, f"{key}[{i}]") for i, t in enumerate(v)]


def _partition_from_dict(d: Mapping[str, Any], key: str) -> Partition:
    if not isinstance(d, Mapping):
        raise ValueError(f"{key}: expected a table, got {d!r}")
    unknown = sorted(set(d) - _INPUT_KEYS)
    if unknown:
        raise ValueError(f"{key}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_INPUT_KEYS))}")
    if "labels" not in d:
        raise ValueError(f"{key}.labels: missing")
    labels = _label_list(d["labels"], f"{key}.labels")
    name = str(d.get("name", ""))
    has_c, has_k = "cores" in d, "centres" in d
    if has_c == has_k:
        raise ValueError(f"{key}: give exactly one of 'cores' or 'centres'")
    try:
        if has_c:
            if "core_halfwidth" in d:
                raise ValueError("core_halfwidth: only used together with 'centres'")
            cores = d["cores"]
            if isinstance(cores, str) or not isinstance(cores, Sequence):
                raise ValueError(f"cores: expected a list of [a, b] pairs, got {cores!r}")
            arr = []
            for i, pair in enumerate(cores):
                if isinstance(pair, str) or not isinstance(pair, Sequence) or len(pair) != 2:
                    raise ValueError(f"cores[{i}]: expected an [a, b] pair, got {pair!r}")
                arr.append(_numbers(pair, f"cores[{i}]"))
            return Partition(labels, arr, name=name)
        centres = _numbers(d["centres"], "centres")
        h = _finite(d.get("core_halfwidth", 0.0), "core_halfwidth")
        return Partition.from_centres(labels, centres, h, name=name)
    except ValueError as exc:
        raise ValueError(f"{key}.{exc}") from None


def system_from_dict(name: str, d: Mapping[str, Any]) -> TakagiSugeno:
    """Build a :class:`TakagiSugeno` system from its (TOML) dictionary.

    Parameters
    ----------
    name : str
        System name; prefixes every error message (``name.key``).
    d : mapping
        Keys (see ``data/fuzzy_systems.toml``):

        ``inputs``
            List of one or two tables ``{name, labels, cores}`` or
            ``{name, labels, centres, core_halfwidth}``; labels ascending.
        ``rule_rows``, ``rule_columns``
            Labels of the table rows (input 1) and columns (input 2) in the
            order they are written; ``rule_columns`` omitted for one input.
        ``rules``
            Rule table, array of arrays of consequent labels (one-input:
            flat array), laid out as in the paper.
        ``output_singletons``
            Table consequent label -> value (numbers or strings ``"-2/3"``).
        ``input_scales``, ``output_scale``
            Positive scaling factors.
        ``conjunction``
            ``"product"`` (default) or ``"min"``.
        ``output_name``, ``description``, ``adaptive``
            Optional.

    Returns
    -------
    TakagiSugeno

    Raises
    ------
    ValueError
        With a message naming the key, e.g.
        ``"inverse_model.rules[2][3]: unknown label 'PX'; allowed: NH, ..."``.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{name}: expected a table, got {type(d).__name__}")
    unknown = sorted(set(d) - _SYSTEM_KEYS)
    if unknown:
        raise ValueError(
            f"{name}: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_SYSTEM_KEYS))}"
        )
    for req in ("inputs", "rule_rows", "rules", "output_singletons", "input_scales", "output_scale"):
        if req not in d:
            raise ValueError(f"{name}.{req}: missing")
    ins = d["inputs"]
    if isinstance(ins, Mapping) or not isinstance(ins, Sequence) or len(ins) not in (1, 2):
        raise ValueError(f"{name}.inputs: expected a list of one or two input tables")
    parts = [_partition_from_dict(p, f"{name}.inputs[{k}]") for k, p in enumerate(ins)]
    if len(parts) == 2 and "rule_columns" not in d:
        raise ValueError(f"{name}.rule_columns: missing (needed for a two-input system)")
    if len(parts) == 1 and "rule_columns" in d:
        raise ValueError(f"{name}.rule_columns: not allowed for a one-input system")
    singles = d["output_singletons"]
    if not isinstance(singles, Mapping) or not singles:
        raise ValueError(f"{name}.output_singletons: expected a table label = value")
    scales = d["input_scales"]
    if isinstance(scales, str) or not isinstance(scales, Sequence):
        raise ValueError(f"{name}.input_scales: expected a list of positive numbers, got {scales!r}")
    adaptive = d.get("adaptive", False)
    if not isinstance(adaptive, bool):
        raise ValueError(f"{name}.adaptive: expected true or false, got {adaptive!r}")
    try:
        table = RuleTable(d["rule_rows"], d.get("rule_columns"), d["rules"])
        return TakagiSugeno(
            parts,
            table,
            {str(k): _finite(v, f"output_singletons.{k}") for k, v in singles.items()},
            input_scales=scales,
            output_scale=d["output_scale"],
            conjunction=d.get("conjunction", "product"),
            name=name,
            output_name=d.get("output_name", "u"),
            description=d.get("description", ""),
            adaptive=adaptive,
        )
    except ValueError as exc:
        raise ValueError(f"{name}.{exc}") from None


def _default_path():
    return resources.files("fuzzy_impedance") / "data" / DEFAULT_TOML


def read_system_dicts(path: str | Path | None = None) -> dict[str, dict]:
    """Raw TOML dictionaries of the fuzzy systems (for overriding).

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the packaged ``data/fuzzy_systems.toml``.

    Returns
    -------
    dict
        System name -> dictionary accepted by :func:`system_from_dict`.
    """
    src = _default_path() if path is None else Path(path)
    with src.open("rb") as fh:
        data = tomllib.load(fh)
    for k, v in data.items():
        if not isinstance(v, dict):
            raise ValueError(f"{k}: top-level entries must be system tables")
    return data


def load_systems(path: str | Path | None = None) -> dict[str, TakagiSugeno]:
    """Load and validate the fuzzy systems of the paper.

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default the packaged ``data/fuzzy_systems.toml`` holding
        ``"fsmc"`` (Table 1), ``"inverse_model"`` (Table 2) and ``"flc"``
        (Table 3).

    Returns
    -------
    dict of str to TakagiSugeno

    Raises
    ------
    ValueError
        If a system is invalid; the message names the offending TOML key.
    """
    return {name: system_from_dict(name, d) for name, d in read_system_dicts(path).items()}
