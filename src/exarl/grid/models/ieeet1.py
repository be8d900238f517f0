"""IEEET1: IEEE 1968 type 1 excitation system (PSS/E IEEET1).

The DC1A structure of :mod:`exarl.grid.models.exdc1` without the TB/TC lead-lag:
sensed voltage (TR), regulator KA/(1 + s TA) with non-windup limits VRMAX/VRMIN,
exciter ``TE d efd/dt = VR - (KE + Se(efd)) efd`` and rate feedback KF s/(1 + s TF);
``Se`` the PSS/E quadratic through (E1, SE1), (E2, SE2). The equations live in
``exdc1``; this module declares the IEEET1 record and maps its fields onto them.
Reference: IEEE Committee Report (1968); PSS/E Model Library (IEEET1).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from exarl.grid.models import exdc1
from exarl.grid.models.base import Values

NAME = "IEEET1"
KIND = "exciter"
STATES = exdc1.STATES

PARAMS = tuple(dataclasses.replace(q, name="TF") if q.name == "TF1" else q for q in exdc1.PARAMS
               if q.name not in ("TB", "TC"))
"""EXDC1's record without the lead-lag (TB, TC), its TF1 named TF."""


COEFS = exdc1.COEFS


def as_exdc1(p) -> Values:
    """The IEEET1 parameters ``p`` as EXDC1's: TF is EXDC1's TF1, no lead-lag (TB = TC = 0)."""
    zero = np.zeros_like(p["TA"])
    return Values({**p, "TF1": p["TF"], "TB": zero, "TC": zero})


init, pack = exdc1.mapped(as_exdc1)
efd = exdc1.efd
derivatives = exdc1.derivatives
