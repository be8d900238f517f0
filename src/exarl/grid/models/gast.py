"""GAST: gas turbine-governor (PSS/E GAST).

States: fuel valve ``x1`` (lag T1, non-windup limits VMIN..VMAX), turbine ``x2``
(lag T2) and exhaust temperature ``x3`` (lag T3, the load-limit loop)::

    u       = min(P0 - omega / R, AT + KT (AT - x3))        (low-value gate)
    d x1/dt = (u - x1)/T1;  d x2/dt = (x1 - x2)/T2;  d x3/dt = (x2 - x3)/T3
    Pm      = x2 - Dt omega

Reference: PSS/E Model Library (GAST); ANDES ``andes/models/governor/gast.py``.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import ControlInit, Param, Values, clip, coefficients, jit, moved_limits, packer

NAME = "GAST"
KIND = "governor"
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


#: ``at``, ``vmax``, ``vmin``: the limits in effect (AT, VMAX, VMIN or the initial output beyond them)
COEFS = coefficients("R", "T1", "T2", "T3", "at", "KT", "vmax", "vmin", "Dt", "P0")


def init(p, pm0, pe0=None, where=None) -> ControlInit:
    """States for mechanical power ``pm0`` (n, 1) (electrical power ``pe0`` unused);
    derived: ``P0`` and the limits in effect
    (an initial output beyond VMAX, VMIN or AT moves that limit to it, warned)."""
    d = moved_limits(p, (("vmax", "VMAX", pm0 > p["VMAX"], pm0), ("vmin", "VMIN", pm0 < p["VMIN"], pm0),
                         ("at", "AT", pm0 > p["AT"], pm0)), where, NAME, "initial output", "moved to it")
    d["P0"] = pm0
    return ControlInit(np.stack([pm0, pm0, pm0]), Values(d))


pack = packer(COEFS)


@jit
def pm(c, x, omega, pe):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega`` (pu)
    (``pe``, the electrical power, unused)."""
    return x[1] - c[COEFS.Dt] * omega


@jit
def derivatives(c, x, omega, pe, dx):
    """Fill ``dx`` (3,) for speed deviation ``omega`` (pu) of one device (``pe`` unused)."""
    at = c[COEFS.at]
    u = np.minimum(c[COEFS.P0] - omega / c[COEFS.R], at + c[COEFS.KT] * (at - x[2]))
    x1 = clip(x[0], c[COEFS.vmin], c[COEFS.vmax])
    r = (u - x1) / c[COEFS.T1]
    held = (x1 >= c[COEFS.vmax] and r > 0) or (x1 <= c[COEFS.vmin] and r < 0)
    dx[0] = 0.0 if held else r
    dx[1] = (x1 - x[1]) / c[COEFS.T2]
    dx[2] = (x[1] - x[2]) / c[COEFS.T3]
