"""Python API: ``train(config) -> Run`` and ``load_policy(path)(obs) -> action``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exarl import seeding
from exarl.callbacks import Callback
from exarl.config import Config, from_dict, load_config
from exarl.envs import EnvConfig, make_pool
from exarl.errors import EnvError, cut
from exarl.normalizer import ObsNormalizer
from exarl.policies import ActionHead
from exarl.policy_file import build_policy, read_policy_file
from exarl.rollout import run_episodes
from exarl.session import build
from exarl.trainer import Run


def train(config: Config | dict | str | Path, out: str | Path | None = None,
          callbacks: Sequence[Callback] = ()) -> Run:
    """Train a policy; ``config`` is a Config, a nested dict of sections or a TOML path.

    ``callbacks`` run after every iteration (:mod:`exarl.callbacks`): each gets the
    iteration's metrics row and, by name, ``state``, ``run_dir`` or ``trainer``; one returning
    ``False`` ends the run there, checkpoint, policy and metrics written (``Run.stopped``).

    >>> def stop_at(row):                                          # doctest: +SKIP
    ...     return row.get("eval_return", -1e9) < -200             # False: stop
    >>> run = train("configs/pendulum_tuned.toml", callbacks=[stop_at])  # doctest: +SKIP
    """
    if isinstance(config, (str, Path)):
        config = load_config(config)
    elif isinstance(config, dict):
        config = from_dict(config).validate()
    return build(config, out, callbacks=callbacks).train()


class LoadedPolicy:
    """A trained policy: call it on one observation (obs_dim,) or a batch (n, obs_dim).

    Recurrent policies keep their state between calls; ``reset()`` starts a new episode.
    """

    def __init__(self, path: str | Path):
        theta, self.normalizer, self.meta = read_policy_file(path)
        self.policy, self.head = build_policy(self.meta, theta, cut(path))
        self.theta = theta
        self._net = None

    def check_env(self, pool, env_id: str, path: str | Path) -> None:
        """EnvError unless ``pool``'s observations and actions are the ones this policy was trained on."""
        obs, act = pool.observation_space, pool.action_space
        trained = ActionHead.from_spec(self.meta["action"])
        here = ActionHead(act, trained.squash)
        same_actions = here.discrete == trained.discrete and here.out_dim == trained.out_dim
        if obs.shape != (self.policy.obs_dim,) or not same_actions:
            def kind(head):
                return f"Discrete({head.out_dim})" if head.discrete else f"Box({head.out_dim})"
            raise EnvError(f"{cut(path)} was trained on {cut(self.meta['env']['id'])} (observations of size "
                           f"{self.policy.obs_dim}, actions {kind(trained)}); {cut(env_id)} has observations of "
                           f"shape {obs.shape} and actions {kind(here)}")

    def reset(self) -> None:
        self._net = None

    def __call__(self, obs: Any) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        batch = obs.reshape(-1, self.policy.obs_dim)
        if self._net is None or self._net.k != len(batch):
            self._net = self.policy.bind(np.repeat(self.theta[None], len(batch), axis=0))
        action = self.head(self._net(self.normalizer(batch)))
        return action[0] if obs.ndim == 1 else action


def load_policy(path: str | Path) -> LoadedPolicy:
    """Load RUN_DIR/policy.npz (or a policy file) as a callable obs -> action."""
    return LoadedPolicy(path)



def evaluate_policy(path: str | Path, episodes: int = 10, seed: int = 0, batch: int = 16,
                    env: EnvConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Returns and lengths (episodes,) of a saved policy on its env (or ``env``), no reward shift.

    Episode e starts from ``seeding.test_seed(seed, e)``; ``batch`` episodes run together.
    """
    policy = LoadedPolicy(path)
    env = env or EnvConfig(**policy.meta["env"])
    pool = make_pool(env, min(batch, episodes))
    returns, lengths = [], []
    try:
        policy.check_env(pool, env.id, path)
        for start in range(0, episodes, pool.num_envs):
            ids = range(start, min(start + pool.num_envs, episodes))
            net = policy.policy.bind(np.repeat(policy.theta[None], pool.num_envs, axis=0))
            out = run_episodes(pool, net, policy.head, policy.normalizer, [seeding.test_seed(seed, e) for e in ids])
            returns.extend(out.returns[:len(ids)])
            lengths.extend(out.steps[:len(ids)])
    finally:
        pool.close()
    return np.array(returns), np.array(lengths)


class _UniformOutputs:
    """Stands in for a bound network: outputs that a ``clip`` action head turns into uniformly
    random actions (uniform in a Box's bounds; logits whose argmax is uniform over a Discrete)."""

    def __init__(self, head: ActionHead, rng: np.random.Generator):
        self.head, self.rng = head, rng

    def reset(self) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.head.discrete:
            return self.rng.standard_normal((len(obs), self.head.out_dim))
        return self.rng.uniform(self.head.low, self.head.high, (len(obs), self.head.out_dim))


def random_policy_returns(env: EnvConfig, seeds: Sequence[int], rng_seed: int = 0) -> np.ndarray:
    """Returns (len(seeds),) of uniformly random actions on ``env``'s episodes from ``seeds``, run
    together: the reference a trained policy's evaluation is read against."""
    pool = make_pool(env, len(seeds))
    try:
        head = ActionHead(pool.action_space, "clip")
        net = _UniformOutputs(head, np.random.default_rng(rng_seed))
        identity = ObsNormalizer.identity(pool.observation_space.shape[0])
        return run_episodes(pool, net, head, identity, list(seeds)).returns
    finally:
        pool.close()
