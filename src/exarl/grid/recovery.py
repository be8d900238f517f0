"""Transient voltage recovery criteria after a fault (the envelope of the EXARL-PARS paper).

After clearing at T_pf the voltage must be back to at least 0.8, 0.9 and 0.95 pu within 0.33,
0.5 and 1.5 s (WECC/NERC-style FIDVR criterion, paper Fig. 3b); before the fault and from
1.5 s on the floor is 0.95 pu.

>>> envelope(np.array([-0.1, 0.0, 0.4, 1.0, 2.0]))
array([0.95, 0.7 , 0.8 , 0.9 , 0.95])
"""

from __future__ import annotations

import numpy as np

LEVELS = (0.8, 0.9, 0.95)
"""Recovery levels (pu) of the criterion ..."""
DEADLINES = (0.33, 0.5, 1.5)
"""... and the time after clearing (s) by which each must be reached for good."""


def envelope(t_since_clear: np.ndarray) -> np.ndarray:
    """Minimum voltage (pu) the criterion allows at ``t`` s after clearing (t < 0: pre-fault)."""
    t = np.asarray(t_since_clear, dtype=float)
    return np.select([t < 0, t < 0.33, t < 0.5, t < 1.5], [0.95, 0.7, 0.8, 0.9], 0.95)


def time_to_recover(t: np.ndarray, v: np.ndarray, t_clear: float, level: float) -> float:
    """Seconds after clearing from which ``v`` (n_t,) stays >= ``level`` to the end (inf if never)."""
    after = t > t_clear
    below = np.flatnonzero(after & (v < level))
    if not len(below):
        return 0.0
    if below[-1] == len(t) - 1:
        return np.inf
    return float(t[below[-1] + 1] - t_clear)


def recovery_figures(t: np.ndarray, v: np.ndarray, t_clear: float) -> dict:
    """Key figures of one bus-voltage trace (n_t,) after clearing at ``t_clear``."""
    after = t > t_clear
    figures = {"v_min": float(v[after].min()), "t_v_min": float(t[after][np.argmin(v[after])]),
               "v_end": float(v[-1])}
    for level, deadline in zip(LEVELS, DEADLINES):
        took = time_to_recover(t, v, t_clear, level)
        figures[f"t_{level:g}"] = took
        figures[f"meets_{level:g}"] = took <= deadline
    figures["meets_envelope"] = all(figures[f"meets_{level:g}"] for level in LEVELS)
    return figures
