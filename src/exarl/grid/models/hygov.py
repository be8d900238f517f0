"""HYGOV: hydro turbine-governor with a nonlinear, non-elastic water column (PSS/E HYGOV).

States: filtered speed error ``e`` (Tf), gate command ``c`` (the transient droop's PI, with rate
limit VELM and non-windup position limits GMIN..GMAX), gate ``g`` (servo Tg) and the water
flow ``q`` (water time constant TW)::

    Tf de/dt = nref - omega - R c - e
    dc/dt    = clip((de/dt + e/Tr) / r, -VELM, VELM)     ((1 + s Tr)/(r Tr s) on e; held at GMIN/GMAX)
    Tg dg/dt = c - g
    h = (q/g)^2;   TW dq/dt = 1 - h
    Pm       = At h (q - qNL) - Dturb omega g

All per unit of the turbine rating (the machine base). Steady state: h = 1, q = g = c = Pm0/At
+ qNL, e = 0, ``nref = R c``; an initial gate outside GMIN..GMAX moves the limit to it (warned).
Reference: PSS/E Model Library (HYGOV); IEEE Working Group, "Hydraulic turbine and turbine
control models for system dynamic studies", IEEE Trans. PWRS 7(1), 1992; ANDES
``andes/models/governor/hygov.py``.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import ControlInit, Param, Values, clip, coefficients, jit, moved_limits, packer

NAME = "HYGOV"
KIND = "governor"
STATES = ("e", "c", "g", "q")
PARAMS = (
    Param("R", None, "pu", "permanent droop", "nonnegative"),
    Param("r", None, "pu", "temporary droop", "positive"),
    Param("Tr", None, "s", "governor (reset) time constant", "positive"),
    Param("Tf", None, "s", "filter time constant", "positive"),
    Param("Tg", None, "s", "gate servo time constant", "positive"),
    Param("VELM", None, "pu/s", "gate velocity limit", "positive"),
    Param("GMAX", None, "pu", "maximum gate opening"),
    Param("GMIN", 0.0, "pu", "minimum gate opening"),
    Param("TW", None, "s", "water time constant", "positive"),
    Param("At", None, "pu", "turbine gain", "positive"),
    Param("Dturb", 0.0, "pu", "turbine damping", "nonnegative"),
    Param("qNL", 0.0, "pu", "no-load flow", "nonnegative"),
)

#: ``gmax``, ``gmin``: the gate limits in effect (moved to an initial gate beyond them)
COEFS = coefficients("R", "r", "Tr", "Tf", "Tg", "VELM", "gmax", "gmin", "TW", "At", "Dturb", "qNL", "nref")


def init(p, pm0, pe0=None, where=None) -> ControlInit:
    """States for mechanical power ``pm0`` (n, 1) (``pe0`` unused); derived: ``nref`` and the
    gate limits in effect."""
    q0 = pm0 / p["At"] + p["qNL"]
    d = moved_limits(p, (("gmax", "GMAX", q0 > p["GMAX"], q0), ("gmin", "GMIN", q0 < p["GMIN"], q0)), where, NAME,
                     "initial gate", "moved to it")
    d["nref"] = p["R"] * q0
    return ControlInit(np.stack([np.zeros_like(q0), q0, q0, q0]), Values(d))


pack = packer(COEFS)


@jit
def _head(c, x):
    """``(g, h)``: gate (kept above 1e-6) and head of one device."""
    g = np.maximum(x[2], 1e-6)
    r = x[3] / g
    return g, r * r


@jit
def pm(c, x, omega, pe):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega`` (``pe`` unused)."""
    g, h = _head(c, x)
    return c[COEFS.At] * h * (x[3] - c[COEFS.qNL]) - c[COEFS.Dturb] * omega * g


@jit
def derivatives(c, x, omega, pe, dx):
    """Fill ``dx`` (4,) for speed deviation ``omega`` (pu) of one device (``pe`` unused)."""
    e, gc = x[0], clip(x[1], c[COEFS.gmin], c[COEFS.gmax])
    de = (c[COEFS.nref] - omega - c[COEFS.R] * gc - e) / c[COEFS.Tf]
    rate = clip((de + e / c[COEFS.Tr]) / c[COEFS.r], -c[COEFS.VELM], c[COEFS.VELM])
    if (x[1] >= c[COEFS.gmax] and rate > 0) or (x[1] <= c[COEFS.gmin] and rate < 0):
        rate = 0.0
    _, h = _head(c, x)
    dx[0] = de
    dx[1] = rate
    dx[2] = (gc - x[2]) / c[COEFS.Tg]
    dx[3] = (1.0 - h) / c[COEFS.TW]
