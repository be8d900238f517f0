"""ESDC1A: IEEE type DC1A DC commutator exciter, 2005 form (PSS/E ESDC1A).

The equations of :mod:`exarl.grid.models.exdc1` (sensed voltage TR, lead-lag TC/TB, regulator
KA/(1 + s TA) with non-windup limits VRMIN..VRMAX, exciter ``TE d efd/dt = VR - (KE + Se(efd))
efd`` with the quadratic saturation through (E1, SE1), (E2, SE2), rate feedback KF s/(1 + s TF1),
the stabiliser's output at the summing point) on EXDC1's record fields, in the same order. As
for :mod:`~exarl.grid.models.esdc2a` (DC2A: the same with |Vt|-proportional limits), VRMAX = 0
is read as no upper limit, as ANDES 2.0 reads it. Reference: IEEE Std 421.5-2005 (DC1A); PSS/E
Model Library (ESDC1A); ANDES ``andes/models/exciter/esdc1a.py``.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models import exdc1
from exarl.grid.models.base import UNLIMITED, Values

NAME = "ESDC1A"
KIND = "exciter"
STATES = exdc1.STATES
PARAMS = exdc1.PARAMS
COEFS = exdc1.COEFS


def as_exdc1(p) -> Values:
    """The ESDC1A parameters ``p`` as EXDC1's, VRMAX = 0 read as no upper limit."""
    return Values({**p, "VRMAX": np.where(p["VRMAX"] == 0, UNLIMITED, p["VRMAX"])})


init, pack = exdc1.mapped(as_exdc1)
efd = exdc1.efd
derivatives = exdc1.derivatives
