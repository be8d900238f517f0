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

import numpy as np

from exarl.grid.models.base import ControlInit, Param, Values, clip, coefficients, jit, moved_limits, packer

NAME = "TGOV1"
KIND = "governor"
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


#: ``vmax``, ``vmin``: the valve limits in effect (VMAX, VMIN or the initial valve beyond them)
COEFS = coefficients("R", "T1", "vmax", "vmin", "T3", "Dt", "P0", "r")


def init(p, pm0, pe0=None, where=None) -> ControlInit:
    """States for mechanical power ``pm0`` (n, 1) (electrical power ``pe0`` unused);
    derived: ``P0``, ``r = T2/T3`` and the
    limits in effect (an initial valve outside VMIN..VMAX moves the limit to it, warned)."""
    d = moved_limits(p, (("vmax", "VMAX", pm0 > p["VMAX"], pm0), ("vmin", "VMIN", pm0 < p["VMIN"], pm0)), where,
                     NAME, "initial valve", "moved to it")
    d["P0"] = pm0
    d["r"] = p["T2"] / p["T3"]
    return ControlInit(np.stack([pm0, pm0 * (1.0 - d["r"])]), Values(d))


pack = packer(COEFS)


@jit
def pm(c, x, omega, pe):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega`` (pu)
    (``pe``, the electrical power, unused)."""
    return clip(x[0], c[COEFS.vmin], c[COEFS.vmax]) * c[COEFS.r] + x[1] - c[COEFS.Dt] * omega


@jit
def derivatives(c, x, omega, pe, dx):
    """Fill ``dx`` (2,) for speed deviation ``omega`` (pu) of one device (``pe`` unused)."""
    x1 = clip(x[0], c[COEFS.vmin], c[COEFS.vmax])
    r = (c[COEFS.P0] - omega / c[COEFS.R] - x1) / c[COEFS.T1]
    held = (x1 >= c[COEFS.vmax] and r > 0) or (x1 <= c[COEFS.vmin] and r < 0)
    dx[0] = 0.0 if held else r
    dx[1] = (x1 * (1.0 - c[COEFS.r]) - x[1]) / c[COEFS.T3]
