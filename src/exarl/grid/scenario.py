"""Scenarios of the FIDVR environment: which bus faults, when, for how long.

>>> s = Scenario(fault_bus=4, fault_duration=0.08)
>>> s.fault_end
1.08
>>> [x.fault_bus for x in sample_scenarios(np.random.default_rng(0), 3, buses=(4, 15, 21))]  # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

__all__ = ["Scenario", "sample_scenarios", "TRAINING_BUSES", "TRAINING_DURATIONS"]

TRAINING_BUSES = (4, 15, 21)
TRAINING_DURATIONS = (0.0, 0.05, 0.08)


@dataclass(frozen=True)
class Scenario:
    """One episode's disturbance: a bolted three-phase fault at a bus, self-cleared."""

    fault_bus: int | None = None
    """Bus number of the fault; ``None`` (or a zero duration) means no fault."""
    fault_start: float = 1.0
    """Fault inception time (s)."""
    fault_duration: float = 0.0
    """Fault duration (s); 0 = no fault."""
    seed: int | None = None
    """Free for the caller (e.g. the env's episode seed); the simulator ignores it."""

    @property
    def fault_end(self) -> float:
        return round(self.fault_start + self.fault_duration, 12)

    @property
    def has_fault(self) -> bool:
        return self.fault_bus is not None and self.fault_duration > 0


def sample_scenarios(rng: np.random.Generator, n: int, buses: Sequence[int] = TRAINING_BUSES,
                     durations: Sequence[float] = TRAINING_DURATIONS, fault_start: float = 1.0) -> list[Scenario]:
    """``n`` scenarios with bus and duration drawn uniformly from ``buses`` x ``durations``."""
    b = rng.choice(np.asarray(buses), size=n)
    d = rng.choice(np.asarray(durations, float), size=n)
    return [Scenario(int(bi), fault_start, float(di)) for bi, di in zip(b, d)]
