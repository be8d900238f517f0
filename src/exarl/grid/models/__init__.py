"""Dynamic models, one module per model, listed in one registry per family.

The simulator and the tests both read these dicts; adding a model means adding its
module here. Every module declares ``NAME``, ``FAMILY``, ``STATES`` and ``PARAMS``
(see :mod:`exarl.grid.models.base`) and the family's functions:

* generator: ``admittance(p)``, ``init(p, v, s)``, ``source(p, x)``,
  ``derivatives(p, x, v, efd, pm, dx)``;
* exciter: ``init(p, efd0, vt0)``, ``efd(p, x)``, ``derivatives(p, x, vt, dx)``;
* governor: ``init(p, pm0)``, ``pm(p, x, omega)``, ``derivatives(p, x, omega, dx)``;
* load (dynamic): ``init``, ``admittance``, ``derivatives``, ``update_discrete``.
"""

from __future__ import annotations

from types import ModuleType

from exarl.grid.models import acmtblu1, exdc1, gast, gencls, genrou, gensal, ieeeg1, ieeet1, ieesgo, tgov1, wsieg1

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

__all__ = ["GENERATORS", "EXCITERS", "GOVERNORS", "LOADS", "FAMILIES"]
