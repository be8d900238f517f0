"""ESDC2A: IEEE type DC2A DC commutator exciter (PSS/E ESDC2A).

The DC1A structure of :mod:`exarl.grid.models.exdc1` -- sensed voltage (TR), lead-lag TC/TB,
regulator KA/(1 + s TA) with non-windup limits, exciter ``TE d efd/dt = VR - (KE + Se(efd)) efd``
with the quadratic saturation through (E1, SE1), (E2, SE2), rate feedback KF s/(1 + s TF1),
the stabiliser's output added at the summing point -- with the regulator limits proportional
to the terminal voltage, ``|Vt| VRMAX`` and ``|Vt| VRMIN`` (the regulator is fed from the
generator terminals). The record has EXDC1's fields in the same order. VRMAX = 0 is read as
no upper limit: every ESDC2A record of the WECC 179 case (``wecc_full.dyr``) has VRMAX = 0,
with which the regulator could not hold its initial output (KE Efd + Se Efd > 0); ANDES 2.0
reads it so too (999). ANDES's ESDC2A compares Vref with the bus voltage itself, not the
TR-sensed one (its transducer lag feeds nothing); we keep the transducer (TR = 0.02 s there).
Reference: IEEE Std 421.5-2005 (DC2A); PSS/E Model Library (ESDC2A).
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models import exdc1
from exarl.grid.models.base import UNLIMITED, Values

NAME = "ESDC2A"
KIND = "exciter"
STATES = exdc1.STATES
PARAMS = exdc1.PARAMS
COEFS = exdc1.COEFS


def as_exdc1(p) -> Values:
    """The ESDC2A parameters ``p`` as EXDC1's with the |Vt|-proportional limits (``vtlim = 1``)
    and VRMAX = 0 read as no upper limit."""
    return Values({**p, "vtlim": np.ones_like(p["KA"]), "VRMAX": np.where(p["VRMAX"] == 0, UNLIMITED, p["VRMAX"])})


init, pack = exdc1.mapped(as_exdc1)
efd = exdc1.efd
derivatives = exdc1.derivatives
