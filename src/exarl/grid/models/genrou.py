"""GENROU: round-rotor machine, two damper circuits per axis, quadratic saturation (PSS/E).

States (machine base; ``omega`` = speed deviation): ``delta``, ``omega``, ``eqp`` (E'q),
``psikd``, ``phi1q`` (= -E'd) and ``phi2q`` (= -psi_kq). With ``X''q = X''d`` the stator
is a Norton source ``(E'' - V)/(Ra + j X''d)``; in the rotor frame (real = q axis,
imaginary = -d axis) ``E'' = (1 + k omega)(psi''d + j psi''q) exp(j delta)`` with::

    psi''d = eqp k1d + psikd k2d,   k1d = (X''d - Xl)/(X'd - Xl), k2d = (X'd - X''d)/(X'd - Xl)
    psi''q = phi1q k1q + phi2q k2q, k1q = (X''q - Xl)/(X'q - Xl), k2q = (X'q - X''q)/(X'q - Xl)
    Se = Se(|psi''|)  (B (x - A)^2 / x through S(1.0), S(1.2))
    LadIfd           = eqp + (Xd - X'd)(Id + k3d (eqp - psikd - (X'd - Xl) Id)) + Se psi''d
    T'do  d eqp/dt   = Efd - LadIfd
    T''do d psikd/dt = eqp - psikd - (X'd - Xl) Id
    T'qo  d phi1q/dt = -[phi1q + (Xq - X'q)(Iq + k3q (phi1q - phi2q - (X'q - Xl) Iq)) + Se psi''q (Xq - Xl)/(Xd - Xl)]
    T''qo d phi2q/dt = phi1q - phi2q - (X'q - Xl) Iq
    d delta/dt = omega_b omega;  d omega/dt = ((Pm - D omega)/(1 + k omega) - Te)/(2H),  Te = psi''d Iq - psi''q Id

with ``k3 = (X' - X'')/(X' - Xl)^2``. The q axis mirrors the d axis (no field winding).
Saturation: ``Se(x) = B (x - A)^2 / x`` (PSS/E quadratic; ANDES's GENROU uses the same
fit, ``ExcQuadSat(1.0, S10, 1.2, S12)``), on the air-gap flux ``|psi''|``, d axis
``Se psi''d``, q axis ``Se psi''q (Xq - Xl)/(Xd - Xl)``.

``k = speed_effects``: 1 (default) is PSS/E's GENROU -- the stator voltage is speed
times flux and the governor's mechanical *power* is divided by the speed. 0 neglects
both, as ANDES does (its ``Flux0`` stator, ``psi'' = V + Z I``, and the governor output
taken as torque). ``Pm/(1 + omega)`` alone is a speed damping of about ``Pm`` pu
(machine base); on the 39-bus case it and the speed voltage each account for about half
of the difference, a better-damped 0.6 Hz swing of the machines against the large
GENCLS at bus 39 -- up to ~6 deg of rotor angle in 8 s
(``tests/grid/test_andes_reference.py``, ``benchmarks/andes_compare.py``).
References: PSS/E Model Library (GENROU); ANDES ``andes/models/synchronous/genrou.py``.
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

NAME = "GENROU"
KIND = "generator"
STATES = ("delta", "omega", "eqp", "psikd", "phi1q", "phi2q")
OMEGA_B = 2.0 * np.pi * 60.0

PARAMS = (
    Param("Td10", None, "s", "d-axis transient open-circuit time constant T'do", "positive"),
    Param("Td20", None, "s", "d-axis subtransient open-circuit time constant T''do", "positive"),
    Param("Tq10", None, "s", "q-axis transient open-circuit time constant T'qo", "positive"),
    Param("Tq20", None, "s", "q-axis subtransient open-circuit time constant T''qo", "positive"),
    Param("H", None, "s", "inertia constant", "positive"),
    Param("D", 0.0, "pu", "speed damping", "nonnegative"),
    Param("Xd", None, "pu", "d-axis synchronous reactance", "positive"),
    Param("Xq", None, "pu", "q-axis synchronous reactance", "positive"),
    Param("Xd1", None, "pu", "d-axis transient reactance X'd", "positive"),
    Param("Xq1", None, "pu", "q-axis transient reactance X'q", "positive"),
    Param("Xd2", None, "pu", "subtransient reactance X''d = X''q", "positive"),
    Param("Xl", None, "pu", "stator leakage reactance", "nonnegative"),
    Param("S10", 0.0, "pu", "saturation at 1.0 pu flux", "nonnegative"),
    Param("S12", 0.0, "pu", "saturation at 1.2 pu flux", "nonnegative"),
    Param("ra", 0.0, "pu", "armature resistance (raw ZSORCE real part)", "nonnegative", "raw"),
    Param("speed_effects", 1.0, "-", "1: E'' = speed x flux and Tm = Pm/speed (PSS/E); 0: neither (ANDES)",
          "fraction", "option"),
)
COEFS = coefficients("Td10", "Td20", "Tq10", "Tq20", "D", "Xd", "Xq", "Xd1", "Xq1", "Xl", "k1d", "k2d", "k3d",
                     "k1q", "k2q", "k3q", "kq", "yr", "yi", "inv2h", "kw", "satA", "satB")


def check(p):
    bad = []
    for i in range(p["Xd"].shape[0]):
        xd, xq, xdp, xqp, xpp, xl = (float(p[k][i, 0]) for k in ("Xd", "Xq", "Xd1", "Xq1", "Xd2", "Xl"))
        if not (xd >= xdp > xpp >= xl and xq >= xqp > xpp):  # X''d = Xl: no division by X''d - Xl
            bad.append((i, f"need Xd >= X'd > X''d >= Xl and Xq >= X'q > X''d, got {xd:g} {xdp:g} {xpp:g} {xl:g} / "
                           f"{xq:g} {xqp:g}"))
    return bad


def admittance(p):
    return 1.0 / (p["ra"] + 1j * p["Xd2"])


def constants(p) -> dict:
    """The derived constants of the equations (names as in :data:`COEFS`), (n, 1) each."""
    xd, xq, xdp, xqp, xpp, xl = p["Xd"], p["Xq"], p["Xd1"], p["Xq1"], p["Xd2"], p["Xl"]
    y = admittance(p)
    sat_a, sat_b = quadratic_saturation(p["S10"], p["S12"])
    return dict(k1d=(xpp - xl) / (xdp - xl), k2d=(xdp - xpp) / (xdp - xl), k3d=(xdp - xpp) / (xdp - xl) ** 2,
                k1q=(xpp - xl) / (xqp - xl), k2q=(xqp - xpp) / (xqp - xl), k3q=(xqp - xpp) / (xqp - xl) ** 2,
                kq=(xq - xl) / (xd - xl), yr=y.real, yi=y.imag, inv2h=0.5 / p["H"], kw=p["speed_effects"],
                satA=sat_a, satB=sat_b)


def init(p, v, s) -> GeneratorInit:
    """Steady state at terminal voltage ``v`` and output ``s`` ((n, 1), machine base):
    ``x`` (6, n, 1), ``efd`` and ``pm`` (n, 1), ``derived`` (:func:`constants`)."""
    d = constants(p)
    ra, xq, xpp, xdp, xqp, xl, xd = p["ra"], p["Xq"], p["Xd2"], p["Xd1"], p["Xq1"], p["Xl"], p["Xd"]
    i = np.conj(s / v)
    epp = v + (ra + 1j * xpp) * i
    se = saturation.py_func(np.abs(epp), d["satA"], d["satB"])
    delta = np.angle(epp * (1.0 + se * d["kq"]) + 1j * (xq - xpp) * i)
    rot = np.exp(-1j * delta)
    ir, er = i * rot, epp * rot
    iq, id_ = ir.real, -ir.imag
    psidpp, psiqpp = er.real, er.imag
    eqp = psidpp + (xdp - xpp) * id_
    psikd = eqp - (xdp - xl) * id_
    phi1 = psiqpp + (xqp - xpp) * iq
    phi2 = phi1 - (xqp - xl) * iq
    efd = eqp + (xd - xdp) * id_ + se * psidpp
    pm = psidpp * iq - psiqpp * id_
    return GeneratorInit(np.stack([delta, np.zeros_like(delta), eqp, psikd, phi1, phi2]), efd, pm, Values(d))


pack = packer(COEFS)


@jit
def _flux(c, x):
    """``(psi''d, psi''q, 1 + k omega)`` of one device."""
    psid = x[2] * c[COEFS.k1d] + x[3] * c[COEFS.k2d]
    psiq = x[4] * c[COEFS.k1q] + x[5] * c[COEFS.k2q]
    return psid, psiq, 1.0 + c[COEFS.kw] * x[1]


@jit
def source(c, x):
    """``(E'', exp(j delta))``: internal voltage (complex, pu machine base, network frame)
    of one device and its rotor position phasor."""
    psid, psiq, speed = _flux(c, x)
    rot = np.cos(x[0]) + 1j * np.sin(x[0])
    return speed * (psid + 1j * psiq) * rot, rot


@jit
def _ladifd(c, eqp, id_, kd, psid, se):
    """Field current LadIfd (pu machine base): the bracket of ``d eqp/dt``, for the d-axis
    current ``id_``, damper term ``kd = eqp - psikd - (X'd - Xl) Id``, flux ``psi''d`` and
    saturation ``se``."""
    return eqp + (c[COEFS.Xd] - c[COEFS.Xd1]) * (id_ + c[COEFS.k3d] * kd) + se * psid


@jit
def _rotor_current(c, x, rot, v):
    """``(psi''d, psi''q, 1 + k omega, I)``: fluxes, speed factor and the terminal current
    ``I`` (complex pu machine base) in the rotor frame (real = q axis, imaginary = -d axis)."""
    psid, psiq, speed = _flux(c, x)
    ir = (speed * (psid + 1j * psiq) - v * np.conj(rot)) * complex(c[COEFS.yr], c[COEFS.yi])
    return psid, psiq, speed, ir


@jit
def field_current(c, x, rot, v):
    """Field current LadIfd (pu machine base) of one device at terminal voltage ``v``
    (complex pu) and rotor phasor ``rot`` (:func:`source`)."""
    psid, psiq, _, ir = _rotor_current(c, x, rot, v)
    id_ = -ir.imag
    se = saturation(np.hypot(psid, psiq), c[COEFS.satA], c[COEFS.satB])
    kd = x[2] - x[3] - (c[COEFS.Xd1] - c[COEFS.Xl]) * id_
    return _ladifd(c, x[2], id_, kd, psid, se)


@jit
def derivatives(c, x, rot, v, efd, pm, dx):
    """Fill ``dx`` (6,) for the rotor phasor ``rot`` (:func:`source`), terminal voltage ``v``
    (complex pu), field voltage ``efd`` and mechanical power ``pm`` (pu); returns the
    electrical torque Te (pu)."""
    xq, xdp, xqp, xl = c[COEFS.Xq], c[COEFS.Xd1], c[COEFS.Xq1], c[COEFS.Xl]
    w, eqp, psikd, phi1, phi2 = x[1], x[2], x[3], x[4], x[5]
    psid, psiq, speed, ir = _rotor_current(c, x, rot, v)
    iq, id_ = ir.real, -ir.imag
    te = psid * iq - psiq * id_
    se = saturation(np.hypot(psid, psiq), c[COEFS.satA], c[COEFS.satB])
    kd = eqp - psikd - (xdp - xl) * id_
    kq = phi1 - phi2 - (xqp - xl) * iq
    dx[0] = w * OMEGA_B
    dx[1] = ((pm - c[COEFS.D] * w) / speed - te) * c[COEFS.inv2h]
    dx[2] = (efd - _ladifd(c, eqp, id_, kd, psid, se)) / c[COEFS.Td10]
    dx[3] = kd / c[COEFS.Td20]
    dx[4] = -(phi1 + (xq - xqp) * (iq + c[COEFS.k3q] * kq) + se * psiq * c[COEFS.kq]) / c[COEFS.Tq10]
    dx[5] = kq / c[COEFS.Tq20]
    return te
