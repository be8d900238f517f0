"""GENROU: round-rotor machine, two damper circuits per axis, quadratic saturation (PSS/E).

States (machine base; ``omega`` = speed deviation): ``delta``, ``omega``, ``eqp`` (E'q),
``psikd``, ``phi1q`` (= -E'd) and ``phi2q`` (= -psi_kq). With ``X''q = X''d`` the stator
is a Norton source ``(E'' - V)/(Ra + j X''d)``; in the rotor frame (real = q axis,
imaginary = -d axis) ``E'' = (1 + k omega)(psi''d + j psi''q) exp(j delta)`` with::

    psi''d = eqp k1d + psikd k2d,   k1d = (X''d - Xl)/(X'd - Xl), k2d = (X'd - X''d)/(X'd - Xl)
    psi''q = phi1q k1q + phi2q k2q, k1q = (X''q - Xl)/(X'q - Xl), k2q = (X'q - X''q)/(X'q - Xl)
    Se = Se(|psi''|)  (B (x - A)^2 / x through S(1.0), S(1.2))
    T'do  d eqp/dt   = Efd - [eqp + (Xd - X'd)(Id + k3d (eqp - psikd - (X'd - Xl) Id)) + Se psi''d]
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

from exarl.grid.models.base import Param, quadratic_saturation, saturation

NAME = "GENROU"
FAMILY = "generator"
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
    Param("ra", 0.0, "pu", "armature resistance (raw ZSORCE real part)", "nonnegative"),
    Param("speed_effects", 1.0, "-", "1: E'' = speed x flux and Tm = Pm/speed (PSS/E); 0: neither (ANDES)", "fraction"),
)


def check(p):
    bad = []
    for i in range(p["Xd"].shape[0]):
        xd, xq, xdp, xqp, xpp, xl = (float(p[k][i, 0]) for k in ("Xd", "Xq", "Xd1", "Xq1", "Xd2", "Xl"))
        if not (xd >= xdp > xpp > xl and xq >= xqp > xpp):
            bad.append((i, f"need Xd >= X'd > X''d > Xl and Xq >= X'q > X''d, got {xd:g} {xdp:g} {xpp:g} {xl:g} / {xq:g} {xqp:g}"))
    return bad


def admittance(p):
    return 1.0 / (p["ra"] + 1j * p["Xd2"])


def prepare(p):
    xd, xq, xdp, xqp, xpp, xl = p["Xd"], p["Xq"], p["Xd1"], p["Xq1"], p["Xd2"], p["Xl"]
    p["_k1d"], p["_k2d"], p["_k3d"] = (xpp - xl) / (xdp - xl), (xdp - xpp) / (xdp - xl), (xdp - xpp) / (xdp - xl) ** 2
    p["_k1q"], p["_k2q"], p["_k3q"] = (xpp - xl) / (xqp - xl), (xqp - xpp) / (xqp - xl), (xqp - xpp) / (xqp - xl) ** 2
    p["_kq"] = (xq - xl) / (xd - xl)
    p["_y"] = admittance(p)
    p["_inv2h"] = 0.5 / p["H"]
    p["_kw"] = p["speed_effects"]
    p["_satA"], p["_satB"] = quadratic_saturation(p["S10"], p["S12"])
    p["_has_sat"] = bool(np.any(p["_satB"] > 0))


def _sat(p, psid, psiq):
    if not p["_has_sat"]:
        return 0.0
    return saturation(np.hypot(psid, psiq), p["_satA"], p["_satB"])


def init(p, v, s):
    """Steady state at terminal voltage ``v`` and output ``s`` ((n, 1), machine base)."""
    prepare(p)
    ra, xq, xpp, xdp, xqp, xl, xd = p["ra"], p["Xq"], p["Xd2"], p["Xd1"], p["Xq1"], p["Xl"], p["Xd"]
    i = np.conj(s / v)
    epp = v + (ra + 1j * xpp) * i
    se = _sat(p, np.abs(epp), 0.0)
    delta = np.angle(epp * (1.0 + se * p["_kq"]) + 1j * (xq - xpp) * i)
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
    return np.stack([delta, np.zeros_like(delta), eqp, psikd, phi1, phi2]), efd, pm


def source(p, x, work=None):
    psid = x[2] * p["_k1d"] + x[3] * p["_k2d"]
    psiq = x[4] * p["_k1q"] + x[5] * p["_k2q"]
    rot = np.exp(1j * x[0])
    if work is not None:
        work["rot"] = rot
    return (1.0 + p["_kw"] * x[1]) * (psid + 1j * psiq) * rot


def derivatives(p, x, v, efd, pm, dx, work=None):
    xd, xq, xdp, xqp, xl = p["Xd"], p["Xq"], p["Xd1"], p["Xq1"], p["Xl"]
    delta, w, eqp, psikd, phi1, phi2 = x
    psid = eqp * p["_k1d"] + psikd * p["_k2d"]
    psiq = phi1 * p["_k1q"] + phi2 * p["_k2q"]
    rot = work["rot"] if work is not None and "rot" in work else np.exp(1j * delta)
    speed = 1.0 + p["_kw"] * w
    ir = (speed * (psid + 1j * psiq) - v * np.conj(rot)) * p["_y"]
    iq, id_ = ir.real, -ir.imag
    te = psid * iq - psiq * id_
    se = _sat(p, psid, psiq)
    kd = eqp - psikd - (xdp - xl) * id_
    kq = phi1 - phi2 - (xqp - xl) * iq
    np.multiply(w, OMEGA_B, out=dx[0])
    dx[1] = ((pm - p["D"] * w) / speed - te) * p["_inv2h"]
    dx[2] = (efd - (eqp + (xd - xdp) * (id_ + p["_k3d"] * kd) + se * psid)) / p["Td10"]
    dx[3] = kd / p["Td20"]
    dx[4] = -(phi1 + (xq - xqp) * (iq + p["_k3q"] * kq) + se * psiq * p["_kq"]) / p["Tq10"]
    dx[5] = kq / p["Tq20"]
    return te
