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

from exarl.grid.models.base import Param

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


def init(p, pm0, where=None):
    for lim, cond in (("VMAX", pm0 > p["VMAX"]), ("VMIN", pm0 < p["VMIN"])):
        if np.any(cond):
            warnings.warn(f"{NAME} {[where[i] if where else i for i in np.flatnonzero(cond[:, 0])]}: initial valve outside {lim}; {lim} moved to it", stacklevel=2)
            p[lim] = np.where(cond, pm0, p[lim])
    p["P0"] = pm0
    p["_r"] = p["T2"] / p["T3"]
    return np.stack([pm0, pm0 * (1.0 - p["_r"])])


def pm(p, x, omega=None):
    out = np.minimum(np.maximum(x[0], p["VMIN"]), p["VMAX"]) * p["_r"] + x[1]
    return out if omega is None else out - p["Dt"] * omega


def derivatives(p, x, omega, dx):
    x1 = np.minimum(np.maximum(x[0], p["VMIN"]), p["VMAX"])
    r = (p["P0"] - omega / p["R"] - x1) / p["T1"]
    r[((x1 >= p["VMAX"]) & (r > 0)) | ((x1 <= p["VMIN"]) & (r < 0))] = 0.0
    dx[0] = r
    dx[1] = (x1 * (1.0 - p["_r"]) - x[1]) / p["T3"]
