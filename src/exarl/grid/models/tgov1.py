"""TGOV1: simple steam turbine-governor (PSS/E TGOV1).

States: valve position ``x1`` (lag T1, non-windup limits VMIN..VMAX) and the reheater
lead-lag state ``x2`` ((1 + s T2)/(1 + s T3))::

    d x1/dt = (P0 - omega / R - x1) / T1
    d x2/dt = (x1 (1 - T2/T3) - x2) / T3
    Pm      = x1 T2/T3 + x2 - Dt omega

Initial valve outside VMIN..VMAX: the limit is moved to it (warned), as for WSIEG1.
Reference: PSS/E Model Library (TGOV1); ANDES ``andes/models/governor/tgov1.py``.
"""

from __future__ import annotations

import warnings

import numpy as np

from exarl.grid.models.base import Param, clip, coefficients, jit
from exarl.grid.models.base import pack as _pack

NAME = "TGOV1"
FAMILY = "governor"
STATES = ("x1", "x2")
PARAMS = (
    Param("R", None, "pu", "droop", "positive"),
    Param("T1", None, "s", "valve time constant", "positive"),
    Param("VMAX", None, "pu", "maximum valve position (machine base)"),
    Param("VMIN", None, "pu", "minimum valve position (machine base)"),
    Param("T2", 0.0, "s", "lead time constant", "nonnegative"),
    Param("T3", None, "s", "lag time constant", "positive"),
    Param("Dt", 0.0, "pu", "turbine damping", "nonnegative"),
)


COEFS = coefficients("R", "T1", "VMAX", "VMIN", "T3", "Dt", "P0", "r")


def init(p, pm0, where=None):
    for lim, cond in (("VMAX", pm0 > p["VMAX"]), ("VMIN", pm0 < p["VMIN"])):
        if np.any(cond):
            warnings.warn(f"{NAME} {[where[i] if where else i for i in np.flatnonzero(cond[:, 0])]}: initial valve outside {lim}; {lim} moved to it", stacklevel=2)
            p[lim] = np.where(cond, pm0, p[lim])
    p["P0"] = pm0
    p["r"] = p["T2"] / p["T3"]
    return np.stack([pm0, pm0 * (1.0 - p["r"])])


def pack(p):
    """Coefficient rows (n, len(COEFS)) after :func:`init`."""
    return _pack(p, COEFS)


@jit
def pm(c, x, omega):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega`` (pu)."""
    return clip(x[0], c[COEFS.VMIN], c[COEFS.VMAX]) * c[COEFS.r] + x[1] - c[COEFS.Dt] * omega


@jit
def derivatives(c, x, omega, dx):
    """Fill ``dx`` (2,) for speed deviation ``omega`` (pu) of one device."""
    x1 = clip(x[0], c[COEFS.VMIN], c[COEFS.VMAX])
    r = (c[COEFS.P0] - omega / c[COEFS.R] - x1) / c[COEFS.T1]
    held = (x1 >= c[COEFS.VMAX] and r > 0) or (x1 <= c[COEFS.VMIN] and r < 0)
    dx[0] = 0.0 if held else r
    dx[1] = (x1 * (1.0 - c[COEFS.r]) - x[1]) / c[COEFS.T3]
