"""EXAC2: IEEE type AC2 high initial response alternator-rectifier exciter (PSS/E EXAC2).

:mod:`~exarl.grid.models.exac1`'s chain (sensed voltage TR, lead-lag TC/TB, rate feedback
KF s/(1 + s TF) from VFE, exciter integrator TE with KE, saturation and KD LadIfd, rectifier
FEX) with AC2's fast inner loop and the exciter field current limiter::

    TA d va/dt = KA VLL - va                (non-windup VAMIN..VAMAX)
    VH  = va - KH VFE ;  VL = KL (VLR - VFE)
    VR  = clip(KB min(VH, VL), VRMIN, VRMAX)
    TE d ve/dt = VR - VFE ;  Efd = VE FEX(KC LadIfd / VE)

States ``vm, vll, va, ve, xf`` as EXAC1's. Steady state: VR = VFE0, ``va0 = VFE0/KB + KH VFE0``,
``Vref = |Vt0| + va0/KA - Vs0``; a limit the initial point is beyond moves to it (warned):
VAMAX/VAMIN (va0), VRMAX/VRMIN (VFE0) and VLR when the field current limiter would bind
(``KL (VLR - VFE0) < VFE0/KB``: VLR moved to ``VFE0 (1 + 1/(KB KL))``). Fields in PSS/E order
(TR, TB, TC, KA, TA, VAMAX, VAMIN, KB, VRMAX, VRMIN, TE, KL, KH, KF, TF, KC, KD, KE, VLR, E1,
SE(E1), E2, SE(E2)). Reference: IEEE Std 421.5-1992 (AC2A); IEEE Committee Report, "Excitation
system models for power system stability studies", IEEE Trans. PAS-100 (1981) (AC2); PSS/E Model
Library (EXAC2); ANDES ``andes/models/exciter/exac2.py``.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models import exac1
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
from exarl.grid.models.excitation import OUTPUT_LIMITS, SATURATION, SHARED, field_voltage, rectifier_start, shared
from exarl.grid.models.lag import crossed_limits, lag_out, lag_rate, leadlag_out, nonwindup_rate, rectifier

NAME = "EXAC2"
KIND = "exciter"
STATES = exac1.STATES
FIELD_CURRENT = True

PARAMS = (
    *shared("TR", "TB", "TC", "KA"), Param("TA", None, "s", "regulator time constant", "positive"),
    *shared("VAMAX", "VAMIN"),
    Param("KB", None, "pu", "second stage regulator gain", "positive"),
    *OUTPUT_LIMITS, SHARED["TE"],
    Param("KL", None, "pu", "exciter field current limiter gain", "positive"),
    Param("KH", 0.0, "pu", "exciter field current feedback gain", "nonnegative"),
    *shared("KF", "TF", "KC", "KD", "KE"),
    Param("VLR", None, "pu", "exciter field current limit reference"),
    *SATURATION,
)

#: ``vamax``..``vrmin``, ``vlr``: the limits in effect (moved to the initial point beyond them)
COEFS = coefficients("TR", "TB", "TC", "KA", "TA", "vamax", "vamin", "KB", "vrmax", "vrmin", "TE", "KL", "KH", "KF",
                     "TF", "KC", "KD", "KE", "vlr", "satA", "satB", "Vref")


def check(p):
    """:func:`exarl.grid.models.exac1.check` (lead-lag, crossed VR limits) and crossed VA limits."""
    return exac1.check(p) + crossed_limits(p, ("VAMAX", "VAMIN"))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: saturation,
    ``Vref`` and the limits in effect (module docstring)."""
    ve, vfe, sat_a, sat_b = rectifier_start(p, efd0, u0.ifd, where, NAME)
    va0 = vfe / p["KB"] + p["KH"] * vfe
    vlr0 = vfe * (1.0 + 1.0 / (p["KB"] * p["KL"]))
    d = moved_limits(p, (("vamax", "VAMAX", va0 > p["VAMAX"], va0), ("vamin", "VAMIN", va0 < p["VAMIN"], va0),
                         ("vrmax", "VRMAX", vfe > p["VRMAX"], vfe), ("vrmin", "VRMIN", vfe < p["VRMIN"], vfe),
                         ("vlr", "VLR", p["KL"] * (p["VLR"] - vfe) < vfe / p["KB"], vlr0)),
                     where, NAME, "initial regulator or field current limiter point", "moved to it")
    vt0 = np.abs(u0.vt)
    vi0 = va0 / p["KA"]
    d.update(satA=sat_a, satB=sat_b, Vref=vt0 + vi0 - u0.vs)
    return ControlInit(np.stack([vt0, vi0, va0, ve, vfe]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """``(vi, vll, vr, vfe)`` of one device at the inputs ``u``."""
    ve = x[3]
    vfe = field_voltage(ve, u[2], c[COEFS.KE], c[COEFS.satA], c[COEFS.satB], c[COEFS.KD])
    vf = c[COEFS.KF] * (vfe - x[4]) / c[COEFS.TF]
    vi = c[COEFS.Vref] - lag_out(x[0], magnitude(u[0]), c[COEFS.TR]) - vf + u[3]
    vll = leadlag_out(x[1], vi, c[COEFS.TC], c[COEFS.TB])
    va = clip(x[2], c[COEFS.vamin], c[COEFS.vamax])
    gate = np.minimum(va - c[COEFS.KH] * vfe, c[COEFS.KL] * (c[COEFS.vlr] - vfe))
    return vi, vll, clip(c[COEFS.KB] * gate, c[COEFS.vrmin], c[COEFS.vrmax]), vfe


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    ve = x[3]
    return ve * rectifier(c[COEFS.KC] * u[2] / ve if ve > 0 else 1e30)


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (5,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    vi, vll, vr, vfe = _chain(c, x, u)
    dx[0] = lag_rate(x[0], magnitude(u[0]), c[COEFS.TR])
    dx[1] = lag_rate(x[1], vi, c[COEFS.TB])
    dx[2] = nonwindup_rate(x[2], c[COEFS.KA] * vll, c[COEFS.TA], c[COEFS.vamin], c[COEFS.vamax])
    dx[3] = (vr - vfe) / c[COEFS.TE]
    dx[4] = (vfe - x[4]) / c[COEFS.TF]
