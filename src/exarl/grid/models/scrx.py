"""SCRX: bus- or solid-fed SCR bridge exciter (PSS/E SCRX).

States: the lead-lag ``vll`` ((1 + s TA)/(1 + s TB), ``TA = (TA/TB) TB``) and the bridge output
``e`` (K/(1 + s TE), non-windup EMIN..EMAX; algebraic and clamped when TE = 0)::

    VI  = Vref - |Vt| + Vs
    E   = K/(1 + s TE) (1 + s TA)/(1 + s TB) VI          in EMIN..EMAX
    Efd = E |Vt| (CSWITCH = 0, bus fed) or E (CSWITCH = 1, solid fed)       for LadIfd > 0
    Efd = -rc/rfd LadIfd                                                     for LadIfd <= 0

(the bridge does not conduct a negative field current; with rc/rfd = 0 no discharge resistor:
Efd = 0). There is no voltage transducer. Steady state: ``E0 = Efd0 / |Vt0|`` (bus fed),
``Vref = |Vt0| + E0/K - Vs0``; an E0 beyond EMIN/EMAX moves that limit to it (warned). Fields in
PSS/E order: TA/TB, TB, K, TE, EMIN, EMAX, CSWITCH, rc/rfd. Reference: PSS/E Model Library (SCRX).
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import (
    ControlInit,
    ExciterInput,
    Param,
    Values,
    clip,
    coefficients,
    jit,
    magnitude,
    moved_limits,
    packer,
)
from exarl.grid.models.lag import crossed_limits, lag_rate, leadlag_out, nonwindup_rate

NAME = "SCRX"
KIND = "exciter"
STATES = ("vll", "e")
FIELD_CURRENT = True

PARAMS = (
    Param("TATB", None, "pu", "lead over lag time constant ratio TA/TB", "nonnegative"),
    Param("TB", None, "s", "lead-lag lag time constant", "nonnegative"),
    Param("K", None, "pu", "bridge gain", "positive"),
    Param("TE", 0.0, "s", "bridge time constant", "nonnegative"),
    Param("EMIN", None, "pu", "bridge output lower limit"),
    Param("EMAX", None, "pu", "bridge output upper limit"),
    Param("CSWITCH", 0.0, "-", "supply: 0 bus fed (Efd scales with |Vt|), 1 solid fed"),
    Param("RCRFD", 0.0, "pu", "field discharge over field resistance rc/rfd (0: none)", "nonnegative"),
)

#: ``ta``: TA = (TA/TB) TB; ``emax``, ``emin``: the limits in effect
COEFS = coefficients("ta", "TB", "K", "TE", "emin", "emax", "CSWITCH", "RCRFD", "Vref")


def check(p):
    """Crossed limits and an unknown supply switch, as messages (index, text)."""
    return crossed_limits(p, ("EMAX", "EMIN")) + [(i, f"CSWITCH = {p['CSWITCH'][i, 0]:g} must be 0 or 1")
                  for i in np.flatnonzero(~np.isin(p["CSWITCH"][:, 0], (0.0, 1.0)))]


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: ``Vref`` and the
    limits in effect."""
    if np.any(u0.ifd <= 0):
        bad = [where[i] if where else i for i in np.flatnonzero(u0.ifd[:, 0] <= 0)]
        raise CaseError(f"{NAME} {bad}: initial field current LadIfd <= 0, which the bridge cannot carry",
                        record=NAME)
    vt0 = np.abs(u0.vt)
    e0 = np.where(p["CSWITCH"] == 0.0, efd0 / vt0, efd0)
    d = moved_limits(p, (("emax", "EMAX", e0 > p["EMAX"], e0), ("emin", "EMIN", e0 < p["EMIN"], e0)), where, NAME,
                     "initial bridge output", "moved to it")
    vll0 = e0 / p["K"]
    d.update(ta=p["TATB"] * p["TB"], Vref=vt0 + vll0 - u0.vs)
    return ControlInit(np.stack([vll0, e0]), Values(d))


pack = packer(COEFS)


@jit
def _vi(c, u):
    return c[COEFS.Vref] - magnitude(u[0]) + u[3]


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    if u[2] <= 0.0:
        return -c[COEFS.RCRFD] * u[2]
    if c[COEFS.TE] > 0:
        e = clip(x[1], c[COEFS.emin], c[COEFS.emax])
    else:
        e = clip(c[COEFS.K] * leadlag_out(x[0], _vi(c, u), c[COEFS.ta], c[COEFS.TB]), c[COEFS.emin], c[COEFS.emax])
    return e * magnitude(u[0]) if c[COEFS.CSWITCH] == 0.0 else e


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (2,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    vi = _vi(c, u)
    dx[0] = lag_rate(x[0], vi, c[COEFS.TB])
    dx[1] = (nonwindup_rate(x[1], c[COEFS.K] * leadlag_out(x[0], vi, c[COEFS.ta], c[COEFS.TB]), c[COEFS.TE],
                            c[COEFS.emin], c[COEFS.emax]) if c[COEFS.TE] > 0 else 0.0)
