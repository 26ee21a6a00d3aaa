"""The one numba configuration every hot-path kernel uses.

``error_model="numpy"`` makes a division by zero give inf/nan instead of raising:
without it numba keeps an exception path in every kernel that divides, and that
path defeats its reference-count pruning (an atomic increment and decrement per
array argument per call). No result changes for finite, non-zero divisors.
``fastmath`` stays off: it would reorder floating-point sums and change results.
"""

JIT = dict(cache=True, nogil=True, error_model="numpy", fastmath=False)
