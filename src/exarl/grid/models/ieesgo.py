"""IEESGO: IEEE standard steam turbine-governor (PSS/E IEESGO).

States ``f1`` (K1/(1 + s T1) on the speed deviation), ``f2`` (lead-lag
(1 + s T2)/(1 + s T3)), ``f3`` (steam inlet lag T4 after the PMIN..PMAX limiter),
``f4`` (reheater, K2/(1 + s T5)) and ``f5`` (crossover, K3/(1 + s T6))::

    y2 = f1 T2/T3 + f2;   h = clip(P0 - y2, PMIN, PMAX)
    Pm = (1 - K2) f3 + (1 - K3) f4 + f5

A zero T1, T4, T5 or T6 makes that lag algebraic. Reference: IEEE Committee Report
(1973); PSS/E Model Library (IEESGO); ANDES ``andes/models/governor/ieesgo.py``.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import ControlInit, Param, Values, clip, coefficients, jit, moved_limits, packer
from exarl.grid.models.lag import lag_out, lag_rate

NAME = "IEESGO"
KIND = "governor"
STATES = ("f1", "f2", "f3", "f4", "f5")
PARAMS = (
    Param("T1", 0.0, "s", "controller lag", "nonnegative"),
    Param("T2", 0.0, "s", "lead compensation", "nonnegative"),
    Param("T3", None, "s", "governor lag", "positive"),
    Param("T4", 0.0, "s", "steam inlet delay", "nonnegative"),
    Param("T5", 0.0, "s", "reheater delay", "nonnegative"),
    Param("T6", 0.0, "s", "crossover delay", "nonnegative"),
    Param("K1", None, "pu", "1/droop", "nonnegative"),
    Param("K2", 0.0, "pu", "fraction after the reheater"),
    Param("K3", 0.0, "pu", "fraction after the crossover"),
    Param("PMAX", None, "pu", "maximum power (machine base)"),
    Param("PMIN", 0.0, "pu", "minimum power (machine base)"),
)


#: ``pmax``, ``pmin``: the limits in effect (PMAX, PMIN or the initial output beyond them)
COEFS = coefficients("T1", "T2", "T3", "T4", "T5", "T6", "K1", "K2", "K3", "pmax", "pmin", "P0")


def init(p, pm0, pe0=None, where=None) -> ControlInit:
    """States for mechanical power ``pm0`` (n, 1) (electrical power ``pe0`` unused);
    derived: ``P0`` (the limiter's output) and
    the limits in effect (an initial output beyond PMAX or PMIN moves the limit to it, warned)."""
    k2, k3 = p["K2"], p["K3"]
    gain = (1.0 - k2) + (1.0 - k3) * k2 + k3 * k2   # Pm / f3 in steady state
    h0 = pm0 / gain
    d = moved_limits(p, (("pmax", "PMAX", h0 > p["PMAX"], h0), ("pmin", "PMIN", h0 < p["PMIN"], h0)), where,
                     NAME, "initial output", "moved to it")
    d["P0"] = h0
    z = np.zeros_like(h0)
    return ControlInit(np.stack([z, z, h0, k2 * h0, k3 * k2 * h0]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, omega):
    """Block outputs ``(f1, h, f3, f4, f5)`` of one device."""
    f1 = lag_out(x[0], c[COEFS.K1] * omega, c[COEFS.T1])
    y2 = f1 * c[COEFS.T2] / c[COEFS.T3] + x[1]
    h = clip(c[COEFS.P0] - y2, c[COEFS.pmin], c[COEFS.pmax])
    f3 = lag_out(x[2], h, c[COEFS.T4])
    f4 = lag_out(x[3], c[COEFS.K2] * f3, c[COEFS.T5])
    f5 = lag_out(x[4], c[COEFS.K3] * f4, c[COEFS.T6])
    return f1, h, f3, f4, f5


@jit
def pm(c, x, omega, pe):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega`` (pu)
    (``pe``, the electrical power, unused)."""
    _, _, f3, f4, f5 = _chain(c, x, omega)
    return (1.0 - c[COEFS.K2]) * f3 + (1.0 - c[COEFS.K3]) * f4 + f5


@jit
def derivatives(c, x, omega, pe, dx):
    """Fill ``dx`` (5,) for speed deviation ``omega`` (pu) of one device (``pe`` unused)."""
    f1, h, f3, f4, _ = _chain(c, x, omega)
    t3 = c[COEFS.T3]
    dx[0] = lag_rate(x[0], c[COEFS.K1] * omega, c[COEFS.T1])
    dx[1] = (f1 * (1.0 - c[COEFS.T2] / t3) - x[1]) / t3
    dx[2] = lag_rate(x[2], h, c[COEFS.T4])
    dx[3] = lag_rate(x[3], c[COEFS.K2] * f3, c[COEFS.T5])
    dx[4] = lag_rate(x[4], c[COEFS.K3] * f4, c[COEFS.T6])
