"""Blocks shared by the models (not a model itself), for one device.

``lag_out(state, inp, T)``: the output of ``1/(1 + sT)`` -- the state, or the input when
``T = 0`` (algebraic). ``lag_rate(state, inp, T)``: its derivative (0 when ``T = 0``).

``leadlag_out(state, inp, T1, T2)`` / ``leadlag_rate``: ``(1 + s T1)/(1 + s T2)`` with the
lag's state ``T2 x' = u - x``, ``y = x + T1 (u - x)/T2`` (``y = u`` when ``T2 = 0``).

``washout_out(state, inp, K, T)`` / ``lag_rate(state, inp, T)``: ``K s/(1 + s T)``, ``T > 0``:
``T x' = u - x``, ``y = K (u - x)/T``.

``second_out(z, zd, inp, b1, b2, a1, a2)`` / ``second_rates``: ``(1 + b1 s + b2 s^2)/(1 + a1 s +
a2 s^2)`` with states ``z`` and ``zd = z'`` (``a2 z'' = u - z - a1 z'``, ``y = z + b1 z' + b2
z''``); first order ``(1 + b1 s)/(1 + a1 s)`` when ``a2 = 0`` (``zd`` unused), ``y = u`` when
``a1 = a2 = 0``. Every block starts in steady state with its states at the input (``zd = 0``);
:func:`proper` checks a block is realisable.

``nonwindup_rate(state, inp, T, lo, hi)``: the rate of a lag ``T x' = u - x`` with non-windup
limits (IEEE Std 421.5 Fig. E.6): held at a limit it would pass, its output ``clip(x, lo, hi)``.

Their parameters' checks (numpy, over the devices, for a model's ``check``):
:func:`unrealisable_leadlags`, :func:`algebraic_loops` and :func:`crossed_limits`.

``rectifier(i_n)``: the rectifier regulation factor FEX of the normalised load current
``IN = KC Ifd / VE`` (IEEE Std 421.5 Fig. D.1): 1, 1 - 0.577 IN, sqrt(0.75 - IN^2),
1.732 (1 - IN) and 0 on IN <= 0, 0.433, 0.75, 1 and beyond.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import jit


@jit
def lag_out(state, inp, t):
    return state if t > 0 else inp


@jit
def lag_rate(state, inp, t):
    return (inp - state) / t if t > 0 else 0.0


@jit
def leadlag_out(state, inp, t1, t2):
    return state + t1 * (inp - state) / t2 if t2 > 0 else inp


@jit
def washout_out(state, inp, k, t):
    return k * (inp - state) / t


@jit
def second_out(z, zd, inp, b1, b2, a1, a2):
    if a2 > 0:
        return z + b1 * zd + b2 * (inp - z - a1 * zd) / a2
    if a1 > 0:
        return z + b1 * (inp - z) / a1
    return inp


@jit
def second_rates(z, zd, inp, a1, a2):
    """``(z', zd')`` of :func:`second_out`'s block."""
    if a2 > 0:
        return zd, (inp - z - a1 * zd) / a2
    if a1 > 0:
        return (inp - z) / a1, 0.0
    return 0.0, 0.0


def proper(num: list[np.ndarray], den: list[np.ndarray]) -> np.ndarray:
    """(n, 1) bool: the block with numerator coefficients ``num`` (s^1, s^2, ...) and
    denominator ``den`` (same powers; each (n, 1)) is proper (no numerator power above the
    denominator's highest nonzero one)."""
    order_den = np.zeros_like(den[0], dtype=int)
    order_num = np.zeros_like(num[0], dtype=int)
    for k, (b, a) in enumerate(zip(num, den), start=1):
        order_den = np.where(a != 0, k, order_den)
        order_num = np.where(b != 0, k, order_num)
    return order_num <= order_den


@jit
def nonwindup_rate(state, inp, t, lo, hi):
    r = (inp - state) / t
    if state >= hi and r > 0:
        return 0.0
    if state <= lo and r < 0:
        return 0.0
    return r


@jit
def rectifier(i_n):
    if i_n <= 0.0:
        return 1.0
    if i_n <= 0.433:
        return 1.0 - 0.577 * i_n
    if i_n <= 0.75:
        return np.sqrt(0.75 - i_n * i_n)
    if i_n <= 1.0:
        return 1.732 * (1.0 - i_n)
    return 0.0


def rectifier_np(i_n: np.ndarray) -> np.ndarray:
    """:func:`rectifier` of an array (for ``init``)."""
    return np.vectorize(rectifier.py_func, otypes=[float])(i_n)


def unrealisable_leadlags(p, *pairs: tuple[str, str]) -> list[tuple[int, str]]:
    """``(device, message)`` of each lead-lag ``(lead, lag)`` of ``pairs`` (parameter names)
    with a lead time constant but no lag, which no block realises."""
    return [(int(i), f"lead-lag with {lead} > 0 needs {lag} > 0") for lead, lag in pairs
            for i in np.flatnonzero((p[lead][:, 0] > 0) & (p[lag][:, 0] == 0))]


def algebraic_loops(p, *pairs: tuple[str, str]) -> list[tuple[int, str]]:
    """``(device, message)`` of each ``(time constant, gain)`` of ``pairs`` (parameter names)
    whose block is made algebraic (a zero time constant) inside the loop the gain closes."""
    return [(int(i), f"{t} = 0 with {k} > 0 is an algebraic loop: give {t} > 0") for t, k in pairs
            for i in np.flatnonzero((p[t][:, 0] == 0) & (p[k][:, 0] > 0))]


def crossed_limits(p, *pairs: tuple[str, str]) -> list[tuple[int, str]]:
    """``(device, message)`` of each limit pair ``(upper, lower)`` of ``pairs`` (parameter
    names) whose lower limit is above the upper."""
    return [(int(i), f"{lo} > {hi}") for hi, lo in pairs for i in np.flatnonzero(p[lo][:, 0] > p[hi][:, 0])]
