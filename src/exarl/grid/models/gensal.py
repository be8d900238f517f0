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

from exarl.grid.models.base import (
    GeneratorInit,
    Param,
    Values,
    coefficients,
    jit,
    packer,
    quadratic_saturation,
    saturation,
)

NAME = "GENSAL"
KIND = "generator"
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
    Param("ra", 0.0, "pu", "armature resistance Ra (raw ZSORCE real part)", "nonnegative", "raw"),
)
COEFS = coefficients("Td10", "Td20", "Tq20", "D", "k1", "k2", "k3", "yr", "yi", "inv2h", "xpl", "xdp", "xqpp",
                     "satA", "satB")


def check(p):
    """Reactance ordering violations as messages (index, text)."""
    bad = []
    for i in range(p["Xd"].shape[0]):
        xd, xdp, xdpp, xl = (float(p[k][i, 0]) for k in ("Xd", "Xd1", "Xd2", "Xl"))
        if not (xd >= xdp > xdpp >= xl):  # X''d = Xl: psi''d is psi_kd (no division by X''d - Xl)
            bad.append((i, f"need Xd >= X'd > X''d >= Xl, got {xd:g}, {xdp:g}, {xdpp:g}, {xl:g}"))
    return bad


def admittance(p):
    """Norton admittance 1/(Ra + j X''d), shape (n, 1), machine base."""
    return 1.0 / (p["ra"] + 1j * p["Xd2"])


def constants(p) -> dict:
    """The derived constants of the equations (names as in :data:`COEFS`), (n, 1) each."""
    xp, xpp, xl, xd, xq = p["Xd1"], p["Xd2"], p["Xl"], p["Xd"], p["Xq"]
    y = admittance(p)
    sat_a, sat_b = quadratic_saturation(p["S10"], p["S12"])
    return dict(k1=(xpp - xl) / (xp - xl), k2=(xp - xpp) / (xp - xl), k3=(xp - xpp) / (xp - xl) ** 2,
                yr=y.real, yi=y.imag, inv2h=0.5 / p["H"], xpl=xp - xl, xdp=xd - xp, xqpp=xq - xpp,
                satA=sat_a, satB=sat_b)


def init(p, v, s) -> GeneratorInit:
    """Steady state at terminal voltage ``v`` and output ``s`` (both (n, 1), machine base):
    ``x`` (5, n, 1), ``efd`` and ``pm`` (n, 1), ``derived`` (:func:`constants`)."""
    d = constants(p)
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
    efd = eqp * (1.0 + saturation.py_func(eqp, d["satA"], d["satB"])) + (xd - xp) * id_
    pm = psidpp * iq - psiqpp * id_
    x = np.stack([delta, np.zeros_like(delta), eqp, psikd, psiqpp])
    return GeneratorInit(x, efd, pm, Values(d))


pack = packer(COEFS)


@jit
def _rotor(c, x):
    """``(psi''d, 1 + omega, E'' in the rotor frame)`` of one device."""
    psidpp = x[2] * c[COEFS.k1] + x[3] * c[COEFS.k2]
    w1 = 1.0 + x[1]
    return psidpp, w1, w1 * (psidpp + 1j * x[4])


@jit
def source(c, x):
    """``(E'', exp(j delta))``: internal voltage (complex, pu machine base, network frame)
    of one device and its rotor position phasor."""
    rot = np.cos(x[0]) + 1j * np.sin(x[0])
    return _rotor(c, x)[2] * rot, rot


@jit
def _ladifd(c, eqp, id_, kd):
    """Field current LadIfd (pu machine base) for the d-axis current ``id_`` and damper term
    ``kd = eqp - psikd - (X'd - Xl) Id``: the bracket of ``d eqp/dt``."""
    return c[COEFS.xdp] * (id_ + c[COEFS.k3] * kd) + eqp * (1.0 + saturation(eqp, c[COEFS.satA], c[COEFS.satB]))


@jit
def _rotor_current(c, x, rot, v):
    """``(psi''d, 1 + omega, I)``: the terminal current ``I`` (complex pu machine base) in
    the rotor frame (real = q axis, imaginary = -d axis)."""
    psidpp, w1, er = _rotor(c, x)
    return psidpp, w1, (er - v * np.conj(rot)) * complex(c[COEFS.yr], c[COEFS.yi])


@jit
def field_current(c, x, rot, v):
    """Field current LadIfd (pu machine base) of one device at terminal voltage ``v``
    (complex pu) and rotor phasor ``rot`` (:func:`source`)."""
    _, _, ir = _rotor_current(c, x, rot, v)
    id_ = -ir.imag
    return _ladifd(c, x[2], id_, x[2] - x[3] - c[COEFS.xpl] * id_)


@jit
def derivatives(c, x, rot, v, efd, pm, dx):
    """Fill ``dx`` (5,) for the rotor phasor ``rot`` (:func:`source`), terminal voltage ``v``
    (complex pu), field voltage ``efd`` and mechanical power ``pm`` (pu); returns the
    electrical torque Te (pu)."""
    w, eqp, psikd, psiqpp = x[1], x[2], x[3], x[4]
    psidpp, w1, ir = _rotor_current(c, x, rot, v)
    iq, id_ = ir.real, -ir.imag
    te = psidpp * iq - psiqpp * id_
    kd = eqp - psikd - c[COEFS.xpl] * id_
    dx[0] = w * OMEGA_B
    dx[1] = ((pm - c[COEFS.D] * w) / w1 - te) * c[COEFS.inv2h]
    dx[2] = (efd - _ladifd(c, eqp, id_, kd)) / c[COEFS.Td10]
    dx[3] = kd / c[COEFS.Td20]
    dx[4] = (-psiqpp - c[COEFS.xqpp] * iq) / c[COEFS.Tq20]
    return te
