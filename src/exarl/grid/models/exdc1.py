"""EXDC1: IEEE type DC1A DC commutator exciter (PSS/E EXDC1).

States: sensed voltage ``vm`` (TR), lead-lag ``vll`` (TC/TB), regulator output ``vr``
(KA/TA, non-windup limits VRMIN..VRMAX), field voltage ``efd`` and rate-feedback
``xf`` (KF s/(1 + s TF))::

    u      = Vref - vm - (KF/TF efd - xf) + Vs                    (Vs: the stabiliser's VOTHSG)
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

from exarl.grid.models.base import (
    ControlInit,
    ExciterInput,
    Param,
    Values,
    clip,
    coefficients,
    jit,
    magnitude,
    packer,
    saturation,
)
from exarl.grid.models.excitation import SATURATION, saturation_coefficients, shared
from exarl.grid.models.lag import lag_out, lag_rate, nonwindup_rate

NAME = "EXDC1"
KIND = "exciter"
STATES = ("vm", "vll", "vr", "efd", "xf")

PARAMS = (
    *shared("TR", "KA"),
    Param("TA", None, "s", "regulator time constant", "nonnegative"),
    *shared("TB", "TC", "VRMAX", "VRMIN", "KE", "TE"),
    Param("KF", None, "pu", "rate feedback gain", "nonnegative"),
    Param("TF1", None, "s", "rate feedback time constant", "positive"),
    Param("Switch", 0.0, "-", "PSS/E switch (unused)"),
    *SATURATION,
)


#: ``vtlim``: 1 if the regulator limits are proportional to |Vt| (ESDC2A), else 0
COEFS = coefficients("TR", "TB", "TA", "KA", "VRMAX", "VRMIN", "KE", "TE", "TF1", "kftf", "tctb", "Vref",
                     "satA", "satB", "vtlim")


def constants(p) -> dict:
    """The derived constants of the equations (names as in :data:`COEFS`), (n, 1) each."""
    sat_a, sat_b = saturation_coefficients(p)
    vtlim = p["vtlim"] if "vtlim" in p else np.zeros_like(p["KA"])
    return dict(satA=sat_a, satB=sat_b, kftf=p["KF"] / p["TF1"], vtlim=vtlim,
                tctb=np.where(p["TB"] > 0, p["TC"] / np.where(p["TB"] > 0, p["TB"], 1.0), 1.0))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """States for field voltage ``efd0`` (n, 1) at the inputs ``u0`` (:data:`ExciterInput`,
    (n, 1) each: the terminal voltage's magnitude and the stabiliser output are used); the
    derived values are :func:`constants` and the voltage reference ``Vref``."""
    d = constants(p)
    vt0 = np.abs(u0.vt)
    vr0 = (p["KE"] + saturation.py_func(efd0, d["satA"], d["satB"])) * efd0
    scale = np.where(d["vtlim"] > 0, vt0, 1.0)
    out = (vr0 > p["VRMAX"] * scale) | (vr0 < p["VRMIN"] * scale)
    if np.any(out):
        idx = np.flatnonzero(out)
        warnings.warn(f"EXDC1 {[where[i] if where else i for i in idx]}: initial VR outside VRMIN..VRMAX",
                      stacklevel=2)
    y0 = vr0 / p["KA"]
    vll0 = np.where(p["TB"] > 0, y0 * (1.0 - d["tctb"]), 0.0)
    xf0 = d["kftf"] * efd0
    d["Vref"] = vt0 + y0 - u0.vs
    return ControlInit(np.stack([vt0 + 0 * efd0, vll0, vr0, efd0, xf0]), Values(d))


pack = packer(COEFS)


def mapped(as_exdc1):
    """``(init, pack)`` of a model that is EXDC1 on its parameters mapped to EXDC1's by
    ``as_exdc1`` (IEEET1, ESDC1A, ESDC2A: their modules declare only the mapping)."""
    def mapped_init(p, efd0, u0, where=None):
        return init(as_exdc1(p), efd0, u0, where)

    def mapped_pack(p, derived):
        return pack(as_exdc1(p), derived)

    return mapped_init, mapped_pack


@jit
def efd(c, x, u):
    """Field voltage output (pu) of one device (``u``: :data:`ExciterInput`, unused)."""
    return x[3]


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (5,) of one device at the inputs ``u`` (:data:`ExciterInput`: the
    terminal voltage's magnitude and the stabiliser output are used); a zero TR, TB or TA
    makes that block algebraic (its derivative 0)."""
    vm, vll, vr, e, xf = x[0], x[1], x[2], x[3], x[4]
    vt = magnitude(u[0])
    dx[0] = lag_rate(vm, vt, c[COEFS.TR])
    fb = c[COEFS.kftf] * e - xf
    err = c[COEFS.Vref] - lag_out(vm, vt, c[COEFS.TR]) - fb + u[3]
    if c[COEFS.TB] > 0:                                      # lead-lag, its state the lag of err (1 - TC/TB)
        y = err * c[COEFS.tctb] + vll
        dx[1] = (err * (1.0 - c[COEFS.tctb]) - vll) / c[COEFS.TB]
    else:
        y = err
        dx[1] = 0.0
    vrmax, vrmin = c[COEFS.VRMAX], c[COEFS.VRMIN]
    if c[COEFS.vtlim] > 0:                                   # ESDC2A: limits times |Vt|
        vrmax, vrmin = vrmax * vt, vrmin * vt
    if c[COEFS.TA] > 0:
        dx[2] = nonwindup_rate(vr, c[COEFS.KA] * y, c[COEFS.TA], vrmin, vrmax)
        vr_eff = clip(vr, vrmin, vrmax)
    else:
        dx[2] = 0.0
        vr_eff = clip(c[COEFS.KA] * y, vrmin, vrmax)
    dx[3] = (vr_eff - (c[COEFS.KE] + saturation(e, c[COEFS.satA], c[COEFS.satB])) * e) / c[COEFS.TE]
    dx[4] = fb / c[COEFS.TF1]
