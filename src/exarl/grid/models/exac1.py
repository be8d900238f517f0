"""EXAC1: IEEE type AC1 alternator-rectifier exciter (PSS/E EXAC1).

States: sensed voltage ``vm`` (TR), lead-lag ``vll`` (TC/TB), regulator ``vr`` (KA/(1 + s TA),
non-windup VRMIN..VRMAX), exciter alternator voltage ``ve`` (integrator TE) and the rate
feedback's ``xf`` (KF s/(1 + s TF) on VFE)::

    VFE = KE VE + Se(VE) VE + KD LadIfd        VF = KF (VFE - xf)/TF,  TF d xf/dt = VFE - xf
    VI  = Vref - vm - VF + Vs ;  VA = (1 + s TC)/(1 + s TB) VI
    TA d vr/dt = KA VA - vr   (held at VRMIN/VRMAX)
    TE d ve/dt = VR - VFE
    Efd = VE FEX(KC LadIfd / VE)

FEX is the rectifier regulation (:func:`~exarl.grid.models.lag.rectifier`), ``Se`` the PSS/E
quadratic saturation through (E1, SE1), (E2, SE2). The steady state at t = 0 solves
``Efd0 = VE FEX(KC Ifd0 / VE)`` for VE in closed form on each of FEX's pieces. An initial VR
outside VRMIN..VRMAX moves the limit to it (warned). TA = 0 with KF > 0 is an algebraic loop
and rejected. The module also holds :mod:`~exarl.grid.models.esac1a`'s variant (``vamax``..:
VAMAX/VAMIN on the lag, VRMAX/VRMIN clamping its output, VE >= 0). Reference: IEEE Std 421.5-1992
(AC1A); PSS/E Model Library (EXAC1); ANDES ``andes/models/exciter/exac1.py``.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import (
    UNLIMITED,
    ControlInit,
    ExciterInput,
    Values,
    clip,
    coefficients,
    jit,
    magnitude,
    moved_limits,
    packer,
)
from exarl.grid.models.excitation import SATURATION, field_voltage, rectifier_start, shared
from exarl.grid.models.lag import (
    algebraic_loops,
    crossed_limits,
    lag_out,
    lag_rate,
    leadlag_out,
    nonwindup_rate,
    rectifier,
    unrealisable_leadlags,
)

NAME = "EXAC1"
KIND = "exciter"
STATES = ("vm", "vll", "vr", "ve", "xf")
FIELD_CURRENT = True

PARAMS = (*shared("TR", "TB", "TC", "KA", "TA", "VRMAX", "VRMIN", "TE", "KF", "TF", "KC", "KD", "KE"), *SATURATION)

#: ``vamax``/``vamin``: the regulator lag's non-windup limits in effect; ``vrmax``/``vrmin``:
#: a clamp of its output (EXAC1: none); ``vemin``: VE's lower limit (EXAC1: none)
COEFS = coefficients("TR", "TB", "TC", "KA", "TA", "vamax", "vamin", "vrmax", "vrmin", "TE", "KF", "TF", "KC",
                     "KD", "KE", "satA", "satB", "vemin", "Vref")


def check(p):
    """Unrealisable blocks, algebraic loops and crossed limits, as messages (index, text)."""
    return (unrealisable_leadlags(p, ("TC", "TB")) + algebraic_loops(p, ("TA", "KF"))
            + crossed_limits(p, ("VRMAX", "VRMIN")))


def initial(p, efd0, u0: ExciterInput, where, name, limits):
    """States and derived values at ``efd0``, ``u0`` for the regulator limits ``limits``:
    ``(lag upper, lag lower, clamp upper, clamp lower)`` parameter names (a clamp None: none)
    and VE's lower limit ``vemin`` (n, 1); a limit beyond the initial VR moves to it (warned)."""
    ve, vfe, sat_a, sat_b = rectifier_start(p, efd0, u0.ifd, where, name)
    hi, lo, chi, clo, vemin = limits
    big = np.full_like(vfe, UNLIMITED)
    moves = [("vamax", hi, vfe > p[hi], vfe), ("vamin", lo, vfe < p[lo], vfe)]
    moves += [("vrmax", chi, vfe > p[chi], vfe), ("vrmin", clo, vfe < p[clo], vfe)] if chi else []
    d = moved_limits(p, moves, where, name, "initial regulator output", "moved to it")
    if not chi:
        d.update(vrmax=big, vrmin=-big)
    d.update(vemin=vemin, satA=sat_a, satB=sat_b)
    vt0 = np.abs(u0.vt)
    vi0 = vfe / p["KA"]
    d["Vref"] = vt0 + vi0 - u0.vs
    return ControlInit(np.stack([vt0, vi0, vfe, ve, vfe]), Values(d))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: saturation,
    ``Vref`` and the limits in effect (module docstring)."""
    return initial(p, efd0, u0, where, NAME, ("VRMAX", "VRMIN", None, None, np.full_like(efd0, -UNLIMITED)))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """``(|Vt|, vi, va, vr, ve, vfe)`` of one device at the inputs ``u``."""
    vt = magnitude(u[0])
    ve = x[3]
    vfe = field_voltage(ve, u[2], c[COEFS.KE], c[COEFS.satA], c[COEFS.satB], c[COEFS.KD])
    vf = c[COEFS.KF] * (vfe - x[4]) / c[COEFS.TF]
    vi = c[COEFS.Vref] - lag_out(x[0], vt, c[COEFS.TR]) - vf + u[3]
    va = leadlag_out(x[1], vi, c[COEFS.TC], c[COEFS.TB])
    ra = clip(x[2], c[COEFS.vamin], c[COEFS.vamax]) if c[COEFS.TA] > 0 else clip(c[COEFS.KA] * va, c[COEFS.vamin],
                                                                                 c[COEFS.vamax])
    return vt, vi, va, clip(ra, c[COEFS.vrmin], c[COEFS.vrmax]), ve, vfe


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    ve = x[3]
    i_n = c[COEFS.KC] * u[2] / ve if ve > 0 else UNLIMITED
    return ve * rectifier(i_n)


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (5,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    vt, vi, va, vr, ve, vfe = _chain(c, x, u)
    dx[0] = lag_rate(x[0], vt, c[COEFS.TR])
    dx[1] = lag_rate(x[1], vi, c[COEFS.TB])
    dx[2] = (nonwindup_rate(x[2], c[COEFS.KA] * va, c[COEFS.TA], c[COEFS.vamin], c[COEFS.vamax])
             if c[COEFS.TA] > 0 else 0.0)
    rate = (vr - vfe) / c[COEFS.TE]
    dx[3] = 0.0 if (ve <= c[COEFS.vemin] and rate < 0) else rate
    dx[4] = (vfe - x[4]) / c[COEFS.TF]
