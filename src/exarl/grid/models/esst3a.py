"""ESST3A: IEEE type ST3A compound-source static exciter (PSS/E ESST3A).

States: sensed voltage ``vm`` (TR), lead-lag ``vll`` (TC/TB), regulator ``vr`` (KA/(1 + s TA),
non-windup VRMIN..VRMAX) and the inner field-voltage loop ``vmm`` (KM/(1 + s TM), non-windup
VMMIN..VMMAX)::

    VI  = clip(Vref - vm + Vs, VIMIN, VIMAX);   VA = (1 + s TC)/(1 + s TB) VI
    TA d vr/dt  = KA VA - vr                                      (vr = clip(KA VA) if TA = 0)
    VE  = |KP e^(j THETAP) Vt + j (KI + KP e^(j THETAP) XL) It|   (compound source, machine base)
    VB  = min(VE FEX(KC LadIfd / VE), VBMAX);   VG = min(KG Efd, VGMAX)
    TM d vmm/dt = KM (vr - VG) - vmm
    Efd = VB vmm

FEX is the rectifier regulation (:func:`~exarl.grid.models.lag.rectifier`); THETAP in degrees.
The under-excitation limiter input (an HV gate with VUEL) is not modelled (PSS/E's default:
no UEL). Steady state at t = 0: VM = Efd/VB, VR = VM/KM + VG, VA = VI = VR/KA; an initial VR or
VM outside its limits moves the limit to it (warned), an initial VI outside VIMIN..VIMAX is
warned (the case does not start in equilibrium). TM = 0 with KG > 0 (an algebraic loop through
Efd) is rejected. Reference: IEEE Std 421.5-1992 (ST3A); PSS/E Model Library (ESST3A); ANDES
``andes/models/exciter/esst3a.py`` draws the same blocks.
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
from exarl.grid.models.excitation import SHARED, shared
from exarl.grid.models.lag import (
    algebraic_loops,
    crossed_limits,
    lag_out,
    lag_rate,
    leadlag_out,
    nonwindup_rate,
    rectifier,
    rectifier_np,
    unrealisable_leadlags,
)

NAME = "ESST3A"
KIND = "exciter"
STATES = ("vm", "vll", "vr", "vmm")
FIELD_CURRENT = True
TERMINAL_CURRENT = True

PARAMS = (
    SHARED["TR"],
    Param("VIMAX", None, "pu", "voltage error upper limit"),
    Param("VIMIN", None, "pu", "voltage error lower limit"),
    Param("KM", None, "pu", "forward gain of the inner loop", "positive"),
    *shared("TC", "TB", "KA", "TA", "VRMAX", "VRMIN"),
    Param("KG", 0.0, "pu", "inner-loop feedback gain", "nonnegative"),
    Param("KP", None, "pu", "potential-source gain magnitude", "positive"),
    Param("KI", 0.0, "pu", "current-source gain", "nonnegative"),
    Param("VBMAX", None, "pu", "power-source voltage upper limit", "positive"),
    SHARED["KC"],
    Param("XL", 0.0, "pu", "reactance of the potential source", "nonnegative"),
    Param("VGMAX", None, "pu", "inner-loop feedback upper limit"),
    Param("THETAP", 0.0, "deg", "potential-source phase angle"),
    Param("TM", None, "s", "inner-loop time constant", "nonnegative"),
    Param("VMMAX", None, "pu", "inner-loop upper limit"),
    Param("VMMIN", None, "pu", "inner-loop lower limit"),
)

#: ``kpr + j kpi`` = KP e^(j THETAP); ``kx`` = KI + KP e^(j THETAP) XL (complex: ``kxr + j kxi``);
#: ``vrmax`` .. ``vmmin``: the limits in effect (moved to an initial point beyond them)
COEFS = coefficients("TR", "VIMAX", "VIMIN", "KM", "TC", "TB", "KA", "TA", "vrmax", "vrmin", "KG", "kpr", "kpi",
                     "kxr", "kxi", "VBMAX", "KC", "VGMAX", "TM", "vmmax", "vmmin", "Vref")


def check(p):
    """Unrealisable blocks, algebraic loops and crossed limits, as messages (index, text)."""
    return (unrealisable_leadlags(p, ("TC", "TB")) + algebraic_loops(p, ("TM", "KG"))
            + crossed_limits(p, ("VIMAX", "VIMIN"), ("VRMAX", "VRMIN"), ("VMMAX", "VMMIN")))


def _source(kp, kx, vt, it, kc, ifd):
    """``(VE, FEX)`` of the compound source (arrays or scalars)."""
    ve = np.abs(kp * vt + 1j * kx * it)
    return ve, rectifier_np(kc * ifd / np.where(ve > 0, ve, 1e-12))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: the complex source
    gains, ``Vref`` and the limits in effect (module docstring)."""
    kp = p["KP"] * np.exp(1j * np.radians(p["THETAP"]))
    kx = p["KI"] + kp * p["XL"]
    ve, fex = _source(kp, kx, u0.vt, u0.it, p["KC"], u0.ifd)
    vb = np.minimum(ve * fex, p["VBMAX"])
    vm0 = efd0 / vb
    vr0 = vm0 / p["KM"] + np.minimum(p["KG"] * efd0, p["VGMAX"])
    d = moved_limits(p, (("vrmax", "VRMAX", vr0 > p["VRMAX"], vr0), ("vrmin", "VRMIN", vr0 < p["VRMIN"], vr0),
                         ("vmmax", "VMMAX", vm0 > p["VMMAX"], vm0), ("vmmin", "VMMIN", vm0 < p["VMMIN"], vm0)),
                     where, NAME, "initial VR / VM", "moved to it")
    vi0 = vr0 / p["KA"]
    moved_limits(p, (("_", "VIMAX", vi0 > p["VIMAX"], vi0), ("_", "VIMIN", vi0 < p["VIMIN"], vi0)), where, NAME,
                 "initial voltage error", "holds it: the case starts out of equilibrium")
    vt0 = np.abs(u0.vt)
    d.update(kpr=kp.real, kpi=kp.imag, kxr=kx.real, kxi=kx.imag, Vref=vt0 + vi0 - u0.vs)
    return ControlInit(np.stack([vt0, vi0, vr0, vm0]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """``(|Vt|, vi, va, vr, vb)`` of one device at the inputs ``u``."""
    vt = magnitude(u[0])
    vi = clip(c[COEFS.Vref] - lag_out(x[0], vt, c[COEFS.TR]) + u[3], c[COEFS.VIMIN], c[COEFS.VIMAX])
    va = leadlag_out(x[1], vi, c[COEFS.TC], c[COEFS.TB])
    vr = clip(x[2] if c[COEFS.TA] > 0 else c[COEFS.KA] * va, c[COEFS.vrmin], c[COEFS.vrmax])
    ve = magnitude(complex(c[COEFS.kpr], c[COEFS.kpi]) * u[0] + 1j * complex(c[COEFS.kxr], c[COEFS.kxi]) * u[1])
    i_n = c[COEFS.KC] * u[2] / ve if ve > 0 else 1e12
    vb = np.minimum(ve * rectifier(i_n), c[COEFS.VBMAX])
    return vt, vi, va, vr, vb


@jit
def _vm(c, x, vr, vb):
    """The inner loop's output VM (TM = 0: algebraic, KG = 0 by :func:`check`)."""
    if c[COEFS.TM] > 0:
        return clip(x[3], c[COEFS.vmmin], c[COEFS.vmmax])
    return clip(c[COEFS.KM] * vr, c[COEFS.vmmin], c[COEFS.vmmax])


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    _, _, _, vr, vb = _chain(c, x, u)
    return vb * _vm(c, x, vr, vb)


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (4,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    vt, vi, va, vr, vb = _chain(c, x, u)
    dx[0] = lag_rate(x[0], vt, c[COEFS.TR])
    dx[1] = lag_rate(x[1], vi, c[COEFS.TB])
    dx[2] = (nonwindup_rate(x[2], c[COEFS.KA] * va, c[COEFS.TA], c[COEFS.vrmin], c[COEFS.vrmax])
             if c[COEFS.TA] > 0 else 0.0)
    if c[COEFS.TM] > 0:
        vg = np.minimum(c[COEFS.KG] * vb * _vm(c, x, vr, vb), c[COEFS.VGMAX])
        dx[3] = nonwindup_rate(x[3], c[COEFS.KM] * (vr - vg), c[COEFS.TM], c[COEFS.vmmin], c[COEFS.vmmax])
    else:
        dx[3] = 0.0
