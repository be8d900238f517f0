"""The policy file (``policy.npz``): what it holds, how it is written, read, checked and turned
back into a policy.

A policy file holds ``theta``, the observation normaliser (``obs_mean``, ``obs_inv_std``) and a JSON
``meta`` table: the env (id, kwargs, max_episode_steps), the policy spec, ``obs_dim``, the action
head, the iteration and env steps it was saved at, the exarl version. This module is the one
owner of that format: the trainer writes it (:func:`policy_meta`, :func:`write_policy_file`),
:class:`exarl.api.LoadedPolicy` reads it (:func:`read_policy_file`, :func:`build_policy`).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from exarl.errors import RunDirError, cut
from exarl.files import UNREADABLE, atomic_write, unreadable_reason
from exarl.normalizer import ObsNormalizer

__all__ = ["policy_meta", "write_policy_file", "read_policy_file", "build_policy"]


def policy_meta(env, policy, head) -> dict:
    """The ``meta`` table of a policy file for ``policy`` and its action ``head`` trained on ``env``
    (an :class:`~exarl.envs.EnvConfig`); the trainer adds the ``iteration`` and ``env_steps`` it is
    saved at."""
    from exarl._version import __version__

    return {
        "exarl_version": __version__,
        "env": {"id": env.id, "kwargs": env.kwargs, "max_episode_steps": env.max_episode_steps},
        "policy": policy.spec(),
        "obs_dim": policy.obs_dim,
        "action": head.spec(),
    }


def write_policy_file(path: str | Path, theta: np.ndarray, normalizer: ObsNormalizer, meta: dict) -> None:
    """Write a policy file at ``path`` atomically (a crash leaves the previous one)."""
    buf = io.BytesIO()
    np.savez(buf, theta=theta, obs_mean=normalizer.mean, obs_inv_std=normalizer.inv_std,
             meta=np.array(json.dumps(meta)))
    atomic_write(Path(path), buf.getvalue())


def read_policy_file(path: str | Path) -> tuple[np.ndarray, ObsNormalizer, dict]:
    """theta, normalizer and metadata of a policy.npz (or of RUN_DIR/policy.npz), checked: the
    arrays are finite vectors and the metadata holds what rebuilding the policy takes."""
    path = Path(path)
    if path.is_dir():
        path = path / "policy.npz"
    name = cut(path)
    if path.is_dir():
        raise RunDirError(f"{name}: is a directory, not a policy file")
    if not path.is_file():
        raise RunDirError(f"policy file not found: {name}")
    try:
        with np.load(path) as z:
            theta = np.asarray(z["theta"], dtype=np.float64).copy()
            mean = np.asarray(z["obs_mean"], dtype=np.float64).copy()
            inv_std = np.asarray(z["obs_inv_std"], dtype=np.float64).copy()
            meta_text = str(z["meta"])
    except UNREADABLE as err:
        raise RunDirError(f"{name}: not a readable exarl policy file ({unreadable_reason(err)})") from None
    try:
        meta = json.loads(meta_text)
    except ValueError:
        raise RunDirError(f"{name}: corrupt metadata (not JSON)") from None
    problem = _meta_problem(meta)
    if problem:
        raise RunDirError(f"{name}: corrupt metadata: {problem}")
    obs_dim = meta["obs_dim"]
    if theta.ndim != 1:
        raise RunDirError(f"{name}: theta has shape {theta.shape}, not a vector")
    if mean.shape != (obs_dim,) or inv_std.shape != (obs_dim,):
        raise RunDirError(f"{name}: obs_mean / obs_inv_std of shape {mean.shape} / {inv_std.shape}, "
                          f"the metadata says observations of size {obs_dim}")
    if not (np.isfinite(theta).all() and np.isfinite(mean).all() and np.isfinite(inv_std).all()):
        raise RunDirError(f"{name}: non-finite theta or normalizer (NaN or inf): not a usable policy")
    return theta, ObsNormalizer(mean, inv_std), meta


def _meta_problem(meta) -> str | None:
    """What is missing or of the wrong type in a policy file's metadata, or None."""
    if not isinstance(meta, dict):
        return f"a {type(meta).__name__}, not a table"
    env, policy, action = meta.get("env"), meta.get("policy"), meta.get("action")
    if not isinstance(env, dict) or not isinstance(env.get("id"), str):
        return "no env (a table with the env id)"
    if not isinstance(env.get("kwargs", {}), dict):
        return f"env kwargs = {cut(repr(env.get('kwargs')), 40)}, not a table"
    if set(env) - {"id", "kwargs", "max_episode_steps"}:
        return f"unknown env keys {sorted(set(env) - {'id', 'kwargs', 'max_episode_steps'})}"
    steps = env.get("max_episode_steps", 0)
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        return f"env max_episode_steps = {cut(repr(steps), 40)}, not an integer >= 0"
    if not isinstance(policy, dict) or not isinstance(policy.get("kind"), str):
        return "no policy (a table with its kind)"
    obs_dim = meta.get("obs_dim")
    if not isinstance(obs_dim, int) or isinstance(obs_dim, bool) or not 1 <= obs_dim < 2**31:
        return f"obs_dim = {cut(repr(obs_dim), 40)}, not a positive integer"
    if not isinstance(action, dict) or not isinstance(action.get("discrete"), bool):
        return "no action (a table saying whether actions are discrete)"
    return None


def build_policy(meta: dict, theta: np.ndarray, name: str):
    """``(policy, head)`` that ``meta`` describes, checked against ``theta``; RunDirError naming the
    file ``name`` and what is wrong."""
    from exarl.policies import ActionHead, make_policy

    spec = dict(meta["policy"])
    kind = spec.pop("kind")
    try:
        head = ActionHead.from_spec(meta["action"])
    except (KeyError, TypeError, ValueError) as err:
        raise RunDirError(f"{name}: corrupt metadata: action {cut(repr(meta['action']), 60)} ({err!r})") from None
    try:
        policy = make_policy(kind, meta["obs_dim"], head.out_dim, **spec)
    except (KeyError, TypeError, ValueError) as err:
        raise RunDirError(f"{name}: corrupt metadata: policy {cut(repr(meta['policy']), 60)} "
                          f"({cut(str(err), 80)})") from None
    if len(theta) != policy.n_params:
        raise RunDirError(f"{name}: theta has {len(theta)} parameters, its {kind} policy needs "
                          f"{policy.n_params}: a damaged or foreign policy file")
    return policy, head
