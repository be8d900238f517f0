"""GENSAL: salient-pole machine with quadratic saturation on E'q (PSS/E model).

States (machine MVA base; ``omega`` is the speed deviation, pu): rotor angle ``delta``
(rad), ``omega``, transient flux ``eqp`` (E'q), d-axis damper flux ``psikd`` and
q-axis subtransient flux ``psiqpp`` (psi''q). With ``X''q = X''d`` the stator is a
Norton source: ``I = (E'' - V) / (Ra + j X''d)`` with, in the rotor frame
(real = q axis, imaginary = -d axis)::

    psi''d = eqp (X''d - Xl)/(X'd - Xl) + psikd (X'd - X''d)/(X'd - Xl)
    E''    = (1 + omega) (psi''d + j psi''q) exp(j delta)
    Te     = psi''d Iq - psi''q Id
    LadIfd = eqp (1 + Se(eqp)) + (Xd - X'd) (Id + (X'd - X''d)/(X'd - Xl)^2 (eqp - psikd - (X'd - Xl) Id))
    d delta/dt  = omega_b omega
    d omega/dt  = ((Pm - D omega)/(1 + omega) - Te) / (2 H)
    d eqp/dt    = (Efd - LadIfd) / Td10
    d psikd/dt  = (eqp - psikd - (X'd - Xl) Id) / Td20
    d psiqpp/dt = (-psiqpp - (Xq - X''d) Iq) / Tq20

``Se(x) = B (x - A)^2 / x`` through ``Se(1.0) = S1``, ``Se(1.2) = S12``.
References: PSS/E Model Library (GENSAL); GridPACK ``gensal.cpp`` uses the same equations.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import Param, quadratic_saturation, saturation

NAME = "GENSAL"
FAMILY = "generator"
STATES = ("delta", "omega", "eqp", "psikd", "psiqpp")
OMEGA_B = 2.0 * np.pi * 60.0

PARAMS = (
    Param("Td10", None, "s", "d-axis transient open-circuit time constant", "positive"),
    Param("Td20", None, "s", "d-axis subtransient open-circuit time constant", "positive"),
    Param("Tq20", None, "s", "q-axis subtransient open-circuit time constant", "positive"),
    Param("H", None, "s", "inertia constant", "positive"),
    Param("D", 0.0, "pu", "speed damping", "nonnegative"),
    Param("Xd", None, "pu", "d-axis synchronous reactance", "positive"),
    Param("Xq", None, "pu", "q-axis synchronous reactance", "positive"),
    Param("Xd1", None, "pu", "d-axis transient reactance", "positive"),
    Param("Xd2", None, "pu", "subtransient reactance (= X''q)", "positive"),
    Param("Xl", None, "pu", "stator leakage reactance", "nonnegative"),
    Param("S10", 0.0, "pu", "saturation at 1.0 pu flux", "nonnegative"),
    Param("S12", 0.0, "pu", "saturation at 1.2 pu flux", "nonnegative"),
    Param("ra", 0.0, "pu", "armature resistance Ra (raw ZSORCE real part)", "nonnegative"),
)


def check(p):
    """Reactance ordering violations as messages (index, text)."""
    bad = []
    for i in range(p["Xd"].shape[0]):
        xd, xdp, xdpp, xl = (float(p[k][i, 0]) for k in ("Xd", "Xd1", "Xd2", "Xl"))
        if not (xd >= xdp > xdpp > xl):
            bad.append((i, f"need Xd >= X'd > X''d > Xl, got {xd:g}, {xdp:g}, {xdpp:g}, {xl:g}"))
    return bad


def admittance(p):
    """Norton admittance 1/(Ra + j X''d), shape (n, 1), machine base."""
    return 1.0 / (p["ra"] + 1j * p["Xd2"])


def prepare(p):
    """Derived constants (stored in ``p`` under names starting with ``_``)."""
    xp, xpp, xl, xd, xq = p["Xd1"], p["Xd2"], p["Xl"], p["Xd"], p["Xq"]
    p["_k1"] = (xpp - xl) / (xp - xl)
    p["_k2"] = (xp - xpp) / (xp - xl)
    p["_k3"] = (xp - xpp) / (xp - xl) ** 2
    p["_y"] = admittance(p)
    p["_inv2h"] = 0.5 / p["H"]
    p["_xpl"], p["_xdp"], p["_xqpp"] = xp - xl, xd - xp, xq - xpp
    p["_has_d"] = bool(np.any(p["D"] != 0))
    p["_satA"], p["_satB"] = quadratic_saturation(p["S10"], p["S12"])
    p["_has_sat"] = bool(np.any(p["_satB"] > 0))


def _sat(p, x):
    if "_satA" not in p:
        prepare(p)
    if not p["_has_sat"]:
        return 0.0
    return saturation(x, p["_satA"], p["_satB"])


def init(p, v, s):
    """Steady state at terminal voltage ``v`` and output ``s`` (both (n, 1), machine base).

    Returns ``(x (5, n, 1), efd (n, 1), pm (n, 1))``.
    """
    prepare(p)
    ra, xq, xpp, xp, xl, xd = p["ra"], p["Xq"], p["Xd2"], p["Xd1"], p["Xl"], p["Xd"]
    i = np.conj(s / v)
    delta = np.angle(v + (ra + 1j * xq) * i)
    rot = np.exp(-1j * delta)
    ir = i * rot
    iq, id_ = ir.real, -ir.imag
    epp = (v + (ra + 1j * xpp) * i) * rot
    psidpp, psiqpp = epp.real, epp.imag
    eqp = psidpp + id_ * (xp - xpp)
    psikd = eqp - (xp - xl) * id_
    efd = eqp * (1.0 + _sat(p, eqp)) + (xd - xp) * id_
    pm = psidpp * iq - psiqpp * id_
    x = np.stack([delta, np.zeros_like(delta), eqp, psikd, psiqpp])
    return x, efd, pm


def _rotation(delta):
    """``exp(j delta)`` (n, B) complex, as cos + j sin (numpy's complex exp costs more)."""
    rot = np.empty(delta.shape, complex)
    np.cos(delta, out=rot.real)
    np.sin(delta, out=rot.imag)
    return rot


def source(p, x, work=None):
    """Internal voltage E'' (n, B) complex, network frame.

    If ``work`` (a dict) is given, ``psi''d``, ``1 + omega``, the rotor-frame E'' (``er``)
    and the rotation ``exp(j delta)`` are left in it for :func:`derivatives` on the same state.
    """
    psidpp = x[2] * p["_k1"] + x[3] * p["_k2"]
    rot = _rotation(x[0])
    w1 = 1.0 + x[1]
    er = w1 * (psidpp + 1j * x[4])
    if work is not None:
        work["psidpp"], work["w1"], work["er"], work["rot"] = psidpp, w1, er, rot
    return er * rot


def derivatives(p, x, v, efd, pm, dx, work=None):
    """Fill ``dx`` (5, n, B) given terminal voltage ``v`` (n, B) complex; returns Te.

    ``work`` may hold ``psidpp``, ``w1``, ``er`` and ``rot`` from :func:`source` on the same state.
    """
    if "_xpl" not in p:
        prepare(p)
    delta, w, eqp, psikd, psiqpp = x[0], x[1], x[2], x[3], x[4]   # (indexing beats unpacking)
    if work is not None and "er" in work:
        psidpp, w1, er, rot = work["psidpp"], work["w1"], work["er"], work["rot"]
    else:
        psidpp = eqp * p["_k1"] + psikd * p["_k2"]
        w1 = 1.0 + w
        er = w1 * (psidpp + 1j * psiqpp)
        rot = _rotation(delta)
    ir = (er - v * np.conj(rot)) * p["_y"]
    iq, id_ = ir.real, -ir.imag
    te = psidpp * iq - psiqpp * id_
    kd = eqp - psikd - p["_xpl"] * id_
    ladifd = p["_xdp"] * (id_ + p["_k3"] * kd)
    ladifd += eqp * (1.0 + _sat(p, eqp)) if p["_has_sat"] else eqp
    np.multiply(w, OMEGA_B, out=dx[0])
    acc = (pm - p["D"] * w if p["_has_d"] else pm) / w1      # D = 0: skip the damping term
    acc -= te
    np.multiply(acc, p["_inv2h"], out=dx[1])
    np.subtract(efd, ladifd, out=dx[2])
    dx[2] /= p["Td10"]
    np.divide(kd, p["Td20"], out=dx[3])
    np.divide(-psiqpp - p["_xqpp"] * iq, p["Tq20"], out=dx[4])
    return te
