"""Dynamic models, one module per model, listed in one registry per family.

The simulator and the tests both read these dicts; adding a model means adding its
module here and a branch to its family's dispatch functions below (the branch number is
the model's position in the registry, :func:`kind`). Every module declares ``NAME``,
``FAMILY``, ``STATES``, ``PARAMS`` and ``COEFS`` and has ``init`` and ``pack`` (see
:mod:`exarl.grid.models.base`) and the family's equations, for one device in one scenario:

* generator: ``source(c, x) -> (E'', exp(j delta))``,
  ``derivatives(c, x, rot, v, efd, pm, dx) -> Te``;
* exciter: ``efd(c, x)``, ``derivatives(c, x, vt, dx)``;
* governor: ``pm(c, x, omega)``, ``derivatives(c, x, omega, dx)``;
* load (dynamic): ``voltage_terms(c, v, d)``, ``weights(c, d, fonline)``,
  ``admittance(c, w, v, fm, vt)``, ``derivatives(c, x, d, v, fbus, dx, vt)``,
  ``update_discrete(c, x, d, v, dt)``.

The dispatch functions take the model's ``kind`` and pass the rest on.
"""

from __future__ import annotations

from types import ModuleType

from exarl.grid.models import acmtblu1, exdc1, gast, gencls, genrou, gensal, ieeeg1, ieeet1, ieesgo, tgov1, wsieg1
from exarl.grid.models.base import jit_inline as jit

GENERATORS: dict[str, ModuleType] = {m.NAME: m for m in (gencls, gensal, genrou)}
EXCITERS: dict[str, ModuleType] = {m.NAME: m for m in (exdc1, ieeet1)}
GOVERNORS: dict[str, ModuleType] = {m.NAME: m for m in (wsieg1, ieeeg1, tgov1, gast, ieesgo)}
LOADS: dict[str, ModuleType] = {m.NAME: m for m in (acmtblu1,)}

FAMILIES: dict[str, dict[str, ModuleType]] = {
    "generator": GENERATORS,
    "exciter": EXCITERS,
    "governor": GOVERNORS,
    "load": LOADS,
}

__all__ = ["GENERATORS", "EXCITERS", "GOVERNORS", "LOADS", "FAMILIES", "kind", "generator_source",
           "generator_derivatives", "exciter_efd", "exciter_derivatives", "governor_pm", "governor_derivatives",
           "load_voltage_terms", "load_weights", "load_admittance", "load_derivatives", "load_update_discrete"]


def kind(family: str, name: str) -> int:
    """The dispatch number of model ``name`` in ``family`` (its position in the registry)."""
    return list(FAMILIES[family]).index(name)


@jit
def generator_source(k, c, x):
    if k == 0:
        return gencls.source(c, x)
    if k == 1:
        return gensal.source(c, x)
    return genrou.source(c, x)


@jit
def generator_derivatives(k, c, x, rot, v, efd, pm, dx):
    if k == 0:
        return gencls.derivatives(c, x, rot, v, efd, pm, dx)
    if k == 1:
        return gensal.derivatives(c, x, rot, v, efd, pm, dx)
    return genrou.derivatives(c, x, rot, v, efd, pm, dx)


@jit
def exciter_efd(k, c, x):
    return exdc1.efd(c, x)            # IEEET1 (k = 1) is EXDC1 without the lead-lag


@jit
def exciter_derivatives(k, c, x, vt, dx):
    exdc1.derivatives(c, x, vt, dx)


@jit
def governor_pm(k, c, x, omega):
    if k <= 1:                        # WSIEG1, IEEEG1
        return wsieg1.pm(c, x, omega)
    if k == 2:
        return tgov1.pm(c, x, omega)
    if k == 3:
        return gast.pm(c, x, omega)
    return ieesgo.pm(c, x, omega)


@jit
def governor_derivatives(k, c, x, omega, dx):
    if k <= 1:
        wsieg1.derivatives(c, x, omega, dx)
    elif k == 2:
        tgov1.derivatives(c, x, omega, dx)
    elif k == 3:
        gast.derivatives(c, x, omega, dx)
    else:
        ieesgo.derivatives(c, x, omega, dx)


# loads: ACMTBLU1 is the only dynamic load model (k = 0)

@jit
def load_voltage_terms(k, c, v, d):
    return acmtblu1.voltage_terms(c, v, d)


@jit
def load_weights(k, c, d, fonline):
    return acmtblu1.weights(c, d, fonline)


@jit
def load_admittance(k, c, w, v, fm, vt):
    return acmtblu1.admittance(c, w, v, fm, vt)


@jit
def load_derivatives(k, c, x, d, v, fbus, dx, vt):
    acmtblu1.derivatives(c, x, d, v, fbus, dx, vt)


@jit
def load_update_discrete(k, c, x, d, v, dt):
    acmtblu1.update_discrete(c, x, d, v, dt)
