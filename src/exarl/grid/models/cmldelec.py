"""CMLDELEC: the power-electronic part of the WECC composite load (CMLDBLU2).

A component of :mod:`~exarl.grid.models.cmldblu2` (its CONs ``PFel, Vd1, Vd2`` and the
composite's ``Frcel``): constant power ``P0``, ``Q0 = P0 tan(acos PFel)`` while the voltage
stays above ``Vd1``; between ``Vd1`` and ``Vd2`` a linearly growing share drops out, below
``Vd2`` all of it. Of what dropped out at the lowest voltage seen, the fraction ``Frcel``
comes back as the voltage recovers (the rest stays off)::

    k(V) = clip((V - Vd2) / (Vd1 - Vd2), 0, 1),   kmin = min over the past of k(V)
    on = min(k(V), kmin + Frcel (1 - kmin)),      Y = on (P0 - j Q0) / V^2

References: WECC MVWG, "WECC Composite Load Model Specification" (2015); PSS/E Model
Library, CMLDBLU2.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import LoadInit, Param, Values, clip, coefficients, jit, packer

NAME = "CMLDELEC"
KIND = "load"
COMPONENT_OF = "CMLDBLU2"
STATES = ()
DISCRETE = ("kmin",)

PARAMS = (
    Param("PFel", 1.0, "pu", "power factor", "positive"),
    Param("Vd1", 0.7, "pu", "voltage below which the load begins to drop out", "positive"),
    Param("Vd2", 0.5, "pu", "voltage below which all of it has dropped out", "nonnegative"),
    Param("Frcel", 1.0, "pu", "fraction of what dropped out that recovers", "fraction"),
)

DISC = coefficients(*DISCRETE)
COEFS = coefficients("Vd1", "Vd2", "Frcel", "P0", "Q0")


def check(p):
    """Devices with ``Vd2 >= Vd1``."""
    return [(i, f"need Vd2 < Vd1, got {p['Vd2'][i, 0]:g} >= {p['Vd1'][i, 0]:g}")
            for i in np.flatnonzero(p["Vd2"][:, 0] >= p["Vd1"][:, 0])]


def init(p, s0, v0, base_mva, where) -> LoadInit:
    """Consumption ``s0.real`` (n, 1, pu system base) at voltage ``v0`` (complex (n, 1)),
    which must be at least ``Vd1`` (all of it connected)."""
    low = np.flatnonzero(np.abs(v0[:, 0]) < p["Vd1"][:, 0])
    if len(low):
        raise CaseError(f"{where[low[0]]}: initial voltage {abs(v0[low[0], 0]):.3f} below Vd1 "
                        f"{p['Vd1'][low[0], 0]:g}: the electronic load would start partly off", record=NAME)
    p0 = s0.real
    q0 = p0 * np.tan(np.arccos(np.clip(p["PFel"], 1e-6, 1.0)))
    disc = np.ones((p0.shape[0], 1))
    return LoadInit(np.zeros((0,) + p0.shape), disc, Values(dict(P0=p0, Q0=q0)), p0 + 1j * q0)


pack = packer(COEFS)


@jit
def _k(c, v):
    """The connected share at voltage ``v``: 1 above Vd1, 0 below Vd2, linear between."""
    return clip((v - c[COEFS.Vd2]) / (c[COEFS.Vd1] - c[COEFS.Vd2]), 0.0, 1.0)


@jit
def voltage_terms(c, v, d):
    """``(on P0, on Q0, V^2)`` at voltage ``v`` and the lowest share ``d[kmin]`` seen."""
    kmin = d[DISC.kmin]
    on = np.minimum(_k(c, v), kmin + c[COEFS.Frcel] * (1.0 - kmin))
    vs = np.maximum(v, 1e-6)
    return on * c[COEFS.P0], on * c[COEFS.Q0], vs * vs


@jit
def weights(c, d, fonline):
    """``(fonline, fonline)``: the share not shed."""
    return fonline, fonline


@jit
def admittance(c, w, v, x, vt):
    """``w on (P0 - j Q0) / V^2`` (pu system base)."""
    return w[0] * complex(vt[0] / vt[2], -vt[1] / vt[2])


@jit
def source(c, x, w):
    """No internal voltage."""
    return 0j


@jit
def frequency(c, x):
    """Not frequency dependent: 1."""
    return 1.0


@jit
def derivatives(c, x, d, vc, fbus, dx, vt):
    """No continuous states."""
    return


@jit
def update_discrete(c, x, d, v, dt):
    """The lowest connected share seen, at the voltage ``v`` (pu) of the step's end."""
    d[DISC.kmin] = np.minimum(d[DISC.kmin], _k(c, v))
