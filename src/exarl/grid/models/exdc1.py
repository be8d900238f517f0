"""EXDC1: IEEE type DC1A DC commutator exciter (PSS/E EXDC1).

States: sensed voltage ``vm`` (TR), lead-lag ``vll`` (TC/TB), regulator output ``vr``
(KA/TA, non-windup limits VRMIN..VRMAX), field voltage ``efd`` and rate-feedback
``xf`` (KF s/(1 + s TF))::

    u      = Vref - vm - (KF/TF efd - xf)
    d vll/dt = (u (1 - TC/TB) - vll) / TB ;  y = u TC/TB + vll     (y = u if TB = 0)
    d vr/dt  = (KA y - vr) / TA                                      (held at a limit)
    d efd/dt = (vr - (KE + Se(efd)) efd) / TE
    d xf/dt  = (KF/TF efd - xf) / TF

``Se(efd) = B (efd - A)^2 / efd`` through (E1, SE1) and (E2, SE2) (PSS/E quadratic).
A zero TR, TB or TA makes that block algebraic. Reference: IEEE Std 421.5 (DC1A),
PSS/E Model Library. Note: GridPACK's ``exdc1.cpp`` omits TE and saturation (it
integrates ``d efd/dt = vr - KE efd``); pass ``TE=1, SE1=0, SE2=0`` as overrides to
reproduce it (``tests/grid/test_gridpack_reference.py`` does).
"""

from __future__ import annotations

import warnings

import numpy as np

from exarl.grid.models.base import Param, quadratic_saturation, saturation

NAME = "EXDC1"
FAMILY = "exciter"
STATES = ("vm", "vll", "vr", "efd", "xf")

PARAMS = (
    Param("TR", 0.0, "s", "voltage transducer time constant", "nonnegative"),
    Param("KA", None, "pu", "regulator gain", "positive"),
    Param("TA", None, "s", "regulator time constant", "nonnegative"),
    Param("TB", 0.0, "s", "lead-lag lag time constant", "nonnegative"),
    Param("TC", 0.0, "s", "lead-lag lead time constant", "nonnegative"),
    Param("VRMAX", None, "pu", "regulator upper limit"),
    Param("VRMIN", None, "pu", "regulator lower limit"),
    Param("KE", None, "pu", "exciter self-excitation constant"),
    Param("TE", None, "s", "exciter time constant", "positive"),
    Param("KF", None, "pu", "rate feedback gain", "nonnegative"),
    Param("TF1", None, "s", "rate feedback time constant", "positive"),
    Param("Switch", 0.0, "-", "PSS/E switch (unused)"),
    Param("E1", 0.0, "pu", "field voltage of first saturation point", "nonnegative"),
    Param("SE1", 0.0, "pu", "saturation at E1", "nonnegative"),
    Param("E2", 0.0, "pu", "field voltage of second saturation point", "nonnegative"),
    Param("SE2", 0.0, "pu", "saturation at E2", "nonnegative"),
)


def prepare(p):
    """Derived constants and which optional blocks are present (python flags)."""
    e1 = np.where(p["E1"] > 0, p["E1"], 1.0)
    e2 = np.where(p["E2"] > 0, p["E2"], 1.2)
    p["_satA"], p["_satB"] = quadratic_saturation(p["SE1"], p["SE2"], e1, e2)
    p["_has_sat"] = bool(np.any(p["_satB"] > 0))
    for k in ("TR", "TB", "TA"):
        on = p[k] > 0
        p["_" + k] = "all" if on.all() else ("none" if not on.any() else "mixed")
        p["_" + k + "s"] = np.where(on, p[k], 1.0)
    p["_kftf"] = p["KF"] / p["TF1"]
    p["_tctb"] = np.where(p["TB"] > 0, p["TC"] / p["_TBs"], 1.0)


def _sat(p, efd):
    if not p["_has_sat"]:
        return 0.0
    return saturation(efd, p["_satA"], p["_satB"])


def init(p, efd0, vt0, where=None):
    """States for field voltage ``efd0`` and terminal voltage ``vt0`` (n, 1); sets ``Vref``."""
    prepare(p)
    vr0 = (p["KE"] + _sat(p, efd0)) * efd0
    out = (vr0 > p["VRMAX"]) | (vr0 < p["VRMIN"])
    if np.any(out):
        idx = np.flatnonzero(out)
        warnings.warn(f"EXDC1 {[where[i] if where else i for i in idx]}: initial VR outside VRMIN..VRMAX", stacklevel=2)
    y0 = vr0 / p["KA"]
    vll0 = np.where(p["TB"] > 0, y0 * (1.0 - p["_tctb"]), 0.0)
    xf0 = p["_kftf"] * efd0
    p["Vref"] = vt0 + y0
    return np.stack([vt0 + 0 * efd0, vll0, vr0, efd0, xf0])


def efd(p, x):
    """Field voltage output (n, B)."""
    return x[3]


def _pick(flag, mask, a, b):
    """``a`` where the block is present, ``b`` where it is algebraic; ``a``/``b`` are
    callables, evaluated only when their value is used."""
    if flag == "all":
        return a()
    if flag == "none":
        return b()
    return np.where(mask, a(), b())


def derivatives(p, x, vt, dx):
    """Fill ``dx`` (5, n, B) for terminal voltage magnitude ``vt`` (n, B)."""
    vm, vll, vr, e, xf = x[0], x[1], x[2], x[3], x[4]
    if p["_TR"] == "none":
        vmeas = vt
        dx[0] = 0.0
    else:
        tr_on = p["TR"] > 0
        vmeas = _pick(p["_TR"], tr_on, lambda: vm, lambda: vt)
        dx[0] = _pick(p["_TR"], tr_on, lambda: (vt - vm) / p["_TRs"], lambda: 0.0)
    fb = p["_kftf"] * e - xf
    u = p["Vref"] - vmeas - fb
    if p["_TB"] == "none":
        y = u
        dx[1] = 0.0
    else:
        tb_on = p["TB"] > 0
        y = _pick(p["_TB"], tb_on, lambda: u * p["_tctb"] + vll, lambda: u)
        dx[1] = _pick(p["_TB"], tb_on, lambda: (u * (1.0 - p["_tctb"]) - vll) / p["_TBs"], lambda: 0.0)
    vrmax, vrmin = p["VRMAX"], p["VRMIN"]
    if p["_TA"] == "none":
        dx[2] = 0.0
        vr_eff = np.minimum(np.maximum(p["KA"] * y, vrmin), vrmax)
    else:
        dvr = dx[2] if p["_TA"] == "all" else np.empty_like(vr)
        np.subtract(p["KA"] * y, vr, out=dvr)
        dvr /= p["_TAs"]
        # non-windup limits: no rise at VRMAX, no fall at VRMIN
        np.minimum(dvr, np.where(vr >= vrmax, 0.0, np.inf), out=dvr)
        np.maximum(dvr, np.where(vr <= vrmin, 0.0, -np.inf), out=dvr)
        vr_lim = np.minimum(np.maximum(vr, vrmin), vrmax)
        if p["_TA"] == "all":
            vr_eff = vr_lim
        else:
            ta_on = p["TA"] > 0
            dx[2] = np.where(ta_on, dvr, 0.0)
            vr_eff = np.where(ta_on, vr_lim, np.minimum(np.maximum(p["KA"] * y, vrmin), vrmax))
    field = p["KE"] * e if not p["_has_sat"] else (p["KE"] + _sat(p, e)) * e
    np.subtract(vr_eff, field, out=dx[3])
    dx[3] /= p["TE"]
    np.divide(fb, p["TF1"], out=dx[4])
