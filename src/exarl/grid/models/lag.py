"""First-order blocks shared by the governor models (not a model itself).

``lag_out(state, inp, T)``: the output of ``1/(1 + sT)`` -- the state, or the input when
``T = 0`` (algebraic). ``lag_rate(state, inp, T)``: its derivative (0 when ``T = 0``).
"""

from __future__ import annotations

import numpy as np


def lag_out(state, inp, t):
    return np.where(t > 0, state, inp)


def lag_rate(state, inp, t):
    return np.where(t > 0, (inp - state) / np.where(t > 0, t, 1.0), 0.0)
