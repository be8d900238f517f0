"""What a utility would run without RL, as controllers on the same code path as a policy.

A controller maps the environment's observations to actions, ``act(t, obs) -> actions``
(K, 3) for K episodes started by ``reset(scenarios)``; ``env_overrides`` are the env arguments
it needs whatever the policy was trained with (the relay reads every sample, the rules read
absolute voltages); :func:`exarl.shedding.evaluation.run` drives any of them, a trained policy
included (:class:`PolicyController`).

- :class:`NoAction` sheds nothing.
- :class:`UVLSRelay` is a conventional multi-stage undervoltage load-shedding relay at each
  controlled bus: definite-time stages that each shed a block of the bus's load once its own
  voltage has stayed below the stage's pickup for the stage's delay (:data:`WSCC_STAGES`).
- :class:`ShedWhileLow` is the simple rule "shed 20 % per step at a controlled bus while its
  voltage is below 0.95 pu after clearing" (it is told the clearing time).
- :class:`OpenLoopSchedule` plays a fixed shedding schedule per episode; :func:`best_open_loop`
  searches one per case (the best any controller that knows the fault in advance could do in
  that family of schedules).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exarl.grid.scenario import Scenario
from exarl.shedding.env import CONTROLLED, MAX_SHED, OBSERVED

VOLTAGE_OF_CONTROLLED = [OBSERVED.index(b) for b in CONTROLLED]
"""Column of each controlled bus's own |V| in an observation sample."""
SAMPLE = 7
"""Values per observation sample: |V| at the 4 observed buses, load left at the 3 controlled."""


class NoAction:
    """Sheds nothing."""

    name = "no action"
    env_overrides: dict = {}

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        self.k = len(scenarios)

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), len(CONTROLLED)))


@dataclass(frozen=True)
class Stage:
    """One definite-time stage: shed ``block`` of the initial load when V < ``pickup`` pu for ``delay`` s."""

    pickup: float
    delay: float
    block: float


WSCC_STAGES = (Stage(0.90, 3.5, 0.05), Stage(0.88, 5.0, 0.05), Stage(0.86, 8.0, 0.05))
"""Conventional settings in the style of WSCC's *Undervoltage Load Shedding Guidelines* (1999,
§3.3 "Relay settings"): pickups around 0.86–0.92 pu (above motor stall, below normal operating
voltage), definite time delays of seconds (3–10 s) so that fault clearing and motor
re-acceleration never trip a stage, blocks of about 5 % of the load. These figures are the
ranges as the author of this module remembers them; the guideline's text (stored copy: table of
contents only) could not be checked here, so treat them as typical, not quoted. Such relays
protect against slow voltage collapse; a FIDVR envelope that wants 0.95 pu within 1.5 s of
clearing is outside what they are set for, which is why :data:`FAST_STAGES` exists too."""

FAST_STAGES = (Stage(0.90, 0.3, 0.2), Stage(0.88, 0.5, 0.2), Stage(0.85, 0.7, 0.2))
"""A fast UVLS for FIDVR, the kind planners add where stalled A/C motors hold the voltage down:
pickups just under 0.9 pu, delays of a few tenths of a second (longer than any fault clearing
here, so a stage never trips on the fault itself), blocks of 20 %. exarl's own choice, tuned
on nothing; a utility would study and set its own."""


