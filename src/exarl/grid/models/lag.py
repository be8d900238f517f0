"""First-order blocks shared by the governor models (not a model itself), for one device.

``lag_out(state, inp, T)``: the output of ``1/(1 + sT)`` -- the state, or the input when
``T = 0`` (algebraic). ``lag_rate(state, inp, T)``: its derivative (0 when ``T = 0``).
"""

from __future__ import annotations

from exarl.grid.models.base import jit


@jit
def lag_out(state, inp, t):
    return state if t > 0 else inp


@jit
def lag_rate(state, inp, t):
    return (inp - state) / t if t > 0 else 0.0
