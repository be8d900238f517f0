"""EXST1: IEEE type ST1 static (potential-source, controlled-rectifier) exciter (PSS/E EXST1).

States: sensed voltage ``vm`` (TR), lead-lag ``vll`` (TC/TB), regulator ``vr`` (KA/(1 + s TA))
and rate feedback ``xf`` (KF s/(1 + s TF) on Efd)::

    VI   = clip(Vref - vm + Vs - VF, VIMIN, VIMAX)      VF = KF (Efd - xf)/TF,  TF d xf/dt = Efd - xf
    VA   = (1 + s TC)/(1 + s TB) VI ;  TA d vr/dt = KA VA - vr    (vr = KA VA if TA = 0)
    Efd  = clip(vr, |Vt| VRMIN, |Vt| VRMAX - KC LadIfd)

The output limits are the rectifier's ceiling, proportional to the terminal voltage and reduced
by the commutation (KC, the field current LadIfd); they clamp the output only, so the regulator
state winds up beyond them (PSS/E draws them on the output of the KA/(1 + s TA) block). Efd at
t = 0 outside them moves VRMAX (VRMIN) so that the limit passes through the initial Efd
(warned). A zero TR, TB or TA makes that block algebraic (TA = 0 only without rate feedback,
KF = 0). ANDES 2.0's EXST1 limits the output to ``VRMAX - KC LadIfd`` / ``VRMIN`` without the
|Vt| factor and feeds back the unlimited regulator output; the two agree while no limit binds
(the WECC 179 records: VRMAX 9999). Reference: IEEE Std 421.5-1992 (ST1A); PSS/E Model Library
(EXST1).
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
from exarl.grid.models.lag import algebraic_loops, crossed_limits, lag_out, lag_rate, leadlag_out, unrealisable_leadlags

NAME = "EXST1"
KIND = "exciter"
STATES = ("vm", "vll", "vr", "xf")
FIELD_CURRENT = True

PARAMS = (
    SHARED["TR"],
    Param("VIMAX", None, "pu", "voltage error upper limit"),
    Param("VIMIN", None, "pu", "voltage error lower limit"),
    *shared("TC", "TB", "KA", "TA"),
    Param("VRMAX", None, "pu", "output upper limit, times |Vt| (pu/pu)"),
    Param("VRMIN", None, "pu", "output lower limit, times |Vt| (pu/pu)"),
    Param("KC", 0.0, "pu", "rectifier commutation (field current) factor", "nonnegative"),
    *shared("KF", "TF"),
)

#: ``vrmax``, ``vrmin``: the output limits in effect (VRMAX, VRMIN or moved to the initial Efd)
COEFS = coefficients("TR", "VIMAX", "VIMIN", "TC", "TB", "KA", "TA", "vrmax", "vrmin", "KC", "KF", "TF", "Vref")


def check(p):
    """Unrealisable blocks and crossed limits, as messages (index, text)."""
    return (unrealisable_leadlags(p, ("TC", "TB")) + algebraic_loops(p, ("TA", "KF"))
            + crossed_limits(p, ("VIMAX", "VIMIN"), ("VRMAX", "VRMIN")))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0``; derived: ``Vref`` and the
    output limits in effect (an initial Efd beyond them moves VRMAX / VRMIN, warned; an initial
    voltage error beyond VIMAX/VIMIN is warned too: the case does not start in equilibrium)."""
    vt0 = np.abs(u0.vt)
    hi0, lo0 = vt0 * p["VRMAX"] - p["KC"] * u0.ifd, vt0 * p["VRMIN"]
    d = moved_limits(p, (("vrmax", "VRMAX", efd0 > hi0, (efd0 + p["KC"] * u0.ifd) / vt0),
                         ("vrmin", "VRMIN", efd0 < lo0, efd0 / vt0)), where, NAME, "initial Efd", "moved to it")
    vi0 = efd0 / p["KA"]
    moved_limits(p, (("_", "VIMAX", vi0 > p["VIMAX"], vi0), ("_", "VIMIN", vi0 < p["VIMIN"], vi0)), where, NAME,
                 "initial voltage error", "holds it: the case starts out of equilibrium")
    d["Vref"] = vt0 + vi0 - u0.vs
    return ControlInit(np.stack([vt0, vi0, efd0, efd0]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """``(|Vt|, vi, va, efd)`` of one device at the inputs ``u``."""
    vt = magnitude(u[0])
    vmeas = lag_out(x[0], vt, c[COEFS.TR])
    lo, hi = vt * c[COEFS.vrmin], vt * c[COEFS.vrmax] - c[COEFS.KC] * u[2]
    # with TA = 0 there is no rate feedback (check: KF = 0), so VI does not depend on Efd
    efd_r = clip(x[2], lo, hi) if c[COEFS.TA] > 0 else 0.0
    vf = c[COEFS.KF] * (efd_r - x[3]) / c[COEFS.TF] if c[COEFS.TA] > 0 else 0.0
    vi = clip(c[COEFS.Vref] - vmeas + u[3] - vf, c[COEFS.VIMIN], c[COEFS.VIMAX])
    va = leadlag_out(x[1], vi, c[COEFS.TC], c[COEFS.TB])
    e = efd_r if c[COEFS.TA] > 0 else clip(c[COEFS.KA] * va, lo, hi)
    return vt, vi, va, e


@jit
def efd(c, x, u):
    """Field voltage (pu) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    return _chain(c, x, u)[3]


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (4,) of one device at the inputs ``u`` (:data:`ExciterInput`)."""
    vt, vi, va, e = _chain(c, x, u)
    dx[0] = lag_rate(x[0], vt, c[COEFS.TR])
    dx[1] = lag_rate(x[1], vi, c[COEFS.TB])
    dx[2] = lag_rate(x[2], c[COEFS.KA] * va, c[COEFS.TA])
    dx[3] = (e - x[3]) / c[COEFS.TF]
