"""ESAC6A: IEEE type AC6A alternator-rectifier exciter with a non-controlled rectifier and a
field current limiter (PSS/E ESAC6A).

States: sensed voltage ``vm`` (TR), the regulator's lag ``xa`` (KA (1 + s TK)/(1 + s TA)), the
lead-lag ``xl`` (TC/TB), the exciter voltage ``ve`` (integrator TE) and the field current
limiter's lag ``xh`` (TJ/TH)::

    VI = Vref - vm + Vs
    VA = clip(KA (xa + TK (VI - xa)/TA), VAMIN, VAMAX)          (TA d xa/dt = VI - xa)
    VH = clip((1 + s TJ)/(1 + s TH) KH (VFE - VFELIM), 0, VHMAX)
    VR = clip((1 + s TC)/(1 + s TB) (VA - VH), |Vt| VRMIN, |Vt| VRMAX)
    VFE = KE VE + Se(VE) VE + KD LadIfd ;  TE d ve/dt = VR - VFE (VE >= 0)
    Efd = VE FEX(KC LadIfd / VE)

The VA and VR limits clamp the blocks' outputs (their lags keep integrating: a stated
simplification of the standard's non-windup VA limit). Steady state: VR = VFE0, VA = VFE0 +
VH0, ``Vref = |Vt0| + VA0/KA - Vs0``; an initial VA beyond VAMAX/VAMIN or VR beyond
``|Vt0| VRMAX``/``|Vt0| VRMIN`` moves that limit to it (warned; VR's in units of |Vt0|). Fields
in PSS/E order: TR, KA, TA, TK, TB, TC, VAMAX, VAMIN, VRMAX, VRMIN, TE, VFELIM, KH, VHMAX, TH,
TJ, KC, KD, KE, E1, SE(E1), E2, SE(E2). Reference: IEEE Std 421.5-2005 (AC6A); PSS/E Model
Library (ESAC6A).
"""

from __future__ import annotations

import numpy as np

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
from exarl.grid.models.excitation import SATURATION, SHARED, field_voltage, rectifier_start, shared
from exarl.grid.models.lag import crossed_limits, lag_out, lag_rate, leadlag_out, rectifier, unrealisable_leadlags

NAME = "ESAC6A"
KIND = "exciter"
STATES = ("vm", "xa", "xl", "ve", "xh")
FIELD_CURRENT = True

PARAMS = (
    *shared("TR", "KA"), Param("TA", None, "s", "regulator lag time constant", "positive"),
    Param("TK", 0.0, "s", "regulator lead time constant", "nonnegative"),
    *shared("TB", "TC"),
    Param("VAMAX", None, "pu", "regulator output upper limit"),
    Param("VAMIN", None, "pu", "regulator output lower limit"),
    Param("VRMAX", None, "pu", "exciter field voltage upper limit (times |Vt|)"),
    Param("VRMIN", None, "pu", "exciter field voltage lower limit (times |Vt|)"),
    SHARED["TE"],
    Param("VFELIM", 0.0, "pu", "exciter field current limit reference"),
    Param("KH", 0.0, "pu", "field current limiter gain", "nonnegative"),
    Param("VHMAX", 0.0, "pu", "field current limiter upper limit", "nonnegative"),
    Param("TH", 0.0, "s", "field current limiter lag time constant", "nonnegative"),
    Param("TJ", 0.0, "s", "field current limiter lead time constant", "nonnegative"),
    *shared("KC", "KD", "KE"), *SATURATION,
)

#: ``vamax``..``vrmin``: the limits in effect (``vr..`` in units of |Vt|)
COEFS = coefficients("TR", "KA", "TA", "TK", "TB", "TC", "vamax", "vamin", "vrmax", "vrmin", "TE", "VFELIM", "KH",
                     "VHMAX", "TH", "TJ", "KC", "KD", "KE", "satA", "satB", "Vref")


def check(p):
    """Unrealisable lead-lags and crossed limits, as messages (index, text)."""
    return (unrealisable_leadlags(p, ("TC", "TB"), ("TJ", "TH"))
            + crossed_limits(p, ("VAMAX", "VAMIN"), ("VRMAX", "VRMIN")))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: saturation,
    ``Vref`` and the limits in effect (module docstring)."""
    ve, vfe, sat_a, sat_b = rectifier_start(p, efd0, u0.ifd, where, NAME)
    vh_in = p["KH"] * (vfe - p["VFELIM"])
    vh = np.clip(vh_in, 0.0, p["VHMAX"])
    vt0 = np.abs(u0.vt)
    va0, r0 = vfe + vh, vfe / vt0
    d = moved_limits(p, (("vamax", "VAMAX", va0 > p["VAMAX"], va0), ("vamin", "VAMIN", va0 < p["VAMIN"], va0),
                         ("vrmax", "VRMAX", r0 > p["VRMAX"], r0), ("vrmin", "VRMIN", r0 < p["VRMIN"], r0)),
                     where, NAME, "initial regulator output or exciter field voltage", "moved to it")
    vi0 = va0 / p["KA"]
    d.update(satA=sat_a, satB=sat_b, Vref=vt0 + vi0 - u0.vs)
    return ControlInit(np.stack([vt0, vi0, vfe, ve, vh_in]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """``(|Vt|, vi, vfe, vh_in, vah, vr)`` of one device at the inputs ``u``."""
    vt = magnitude(u[0])
    ve = x[3]
    vfe = field_voltage(ve, u[2], c[COEFS.KE], c[COEFS.satA], c[COEFS.satB], c[COEFS.KD])
    vi = c[COEFS.Vref] - lag_out(x[0], vt, c[COEFS.TR]) + u[3]
    va = clip(c[COEFS.KA] * leadlag_out(x[1], vi, c[COEFS.TK], c[COEFS.TA]), c[COEFS.vamin], c[COEFS.vamax])
    vh_in = c[COEFS.KH] * (vfe - c[COEFS.VFELIM])
    vh = clip(leadlag_out(x[4], vh_in, c[COEFS.TJ], c[COEFS.TH]), 0.0, c[COEFS.VHMAX])
    vah = va - vh
    vr = clip(leadlag_out(x[2], vah, c[COEFS.TC], c[COEFS.TB]), vt * c[COEFS.vrmin], vt * c[COEFS.vrmax])
    return vt, vi, vfe, vh_in, vah, vr


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    ve = x[3]
    return ve * rectifier(c[COEFS.KC] * u[2] / ve if ve > 0 else 1e30)


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (5,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    vt, vi, vfe, vh_in, vah, vr = _chain(c, x, u)
    dx[0] = lag_rate(x[0], vt, c[COEFS.TR])
    dx[1] = lag_rate(x[1], vi, c[COEFS.TA])
    dx[2] = lag_rate(x[2], vah, c[COEFS.TB])
    rate = (vr - vfe) / c[COEFS.TE]
    dx[3] = 0.0 if (x[3] <= 0.0 and rate < 0) else rate
    dx[4] = lag_rate(x[4], vh_in, c[COEFS.TH])
