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

from exarl.grid.models.base import Param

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


def pm(p, x, omega=None):
    return x[1] if omega is None else x[1] - p["Dt"] * omega


def derivatives(p, x, omega, dx):
    u = np.minimum(p["P0"] - omega / p["R"], p["AT"] + p["KT"] * (p["AT"] - x[2]))
    x1 = np.minimum(np.maximum(x[0], p["VMIN"]), p["VMAX"])
    r = (u - x1) / p["T1"]
    r[((x1 >= p["VMAX"]) & (r > 0)) | ((x1 <= p["VMIN"]) & (r < 0))] = 0.0
    dx[0] = r
    dx[1] = (x1 - x[1]) / p["T2"]
    dx[2] = (x[1] - x[2]) / p["T3"]
