"""IEEE 39-bus FIDVR emergency load shedding (EXARL-PARS paper §3.2, HADREC settings).

A three-phase bus fault at ``fault_start`` self-clears after 0, 0.05 or 0.08 s; single-phase
A/C motors at buses 504, 507 and 518 stall and hold the voltage down (fault-induced delayed
voltage recovery). Every 0.1 s the agent sheds a fraction of the *initial* load at 504, 507,
518. K episodes are simulated together by :class:`exarl.grid.simulator.Simulator`, so this
class is an exarl batched pool (``batched = True``); :class:`LoadSheddingGymEnv` is the same
environment as a plain one-episode Gymnasium env.

Observation (7·history,): |V| (pu) at 504, 507, 508, 518 and the remaining load fraction at
504, 507, 518, sampled every 0.02 s, the last ``history`` samples, oldest first.
Action (3,): Box(-0.2, 0): minus the fraction of the initial load to shed now at each bus.

Reward per control step (Eq. 1; T_pf = fault clearing time; V_i the observed voltages at the
end of the step)::

    -M and the episode ends            if t > T_pf + hard_limit_s and any V_i < 0.95
    c1 sum_i dV_i - c2 sum_j dP_j - c3 n_invalid - c_pre n_prefault    otherwise

with dV_i = min(V_i - v(t), 0), v = 0.7 / 0.8 / 0.9 / 0.95 for t - T_pf in [0, 0.33) /
[0.33, 0.5) / [0.5, 1.5) / >= 1.5 (and 0.95 before the fault; no penalty while faulted);
dP_j the load shed now at bus j (pu, 100 MVA); an action shedding at a bus whose load is
already gone is invalid; each shed before the fault costs c_pre. Only sheds above 1 % count
(HADREC). M = 1000, c1 = 260, c2 = 150, c3 = 3, c_pre = 100.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import gymnasium as gym
import numpy as np

from exarl.grid.case import load_case
from exarl.grid.powerflow import solve_power_flow
from exarl.grid.recovery import envelope
from exarl.grid.scenario import Scenario
from exarl.grid.simulator import Simulator

OBSERVED = (504, 507, 508, 518)
CONTROLLED = (504, 507, 518)
MIN_SHED = 0.01
"""Sheds below this fraction are ignored, as in HADREC."""


@lru_cache(maxsize=8)
def _case_and_flow(case: str):
    c = load_case(case)
    return c, solve_power_flow(c)


class LoadSheddingEnv:
    """K load-shedding episodes stepped together (an exarl pool; see :mod:`exarl.envs.pool`)."""

    batched = True

    def __init__(self, num_envs: int = 1, case: str = "ieee39_gridpack",
                 fault_buses: Sequence[int] = (4, 15, 21), fault_durations: Sequence[float] = (0.0, 0.05, 0.08),
                 fault_start: float = 1.0, t_end: float = 8.0, hard_limit_s: float = 4.0, history: int = 1,
                 control_interval: float = 0.1, sample_interval: float = 0.02, dt: float = 0.005,
                 c1: float = 260.0, c2: float = 150.0, c3: float = 3.0, prefault_penalty: float = 100.0,
                 unstable_penalty: float = 1000.0, max_episode_steps: int | None = None):
        if history < 1:
            raise ValueError(f"history = {history} must be >= 1")
        if not fault_buses or not fault_durations:
            raise ValueError("fault_buses and fault_durations must not be empty")
        grid, flow = _case_and_flow(case)
        for bus in fault_buses:
            grid.bus_index(int(bus))  # raises a CaseError naming an unknown bus
        self.num_envs = int(num_envs)
        self.sim = Simulator(grid, batch=self.num_envs, dt=dt, observe=OBSERVED, controlled=CONTROLLED, pf=flow)
        self.fault_buses, self.fault_durations = tuple(int(b) for b in fault_buses), tuple(map(float, fault_durations))
        self.fault_start, self.t_end, self.hard_limit_s = fault_start, t_end, hard_limit_s
        self.control_interval, self.sample_interval, self.history = control_interval, sample_interval, history
        self.c1, self.c2, self.c3, self.prefault_penalty = c1, c2, c3, prefault_penalty
        self.unstable_penalty = unstable_penalty
        self.max_steps = int(round(t_end / control_interval))
        if max_episode_steps:
            self.max_steps = min(self.max_steps, int(max_episode_steps))
        self.samples_per_step = int(round(control_interval / sample_interval))
        load_p = grid.load_power(np.abs(flow.v)).real[[grid.bus_index(b) for b in CONTROLLED]]
        self.initial_load_pu = load_p * grid.base_mva / 100.0
        """Initial load at the controlled buses (3,), pu on 100 MVA."""
        self.observation_space = gym.spaces.Box(0.0, 5.0, (7 * history,), dtype=np.float64)
        self.action_space = gym.spaces.Box(-0.2, 0.0, (3,), dtype=np.float64)
        self.scenarios: list[Scenario] = []
        self._window = np.zeros((self.num_envs, history, 7))

    def scenario(self, seed: int) -> Scenario:
        """The fault of the episode started from ``seed``."""
        rng = np.random.default_rng(seed)
        bus = self.fault_buses[int(rng.integers(len(self.fault_buses)))]
        duration = self.fault_durations[int(rng.integers(len(self.fault_durations)))]
        return Scenario(bus, self.fault_start, duration, seed=seed)

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        """One scenario per seed; the copies past len(seeds) repeat the last one (one array step runs all)."""
        seeds = list(seeds) + [seeds[-1]] * (self.num_envs - len(seeds))
        return self.reset_to([self.scenario(int(s)) for s in seeds])

    def reset_to(self, scenarios: Sequence[Scenario]) -> np.ndarray:
        """Start one episode per scenario (evaluation on chosen faults)."""
        self.scenarios = list(scenarios)
        obs = self.sim.reset(self.scenarios)
        self.clear_time = np.array([s.fault_end for s in self.scenarios])
        self.steps = 0
        self._window[:] = self._sample(obs)[:, None, :]
        return self._window.reshape(self.num_envs, -1).copy()

    def step(self, actions: np.ndarray, active: np.ndarray):
        sim = self.sim
        t0 = sim.t
        want = np.clip(-np.asarray(actions, dtype=float), 0.0, 0.2)
        want = np.where(want > MIN_SHED, want, 0.0) * np.asarray(active, bool)[:, None]
        remaining = sim.observation()["load_fraction"]
        invalid = (want > 0) & (remaining <= MIN_SHED)
        shed = sim.shed(want)
        reward = -self.c2 * (shed * self.initial_load_pu).sum(axis=1) - self.c3 * invalid.sum(axis=1)
        if t0 < self.fault_start:
            reward -= self.prefault_penalty * (want > 0).sum(axis=1)
        for _ in range(self.samples_per_step):
            obs = sim.advance(self.sample_interval)
            self._window = np.concatenate([self._window[:, 1:], self._sample(obs)[:, None, :]], axis=1)
        t, v = sim.t, obs["v"]
        faulted = (t >= self.fault_start) & (t < self.clear_time)
        dv = np.minimum(v - envelope(np.where(t >= self.fault_start, t - self.clear_time, -1.0))[:, None], 0.0)
        reward += self.c1 * np.where(faulted, 0.0, dv.sum(axis=1))
        unstable = (t > self.clear_time + self.hard_limit_s) & (v < 0.95).any(axis=1)
        reward = np.where(unstable, -self.unstable_penalty, reward)
        reward = np.where(obs["diverged"], np.nan, reward)
        self.steps += 1
        done = unstable | obs["diverged"] | (self.steps >= self.max_steps)
        return self._window.reshape(self.num_envs, -1).copy(), reward, done

    @staticmethod
    def _sample(obs: dict) -> np.ndarray:
        return np.concatenate([obs["v"], obs["load_fraction"]], axis=1)

    def close(self) -> None:
        pass


class LoadSheddingGymEnv(gym.Env):
    """The same environment as a plain Gymnasium env (one episode at a time)."""

    metadata = {"render_modes": []}

    def __init__(self, **kwargs):
        self.batch = LoadSheddingEnv(num_envs=1, **kwargs)
        self.observation_space = self.batch.observation_space
        self.action_space = self.batch.action_space
        self._active = np.ones(1, bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31 - 1)) if seed is None else int(seed)
        obs = self.batch.reset([episode_seed])
        return obs[0], {"scenario": self.batch.scenarios[0]}

    def step(self, action):
        obs, reward, done = self.batch.step(np.asarray(action, dtype=float)[None], self._active)
        truncated = bool(done[0]) and self.batch.steps >= self.batch.max_steps
        return obs[0], float(reward[0]), bool(done[0]) and not truncated, truncated, {}
