"""The fuzzy adaptive outer loop (section 3.2, equations 9-13), after Layne and Passino's FMRLC.

One step at the sampling instant ``kT``:

1. force error ``e_f(kT) = f_d(kT) - f_n(kT)`` and its change
   ``delta e_f = e_f(kT) - e_f(kT - T)`` (or, as the documented alternative,
   the trapezoidal area ``(e_f(kT) + e_f(kT - T)) T / 2``);
2. learning mechanism: the fuzzy inverse model (Table 2) maps
   ``(e_f, delta e_f)`` to the change ``p(kT)``; the knowledge-base modifier
   adds ``p`` to every FLC centre ``C_ij`` whose rule fired at ``kT - T``
   (equation 9) and leaves the others (equation 10);
3. the FLC (Table 3, singletons ``C_ij``) maps ``(e_f, delta e_f)`` to the
   output ``u_FAC``, the position correction along the normal: the commanded
   position is ``x_c = x + u_FAC`` (equation 12), so the normal position error
   seen by the inner loop is ``x - x_c = -u_FAC`` (equation 13).
"""

from __future__ import annotations

import numba as nb

from ..fuzzy import ts2_flat
from .._jit import JIT

SECOND_INPUT_DIFFERENCE = 0
SECOND_INPUT_AREA = 1
SECOND_INPUTS = {"difference": SECOND_INPUT_DIFFERENCE, "area": SECOND_INPUT_AREA}


@nb.njit(inline="always", **JIT)
def fac_step_flat(e_f, e_f_prev, has_prev, second_input, T, fz, o_inv1, o_inv2, o_inv_cent,
                  ni1, ni2, inv_scales, o_flc1, o_flc2, nl1, nl2, flc_scales, conj_min,
                  cs, o_centres, o_act):
    """One FAC step over the controller's packed arrays; updates the centres in place.

    ``e_f``, ``e_f_prev``: force error now and one period ago (N); ``has_prev``:
    False at the first sample (no change, no learning yet); ``second_input``:
    ``SECOND_INPUT_DIFFERENCE`` or ``SECOND_INPUT_AREA``; ``T``: control period
    (s); ``inv_scales``, ``flc_scales``: ``[input-1 half-width, input-2
    half-width, output scale]``, ``[8, 6, 0.25]`` and ``[6, 6, 0.0005]`` in the
    paper; ``conj_min``: 1 for min, 0 for product.

    The partitions and the inverse model's singletons are read from ``fz`` at
    the given offsets (flat layout of :func:`~fuzzy_impedance.fuzzy.ts2_flat`),
    the FLC centres ``C_ij`` and the previous activations are
    ``cs[o_centres:o_centres + nl1 nl2]`` and ``cs[o_act:o_act + nl1 nl2]``
    (row-major), both updated in place. ``inv_scales`` and ``flc_scales`` are
    3-tuples. No scratch is written. Inlined into the caller (see the note in
    :mod:`.base`).

    Returns
    -------
    (u_fac, p) : (float, float)
        FLC output (m) and the centre change applied at this step.
    """
    if not has_prev:
        de = 0.0
    elif second_input == SECOND_INPUT_AREA:
        de = 0.5 * (e_f + e_f_prev) * T
    else:
        de = e_f - e_f_prev
    p = 0.0
    nl = nl1 * nl2
    if has_prev:
        p = ts2_flat(fz, o_inv1, ni1, fz, o_inv2, ni2, fz, o_inv_cent, inv_scales[0],
                     inv_scales[1], inv_scales[2], conj_min, e_f, de)[0]
        for i in range(nl):
            if cs[o_act + i] > 0.0:
                cs[o_centres + i] += p
    u, k1, h1, k2, h2, w00, w01, w10, w11, fill = ts2_flat(
        fz, o_flc1, nl1, fz, o_flc2, nl2, cs, o_centres, flc_scales[0], flc_scales[1],
        flc_scales[2], conj_min, e_f, de)
    # the activations at kT become the previous ones (the (k, k) rule wins ties)
    for i in range(nl):
        cs[o_act + i] = fill
    cs[o_act + h1 * nl2 + h2] = w11
    cs[o_act + h1 * nl2 + k2] = w10
    cs[o_act + k1 * nl2 + h2] = w01
    cs[o_act + k1 * nl2 + k2] = w00
    return u, p
