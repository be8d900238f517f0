"""CMLDSTATIC: the static part of the WECC composite load (CMLDBLU2), voltage and frequency
dependent.

A component of :mod:`~exarl.grid.models.cmldblu2`: its parameters are the composite
record's static-load CONs (PSS/E order), its power the share of the load bus left after the
motors and the electronic load. With ``P0``, ``Q0`` its consumption at the initial voltage
``V0`` and ``f`` the bus frequency measured through a lag ``Tf``::

    P = P0 (P1c (V/V0)^P1e + P2c (V/V0)^P2e + P3c) (1 + Pfrq (f - 1)),  P3c = 1 - P1c - P2c
    Q = Q0 (Q1c (V/V0)^Q1e + Q2c (V/V0)^Q2e + Q3c) (1 + Qfrq (f - 1)),  Q3c = 1 - Q1c - Q2c

drawn as the admittance ``(P - j Q) / V^2``. ``Q0 = P0 tan(acos |PFs|)``, negative for a
leading ``PFs < 0``. Below ``Vlim`` (an option, 0.5 pu) the constant-current and
constant-power terms take their value at ``Vlim`` scaled as an impedance, as simulators do so
that a bolted fault does not draw unbounded current. References: WECC MVWG, "WECC
Composite Load Model Specification" (2015); PSS/E Model Library, CMLDBLU2.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import LoadInit, Param, Values, coefficients, jit, packer, power

NAME = "CMLDSTATIC"
KIND = "load"
COMPONENT_OF = "CMLDBLU2"
STATES = ("fm",)
DISCRETE = ()

PARAMS = (
    Param("PFs", 1.0, "pu", "power factor (negative: leading)"),
    Param("P1e", 2.0, "-", "exponent of the first P term"),
    Param("P1c", 0.0, "pu", "coefficient of the first P term"),
    Param("P2e", 1.0, "-", "exponent of the second P term"),
    Param("P2c", 0.0, "pu", "coefficient of the second P term"),
    Param("Pfrq", 0.0, "pu/pu", "frequency sensitivity of P"),
    Param("Q1e", 2.0, "-", "exponent of the first Q term"),
    Param("Q1c", 0.0, "pu", "coefficient of the first Q term"),
    Param("Q2e", 1.0, "-", "exponent of the second Q term"),
    Param("Q2c", 0.0, "pu", "coefficient of the second Q term"),
    Param("Qfrq", 0.0, "pu/pu", "frequency sensitivity of Q"),
    Param("Tf", 0.02, "s", "frequency measurement lag", "positive", "option"),
    Param("Vlim", 0.5, "pu", "voltage below which every term is an impedance", "positive", "option"),
)

COEFS = coefficients("P1e", "P1c", "P2e", "P2c", "Pfrq", "Q1e", "Q1c", "Q2e", "Q2c", "Qfrq", "Tf", "Vlim",
                     "P0", "Q0", "V0")


def init(p, s0, v0, base_mva, where) -> LoadInit:
    """Consumption ``s0.real`` (n, 1, pu system base) at voltage ``v0`` (complex (n, 1)):
    the measured frequency 1 and the derived ``P0``, ``Q0``, ``V0``."""
    p0 = s0.real
    q0 = p0 * np.tan(np.arccos(np.clip(np.abs(p["PFs"]), 1e-6, 1.0))) * np.where(p["PFs"] < 0, -1.0, 1.0)
    d = dict(P0=p0, Q0=q0, V0=np.abs(v0))
    return LoadInit(np.ones((1,) + p0.shape), np.zeros((p0.shape[0], 0)), Values(d), p0 + 1j * q0)


pack = packer(COEFS)


@jit
def _terms(u, e1, c1, e2, c2):
    """``c1 u^e1 + c2 u^e2 + (1 - c1 - c2)`` (exact, and without ``pow``, for exponents 1 and 2)."""
    return c1 * power(u, e1) + c2 * power(u, e2) + (1.0 - c1 - c2)


@jit
def voltage_terms(c, v, d):
    """``(P(V), Q(V), V^2)`` at frequency 1: module docstring (below ``Vlim``, scaled as ``V^2``)."""
    vv = np.maximum(v, c[COEFS.Vlim])
    u = vv / c[COEFS.V0]
    pv = c[COEFS.P0] * _terms(u, c[COEFS.P1e], c[COEFS.P1c], c[COEFS.P2e], c[COEFS.P2c])
    qv = c[COEFS.Q0] * _terms(u, c[COEFS.Q1e], c[COEFS.Q1c], c[COEFS.Q2e], c[COEFS.Q2c])
    return pv, qv, vv * vv


@jit
def weights(c, d, fonline):
    """``(fonline, fonline)``: the share not shed."""
    return fonline, fonline


@jit
def admittance(c, w, v, x, vt):
    """``w (P - j Q) / V^2`` at the measured frequency ``x[0]`` (pu system base)."""
    pv, qv, v2 = vt
    df = x[0] - 1.0
    return w[0] * complex(pv * (1.0 + c[COEFS.Pfrq] * df) / v2, -qv * (1.0 + c[COEFS.Qfrq] * df) / v2)


@jit
def source(c, x, w):
    """No internal voltage."""
    return 0j


@jit
def frequency(c, x):
    """The measured frequency (pu), state ``fm``."""
    return x[0]


@jit
def derivatives(c, x, d, vc, fbus, dx, vt):
    """Fill ``dx`` (1,): the frequency measurement lag, for the bus frequency ``fbus`` (pu)."""
    dx[0] = (fbus - x[0]) / c[COEFS.Tf]


@jit
def update_discrete(c, x, d, v, dt):
    """No discrete variables."""
    return
