"""What a utility would run without RL, as controllers on the same code path as a policy.

A controller maps the environment's observations to actions, ``act(t, obs) -> actions``
(K, 3) for K episodes started by ``reset(scenarios, load_mw)`` (``load_mw`` (K, 3): each
episode's initial load at the controlled buses, as a relay's settings in MW need it);
``env_overrides`` are the env arguments it needs whatever the policy was trained with (the
relay reads every sample, the rules read absolute voltages);
:func:`exarl.shedding.evaluation.run` drives any of them, a trained policy included
(:class:`PolicyController`).

- :class:`NoAction` sheds nothing.
- :class:`UVLSRelay` is a conventional undervoltage load-shedding relay at each controlled
  bus: definite-time stages that each shed a block of the bus's load once its own voltage has
  stayed below the stage's pickup for the stage's delay (:data:`NORDIC_UVLS`, a published
  scheme, and :data:`FAST_STAGES`, exarl's own).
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
from exarl.shedding.studies import IEEE39

OBSERVED, CONTROLLED = IEEE39.observed, IEEE39.shed_buses
"""The 39-bus study's observed and shed buses: these baselines are that study's."""
MAX_SHED = -min(IEEE39.action_low)
"""Largest fraction of the initial load one action sheds at a bus."""

VOLTAGE_OF_CONTROLLED = [OBSERVED.index(b) for b in CONTROLLED]
"""Column of each controlled bus's own |V| in an observation sample."""
SAMPLE = 7
"""Values per observation sample: |V| at the 4 observed buses, load left at the 3 controlled."""


class NoAction:
    """Sheds nothing."""

    name = "no action"
    env_overrides: dict = {}

    def reset(self, scenarios: Sequence[Scenario], load_mw: np.ndarray) -> None:
        pass

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), len(CONTROLLED)))


@dataclass(frozen=True)
class Stage:
    """A definite-time stage: shed ``block`` (a fraction of the bus's initial load; MW with
    ``in_mw``) once V has stayed below ``pickup`` pu for ``delay`` s. A stage trips once, or with
    ``repeat`` again after every further ``delay`` s below the pickup."""

    pickup: float
    delay: float
    block: float
    in_mw: bool = False
    repeat: bool = False


NORDIC_UVLS = (Stage(0.90, 3.0, 50.0, in_mw=True, repeat=True),)
"""The undervoltage load shedding of the IEEE PES Nordic test system (IEEE PES Task Force on Test
Systems for Voltage Stability Analysis and Security Assessment, "Test Systems for Voltage Stability
Analysis and Security Assessment", Technical Report PES-TR19, 2015; its RAMSES data set
``uvls.dat``, github.com/SPS-L/stepss-IEEE-Nordic-Test-system, one controller per load bus,
``DCTL UVLS ... V_THRES 0.90  C 0.  MIN_DELAY 3  MAX_DELAY 3  FRAC_LOAD 0.6  K 4000  MIN_AMOUNT 50
MAX_AMOUNT 50``): once the bus voltage is below 0.90 pu (no deficit area needed, C = 0), 50 MW is
shed after 3 s, and again every 3 s while it stays below, up to 60 % of the bus's load
(:data:`NORDIC_MAX_SHED`). A relay against slow voltage collapse, set (as such relays are) well
below normal voltage and with delays of seconds so that faults and motor re-acceleration do not
trip it: an envelope that wants 0.95 pu within 1.5 s of clearing is outside what it is for, which
is why :data:`FAST_STAGES` exists too."""

NORDIC_MAX_SHED = 0.6
"""Largest fraction of a bus's load the Nordic UVLS sheds (its FRAC_LOAD)."""

FAST_STAGES = (Stage(0.90, 0.3, 0.2), Stage(0.88, 0.5, 0.2), Stage(0.85, 0.7, 0.2))
"""A fast UVLS for FIDVR, the kind planners add where stalled A/C motors hold the voltage down:
pickups just under 0.9 pu, delays of a few tenths of a second (longer than any fault clearing
here, so a stage never trips on the fault itself), blocks of 20 %. exarl's own choice, tuned
on nothing; a utility would study and set its own."""


class UVLSRelay:
    """A definite-time multi-stage UVLS relay at every controlled bus, on the bus's own voltage.

    The relay sees every observation sample (it asks for ``history`` = samples per control
    step), so its timers run at the sample rate; a stage's timer resets when the voltage goes
    back above the pickup (and, for a repeating stage, when it trips). Blocks tripped within one
    control step are shed together (any part over the 20 % per-step bound is shed at the next
    step), never more than ``max_shed`` of the bus's load in all.
    """

    def __init__(self, stages: Sequence[Stage] = NORDIC_UVLS, sample_interval: float = 0.02,
                 samples_per_step: int = 5, max_shed: float = 1.0, name: str = "UVLS relay"):
        self.stages = tuple(stages)
        self.dt, self.history, self.max_shed, self.name = sample_interval, samples_per_step, max_shed, name
        self.env_overrides = {"history": samples_per_step, "observe_deviation": False}
        self.pickup = np.array([s.pickup for s in self.stages])
        self.delay = np.array([s.delay for s in self.stages])
        self.repeat = np.array([s.repeat for s in self.stages])

    def reset(self, scenarios: Sequence[Scenario], load_mw: np.ndarray) -> None:
        shape = (len(scenarios), len(CONTROLLED), len(self.stages))
        self.timer, self.tripped = np.zeros(shape), np.zeros(shape, bool)
        block = np.array([s.block for s in self.stages])
        in_mw = np.array([s.in_mw for s in self.stages])
        self.block = np.where(in_mw, block / np.asarray(load_mw)[:, :, None], block)  # (K, 3, stages) fractions
        self.owed, self.given = np.zeros(shape[:2]), np.zeros(shape[:2])

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        samples = obs.reshape(len(obs), self.history, SAMPLE)
        for v in samples[:, :, VOLTAGE_OF_CONTROLLED].transpose(1, 0, 2):   # (K, 3) per sample, in time order
            low = v[:, :, None] < self.pickup
            self.timer = np.where(low, self.timer + self.dt, 0.0)
            trip = low & (self.timer >= self.delay - 1e-9) & ~self.tripped
            self.tripped |= trip & ~self.repeat
            self.timer = np.where(trip & self.repeat, 0.0, self.timer)
            self.owed += (trip * self.block).sum(axis=2)
        self.owed = np.minimum(self.owed, self.max_shed - self.given)
        now = np.minimum(self.owed, MAX_SHED)
        self.owed -= now
        self.given += now
        return -now


class ShedWhileLow:
    """Shed ``fraction`` per control step at each controlled bus whose voltage is below
    ``level`` pu, from the first step after clearing (told the clearing time)."""

    env_overrides = {"history": 1, "observe_deviation": False}

    def __init__(self, level: float = 0.95, fraction: float = 0.2, name: str = "shed while V < 0.95"):
        self.level, self.fraction, self.name = level, fraction, name

    def reset(self, scenarios: Sequence[Scenario], load_mw: np.ndarray) -> None:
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

    def reset(self, scenarios: Sequence[Scenario], load_mw: np.ndarray) -> None:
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

    def reset(self, scenarios: Sequence[Scenario], load_mw: np.ndarray) -> None:
        self.policy.reset()

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        return np.atleast_2d(self.policy(obs))
