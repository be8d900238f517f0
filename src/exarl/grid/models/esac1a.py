"""ESAC1A: IEEE type AC1A alternator-rectifier exciter, 2005 form (PSS/E ESAC1A).

:mod:`~exarl.grid.models.exac1`'s equations (rate feedback from VFE, lead-lag, regulator
KA/(1 + s TA), exciter integrator TE with KE, saturation and KD LadIfd, rectifier FEX) with the
2005 limits: the regulator lag is non-windup within VAMIN..VAMAX, its output is clamped to
VRMIN..VRMAX, and the exciter voltage VE is held at 0 from below. The under/over-excitation
limiter inputs (VUEL/VOEL gates) are not modelled. The fields are in PSS/E order (TR, TB, TC,
KA, TA, VAMAX, VAMIN, TE, KF, TF, KC, KD, KE, E1, SE(E1), E2, SE(E2), VRMAX, VRMIN): the
ACTIVSg2000 records (e.g. KA 325.988, TA 0.1, VAMAX 15.2, ..., VRMAX 9, VRMIN -9) read so; ANDES
2.0's ``psse-dyr.yaml`` lists VAMAX, VAMIN before KA and VRMAX, VRMIN before TE, which would read
KA = 15.2 from them. Reference: IEEE Std 421.5-2005 (AC1A); PSS/E Model Library (ESAC1A).
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models import exac1
from exarl.grid.models.base import ControlInit, ExciterInput
from exarl.grid.models.excitation import OUTPUT_LIMITS, SATURATION, shared
from exarl.grid.models.lag import crossed_limits

NAME = "ESAC1A"
KIND = "exciter"
STATES = exac1.STATES
FIELD_CURRENT = True

PARAMS = (*shared("TR", "TB", "TC", "KA", "TA", "VAMAX", "VAMIN", "TE", "KF", "TF", "KC", "KD", "KE"), *SATURATION,
          *OUTPUT_LIMITS)
COEFS = exac1.COEFS


def check(p):
    """:func:`exarl.grid.models.exac1.check` and crossed VAMIN/VAMAX."""
    return exac1.check(p) + crossed_limits(p, ("VAMAX", "VAMIN"))


def init(p, efd0, u0: ExciterInput, where=None) -> ControlInit:
    """:func:`exarl.grid.models.exac1.initial` with the 2005 limits (VE >= 0)."""
    return exac1.initial(p, efd0, u0, where, NAME, ("VAMAX", "VAMIN", "VRMAX", "VRMIN", np.zeros_like(efd0)))


pack = exac1.pack
efd = exac1.efd
derivatives = exac1.derivatives