class UVLSRelay:
    """A definite-time multi-stage UVLS relay at every controlled bus, on the bus's own voltage.

    The relay sees every observation sample (it asks for ``history`` = samples per control
    step), so its timers run at the sample rate; a stage's timer resets when the voltage goes
    back above the pickup, and a stage trips once. Blocks tripped within one control step are
    shed together (any part over the 20 % per-step bound is shed at the next step).
    """

    def __init__(self, stages: Sequence[Stage] = WSCC_STAGES, sample_interval: float = 0.02,
                 samples_per_step: int = 5, name: str = "UVLS relay"):
        self.stages = tuple(stages)
        self.dt, self.history, self.name = sample_interval, samples_per_step, name
        self.env_overrides = {"history": samples_per_step, "observe_deviation": False}
        self.pickup = np.array([s.pickup for s in self.stages])
        self.delay = np.array([s.delay for s in self.stages])
        self.block = np.array([s.block for s in self.stages])

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        shape = (len(scenarios), len(CONTROLLED), len(self.stages))
        self.timer, self.tripped = np.zeros(shape), np.zeros(shape, bool)
        self.owed = np.zeros(shape[:2])

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        samples = obs.reshape(len(obs), self.history, SAMPLE)
        for v in samples[:, :, VOLTAGE_OF_CONTROLLED].transpose(1, 0, 2):   # (K, 3) per sample, in time order
            low = v[:, :, None] < self.pickup
            self.timer = np.where(low, self.timer + self.dt, 0.0)
            trip = low & (self.timer >= self.delay - 1e-9) & ~self.tripped
            self.tripped |= trip
            self.owed += (trip * self.block).sum(axis=2)
        now = np.minimum(self.owed, MAX_SHED)
        self.owed -= now
        return -now


class ShedWhileLow:
    """Shed ``fraction`` per control step at each controlled bus whose voltage is below
    ``level`` pu, from the first step after clearing (told the clearing time)."""

    env_overrides = {"history": 1, "observe_deviation": False}

    def __init__(self, level: float = 0.95, fraction: float = 0.2, name: str = "shed while V < 0.95"):
        self.level, self.fraction, self.name = level, fraction, name

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        self.clear = np.array([s.fault_end if s.has_fault else np.inf for s in scenarios])

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        v = obs[:, -SAMPLE:][:, VOLTAGE_OF_CONTROLLED]
        left = obs[:, -SAMPLE + len(OBSERVED):]
        shed = (t >= self.clear - 1e-9)[:, None] & (v < self.level) & (left > 0.01)
        return -self.fraction * shed


class OpenLoopSchedule:
    """Each episode plays its own schedule: ``shed[i]`` (n_steps, 3) fractions at control steps 0.."""

    env_overrides: dict = {}

    def __init__(self, shed: np.ndarray, control_interval: float = 0.1, name: str = "open-loop schedule"):
        self.shed, self.control_interval, self.name = np.asarray(shed, float), control_interval, name

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        if len(scenarios) != len(self.shed):
            raise ValueError(f"{len(self.shed)} schedules for {len(scenarios)} episodes")

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        step = int(round(t / self.control_interval))
        if step >= self.shed.shape[1]:
            return np.zeros((len(obs), len(CONTROLLED)))
        return -self.shed[:, step]


def schedule(total: Sequence[float], start_step: int, n_steps: int) -> np.ndarray:
    """(n_steps, 3): shed ``total[j]`` at bus j as fast as the 20 % per-step bound allows from ``start_step``."""
    out = np.zeros((n_steps, len(CONTROLLED)))
    for j, amount in enumerate(total):
        left, step = float(amount), start_step
        while left > 1e-12 and step < n_steps:
            out[step, j] = min(left, MAX_SHED)
            left -= out[step, j]
            step += 1
    return out


def open_loop_family(fault_step: int, n_steps: int, grid: Sequence[float] = np.arange(0.0, 1.01, 0.2),
                     starts: Sequence[int] = (0, 1)) -> list[np.ndarray]:
    """Schedules that shed a total from ``grid`` at each bus, starting ``starts`` steps after the fault's step."""
    return [schedule(total, fault_step + s, n_steps) for s in starts for total in itertools.product(grid, repeat=3)]


def refine(total: Sequence[float], step: float = 0.1) -> list[tuple[float, ...]]:
    """Totals within one ``step`` of ``total`` at each bus (clipped to [0, 1])."""
    axes = [sorted({min(max(t + d, 0.0), 1.0) for d in (-step, 0.0, step)}) for t in total]
    return list(itertools.product(*axes))


class PolicyController:
    """A trained policy (:class:`exarl.api.LoadedPolicy`) as a controller."""

    env_overrides: dict = {}

    def __init__(self, policy, name: str = "policy"):
        self.policy, self.name = policy, name

    def reset(self, scenarios: Sequence[Scenario]) -> None:
        self.policy.reset()

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        return np.atleast_2d(self.policy(obs))
