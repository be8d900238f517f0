"""EXPIC1: proportional-integral excitation system with a compound power source (PSS/E EXPIC1),
in the form without the optional blocks.

States: sensed voltage ``vm`` (TR) and the PI's integrator ``xi``::

    VI  = Vref - vm + Vs
    VA  = clip(KA TA1 VI + xi, VR2, VR1) ;  d xi/dt = KA VI   (held at VR2..VR1: KA (1 + s TA1)/s)
    VR  = clip(VA, VRMIN, VRMAX)
    VE  = |KP Vt + j KI It| ;  VB = VE FEX(KC LadIfd / VE)
    Efd = clip(VR VB, EFDMIN, EFDMAX)

The regulator's further lags (TA2, TA3/TA4), the rate feedback (KF, TF1, TF2) and the exciter
(KE, TE) are not modelled: a record with any of TA2, TA3, TA4, KF, KE, TE nonzero is rejected
naming them (the ACTIVSg2000 records have them all 0; E1..SE2 then do not act). Steady state:
VI = 0, ``VR0 = Efd0 / VB0``, ``Vref = |Vt0| - Vs0``; an Efd0 beyond EFDMAX/EFDMIN or a VR0
beyond VR1/VR2, VRMAX/VRMIN moves that limit to it (warned). Fields in PSS/E order: TR, KA,
TA1, VR1, VR2, TA2, TA3, TA4, VRMAX, VRMIN, KF, TF1, TF2, EFDMAX, EFDMIN, KE, TE, E1, SE1, E2,
SE2, KP, KI, KC. Reference: PSS/E Model Library (EXPIC1).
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
from exarl.grid.models.excitation import SATURATION, SHARED, shared
from exarl.grid.models.lag import crossed_limits, lag_out, lag_rate, rectifier, rectifier_np

NAME = "EXPIC1"
KIND = "exciter"
STATES = ("vm", "xi")
FIELD_CURRENT = True
TERMINAL_CURRENT = True

#: the fields of the blocks not modelled (each must be 0)
NOT_MODELLED = ("TA2", "TA3", "TA4", "KF", "KE", "TE")

PARAMS = (
    SHARED["TR"],
    Param("KA", None, "pu", "PI gain", "positive"),
    Param("TA1", 0.0, "s", "PI lead time constant", "nonnegative"),
    Param("VR1", None, "pu", "PI output upper limit"),
    Param("VR2", None, "pu", "PI output lower limit"),
    Param("TA2", 0.0, "s", "regulator lag time constant (not modelled: 0)", "nonnegative"),
    Param("TA3", 0.0, "s", "regulator lead time constant (not modelled: 0)", "nonnegative"),
    Param("TA4", 0.0, "s", "regulator lag time constant (not modelled: 0)", "nonnegative"),
    *shared("VRMAX", "VRMIN"),
    Param("KF", 0.0, "pu", "rate feedback gain (not modelled: 0)"),
    Param("TF1", 0.0, "s", "rate feedback time constant", "nonnegative"),
    Param("TF2", 0.0, "s", "rate feedback time constant", "nonnegative"),
    Param("EFDMAX", None, "pu", "field voltage upper limit"),
    Param("EFDMIN", None, "pu", "field voltage lower limit"),
    Param("KE", 0.0, "pu", "exciter constant (not modelled: 0)"),
    Param("TE", 0.0, "s", "exciter time constant (not modelled: 0)", "nonnegative"),
    *SATURATION,
    Param("KP", None, "pu", "potential circuit gain", "nonnegative"),
    Param("KI", 0.0, "pu", "current circuit gain", "nonnegative"),
    Param("KC", 0.0, "pu", "rectifier loading factor", "nonnegative"),
)

#: ``vr1``..``efdmin``: the limits in effect
COEFS = coefficients("TR", "KA", "TA1", "vr1", "vr2", "vrmax", "vrmin", "efdmax", "efdmin", "KP", "KI", "KC",
                     "Vref")


def check(p):
    """Blocks not modelled, crossed limits and no source, as messages (index, text)."""
    bad = []
    for i in range(p["KA"].shape[0]):
        on = [k for k in NOT_MODELLED if p[k][i, 0] != 0]
        if on:
            bad.append((i, f"{', '.join(on)} nonzero: the regulator lags, rate feedback and exciter of EXPIC1 are "
                           f"not modelled (give 0)"))
        if p["KP"][i, 0] == 0 and p["KI"][i, 0] == 0:
            bad.append((i, "KP = KI = 0: no power source"))
    return bad + crossed_limits(p, ("VR1", "VR2"), ("VRMAX", "VRMIN"), ("EFDMAX", "EFDMIN"))


def _source(p, vt, it, ifd):
    """VB (n, 1) of the compound source (numpy, for ``init``)."""
    ve = np.abs(p["KP"] * vt + 1j * p["KI"] * it)
    return ve * rectifier_np(np.where(ve > 0, p["KC"] * ifd / np.where(ve > 0, ve, 1.0), np.inf))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: ``Vref`` and the
    limits in effect (module docstring)."""
    vb = _source(p, u0.vt, u0.it, u0.ifd)
    if np.any(vb <= 0):
        raise CaseError(f"{NAME} {[where[i] if where else i for i in np.flatnonzero(vb[:, 0] <= 0)]}: the source "
                        f"delivers no voltage at the initial point (KC LadIfd / VE >= 1): check KP, KC", record=NAME)
    vr0 = efd0 / vb
    d = moved_limits(p, (("efdmax", "EFDMAX", efd0 > p["EFDMAX"], efd0),
                         ("efdmin", "EFDMIN", efd0 < p["EFDMIN"], efd0),
                         ("vr1", "VR1", vr0 > p["VR1"], vr0), ("vr2", "VR2", vr0 < p["VR2"], vr0),
                         ("vrmax", "VRMAX", vr0 > p["VRMAX"], vr0), ("vrmin", "VRMIN", vr0 < p["VRMIN"], vr0)),
                     where, NAME, "initial field voltage or regulator output", "moved to it")
    vt0 = np.abs(u0.vt)
    d["Vref"] = vt0 - u0.vs
    return ControlInit(np.stack([vt0, vr0]), Values(d))


pack = packer(COEFS)


@jit
def _vi(c, x, u):
    return c[COEFS.Vref] - lag_out(x[0], magnitude(u[0]), c[COEFS.TR]) + u[3]


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    va = clip(c[COEFS.KA] * c[COEFS.TA1] * _vi(c, x, u) + x[1], c[COEFS.vr2], c[COEFS.vr1])
    vr = clip(va, c[COEFS.vrmin], c[COEFS.vrmax])
    ve = magnitude(c[COEFS.KP] * u[0] + 1j * c[COEFS.KI] * u[1])
    vb = ve * rectifier(c[COEFS.KC] * u[2] / ve) if ve > 0 else 0.0
    return clip(vr * vb, c[COEFS.efdmin], c[COEFS.efdmax])


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (2,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    dx[0] = lag_rate(x[0], magnitude(u[0]), c[COEFS.TR])
    r = c[COEFS.KA] * _vi(c, x, u)
    dx[1] = 0.0 if (x[1] >= c[COEFS.vr1] and r > 0) or (x[1] <= c[COEFS.vr2] and r < 0) else r
