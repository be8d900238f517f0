"""GAST: gas turbine-governor (PSS/E GAST).

States: fuel valve ``x1`` (lag T1, non-windup limits VMIN..VMAX), turbine ``x2``
(lag T2) and exhaust temperature ``x3`` (lag T3, the load-limit loop)::

    u       = min(P0 - omega / R, AT + KT (AT - x3))        (low-value gate)
    d x1/dt = (u - x1)/T1;  d x2/dt = (x1 - x2)/T2;  d x3/dt = (x2 - x3)/T3
    Pm      = x2 - Dt omega

Reference: PSS/E Model Library (GAST); ANDES ``andes/models/governor/gast.py``.
"""

from __future__ import annotations

import warnings

import numpy as np

from exarl.grid.models.base import Param, clip, coefficients, jit
from exarl.grid.models.base import pack as _pack

NAME = "GAST"
FAMILY = "governor"
STATES = ("x1", "x2", "x3")
PARAMS = (
    Param("R", None, "pu", "droop", "positive"),
    Param("T1", None, "s", "fuel valve time constant", "positive"),
    Param("T2", None, "s", "fuel system time constant", "positive"),
    Param("T3", None, "s", "load-limit time constant", "positive"),
    Param("AT", 1.0, "pu", "ambient temperature load limit"),
    Param("KT", 2.0, "pu", "temperature limiter gain"),
    Param("VMAX", None, "pu", "maximum valve position"),
    Param("VMIN", None, "pu", "minimum valve position"),
    Param("Dt", 0.0, "pu", "turbine damping", "nonnegative"),
)


def init(p, pm0, where=None):
    for lim, cond in (("VMAX", pm0 > p["VMAX"]), ("VMIN", pm0 < p["VMIN"]), ("AT", pm0 > p["AT"])):
        if np.any(cond):
            warnings.warn(f"{NAME} {[where[i] if where else i for i in np.flatnonzero(cond[:, 0])]}: initial output outside {lim}; {lim} moved to it", stacklevel=2)
            p[lim] = np.where(cond, pm0, p[lim])
    p["P0"] = pm0
    return np.stack([pm0, pm0, pm0])


COEFS = coefficients("R", "T1", "T2", "T3", "AT", "KT", "VMAX", "VMIN", "Dt", "P0")


def pack(p):
    """Coefficient rows (n, len(COEFS)) after :func:`init`."""
    return _pack(p, COEFS)


@jit
def pm(c, x, omega):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega`` (pu)."""
    return x[1] - c[COEFS.Dt] * omega


@jit
def derivatives(c, x, omega, dx):
    """Fill ``dx`` (3,) for speed deviation ``omega`` (pu) of one device."""
    at = c[COEFS.AT]
    u = np.minimum(c[COEFS.P0] - omega / c[COEFS.R], at + c[COEFS.KT] * (at - x[2]))
    x1 = clip(x[0], c[COEFS.VMIN], c[COEFS.VMAX])
    r = (u - x1) / c[COEFS.T1]
    held = (x1 >= c[COEFS.VMAX] and r > 0) or (x1 <= c[COEFS.VMIN] and r < 0)
    dx[0] = 0.0 if held else r
    dx[1] = (x1 - x[1]) / c[COEFS.T2]
    dx[2] = (x[1] - x[2]) / c[COEFS.T3]
