"""WSIEG1: WECC-modified IEEE type 1 steam-turbine governor (PSS/E WSIEG1 / IEEEG1).

States: speed lead-lag ``xll`` (K (1 + s T2)/(1 + s T1)), gate position ``gv``
(integrator with rate limits UC..UO and position limits Pmin..Pmax, non-windup) and the
four turbine stages ``x4..x7`` (lags T4..T7)::

    y      = K (T2/T1 omega) + xll ;  d xll/dt = (K omega (1 - T2/T1) - xll) / T1   (y = K omega if T1 = 0)
    d gv/dt = clip((P0 - y - gv) / T3, Uc, Uo)                 (held at Pmin / Pmax)
    d x4/dt = (gv - x4)/T4,  d x5/dt = (x4 - x5)/T5, ...        (a zero T makes the stage algebraic)
    Pm      = K1 x4 + K3 x5 + K5 x6 + K7 x7                     (high-pressure unit only)

``omega`` is the generator's speed deviation (pu), Pm on the generator's MVA base.
The intentional deadbands (DB1, ERR, DB2) and the nonlinear gate table (GV1..PGV5) are
not modelled; a record that uses them is rejected. If the initial gate position lies
outside Pmin..Pmax (or the rate limits do not contain 0) the limit is moved to
``gv0 + 0.1`` / ``gv0 - 0.1`` so the case starts in equilibrium -- the same rule as
GridPACK's ``wsieg1.cpp`` (in the hadrec case generator 31 starts at 1.12 pu > Pmax = 1.01).
Reference: PSS/E Model Library (WSIEG1, IEEEG1); IEEE Committee Report 1973.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import ControlInit, Param, Values, clip, coefficients, jit, moved_limits, packer
from exarl.grid.models.lag import lag_out, lag_rate

NAME = "WSIEG1"
KIND = "governor"
STATES = ("xll", "gv", "x4", "x5", "x6", "x7")

PARAMS = (
    Param("JBUS", 0.0, "-", "bus of the second (low-pressure) unit (unused)"),
    Param("M", 0.0, "-", "machine id of the second unit (unused)"),
    Param("K", None, "pu", "governor gain (1/droop)", "nonnegative"),
    Param("T1", 0.0, "s", "governor lag", "nonnegative"),
    Param("T2", 0.0, "s", "governor lead", "nonnegative"),
    Param("T3", None, "s", "valve positioner time constant", "positive"),
    Param("UO", None, "pu/s", "maximum valve opening rate"),
    Param("UC", None, "pu/s", "maximum valve closing rate (< 0)"),
    Param("PMAX", None, "pu", "maximum valve opening (machine base)"),
    Param("PMIN", 0.0, "pu", "minimum valve opening (machine base)"),
    Param("T4", 0.0, "s", "inlet piping / steam bowl time constant", "nonnegative"),
    Param("K1", 1.0, "pu", "fraction of HP shaft power after the 1st stage"),
    Param("K2", 0.0, "pu", "fraction of LP shaft power after the 1st stage (unused)"),
    Param("T5", 0.0, "s", "2nd stage time constant", "nonnegative"),
    Param("K3", 0.0, "pu", "HP fraction after the 2nd stage"),
    Param("K4", 0.0, "pu", "LP fraction after the 2nd stage (unused)"),
    Param("T6", 0.0, "s", "3rd stage time constant", "nonnegative"),
    Param("K5", 0.0, "pu", "HP fraction after the 3rd stage"),
    Param("K6", 0.0, "pu", "LP fraction after the 3rd stage (unused)"),
    Param("T7", 0.0, "s", "4th stage time constant", "nonnegative"),
    Param("K7", 0.0, "pu", "HP fraction after the 4th stage"),
    Param("K8", 0.0, "pu", "LP fraction after the 4th stage (unused)"),
    Param("DB1", 0.0, "Hz", "intentional deadband (not modelled)"),
    Param("ERR", 0.0, "Hz", "deadband hysteresis (not modelled)"),
    Param("DB2", 0.0, "MW", "unintentional deadband (not modelled)"),
    *(Param(f"{nm}{k}", 0.0, "pu", "nonlinear gain table point (not modelled)")
      for k in range(1, 6) for nm in ("GV", "PGV")),
    Param("IBLOCK", 0.0, "-", "governor blocking option (not modelled)"),
)

UNSUPPORTED = ("DB1", "ERR", "DB2", *(f"{nm}{k}" for k in range(1, 6) for nm in ("GV", "PGV")), "IBLOCK")


#: ``pmax``, ``pmin``: the gate limits in effect (PMAX, PMIN, or moved beyond the initial gate)
COEFS = coefficients("K", "T1", "T3", "UO", "UC", "pmax", "pmin", "T4", "T5", "T6", "T7", "K1", "K3", "K5", "K7",
                     "P0", "t2t1")


def _stage_k(p):
    return p["K1"] + p["K3"] + p["K5"] + p["K7"]


def init(p, pm0, pe0=None, where=None, unsupported=UNSUPPORTED) -> ControlInit:
    """States for mechanical power ``pm0`` (n, 1) (electrical power ``pe0`` unused); derived: ``P0`` (the initial gate),
    ``t2t1 = T2/T1`` and the gate limits in effect (moved 0.1 beyond an initial gate outside
    PMIN..PMAX, warned). A record that uses one of ``unsupported`` raises :class:`CaseError`."""
    used = [(k, i) for k in unsupported if k in p for i in np.flatnonzero(p[k][:, 0] != 0)]
    if used:
        raise CaseError(f"{NAME}: unsupported features in use (deadband / gate table): "
                        + ", ".join(f"{where[i] if where else i}: {k}" for k, i in used), record=NAME)
    ksum = _stage_k(p)
    if np.any(ksum <= 0):
        raise CaseError(f"{NAME}: K1 + K3 + K5 + K7 must be > 0", record=NAME)
    gv0 = pm0 / ksum
    d = moved_limits(p, (("pmax", "PMAX", gv0 > p["PMAX"], gv0 + 0.1), ("pmin", "PMIN", gv0 < p["PMIN"], gv0 - 0.1)),
                     where, NAME, "initial gate", "moved to gv0 +/- 0.1")
    d["P0"] = gv0
    d["t2t1"] = np.where(p["T1"] > 0, p["T2"] / np.where(p["T1"] > 0, p["T1"], 1.0), 0.0)
    z = np.zeros_like(gv0)
    return ControlInit(np.stack([z, gv0, gv0, gv0, gv0, gv0]), Values(d))


pack = packer(COEFS)


@jit
def _lag_chain(c, x):
    """Gate position (limited) and the outputs of the four turbine stages, one device."""
    gv = clip(x[1], c[COEFS.pmin], c[COEFS.pmax])
    x4 = lag_out(x[2], gv, c[COEFS.T4])
    x5 = lag_out(x[3], x4, c[COEFS.T5])
    x6 = lag_out(x[4], x5, c[COEFS.T6])
    x7 = lag_out(x[5], x6, c[COEFS.T7])
    return gv, x4, x5, x6, x7


@jit
def pm(c, x, omega, pe):
    """Mechanical power (pu machine base) of one device (``omega`` unused: no turbine damping)."""
    _, x4, x5, x6, x7 = _lag_chain(c, x)
    return c[COEFS.K1] * x4 + c[COEFS.K3] * x5 + c[COEFS.K5] * x6 + c[COEFS.K7] * x7


@jit
def derivatives(c, x, omega, pe, dx):
    """Fill ``dx`` (6,) for speed deviation ``omega`` (pu) of one device (``pe`` unused)."""
    kw = c[COEFS.K] * omega
    if c[COEFS.T1] > 0:
        y = kw * c[COEFS.t2t1] + x[0]
        dx[0] = (kw * (1.0 - c[COEFS.t2t1]) - x[0]) / c[COEFS.T1]
    else:
        y = kw
        dx[0] = 0.0
    gv, x4, x5, x6, _ = _lag_chain(c, x)
    rate = clip((c[COEFS.P0] - y - gv) / c[COEFS.T3], c[COEFS.UC], c[COEFS.UO])
    rate = np.minimum(rate, 0.0) if gv >= c[COEFS.pmax] else rate     # non-windup: no opening
    dx[1] = np.maximum(rate, 0.0) if gv <= c[COEFS.pmin] else rate    # at PMAX, no closing at PMIN
    dx[2] = lag_rate(x[2], gv, c[COEFS.T4])
    dx[3] = lag_rate(x[3], x4, c[COEFS.T5])
    dx[4] = lag_rate(x[4], x5, c[COEFS.T6])
    dx[5] = lag_rate(x[5], x6, c[COEFS.T7])
