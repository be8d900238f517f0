"""``exarl render RUN``: episodes of a trained policy as an animated GIF or a PNG strip of frames.

The policy drives one copy of its env built with ``render_mode="rgb_array"``; every frame the env
draws is kept (halved in rate whenever more than :data:`MAX_FRAMES` pile up, and shrunk to at most
:data:`MAX_WIDTH` pixels wide, so a long episode costs bounded memory). ``.gif``: the episode as an
animation at the env's own frame rate; ``.png``: :data:`STRIP_FRAMES` frames evenly spread over it,
side by side (the paper's Fig. 2 trajectory of the lunar lander). Envs that draw no frames (the
IEEE 39-bus env, a batched simulator) are refused with one line.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from exarl import seeding
from exarl.api import LoadedPolicy
from exarl.envs import EXARL_ENVS, EnvConfig, resolve
from exarl.errors import EnvError, cut

FORMATS = (".gif", ".png")
MAX_FRAMES = 300
"""Frames kept of all episodes together; beyond it every other frame is dropped (the rate halves)."""
MAX_WIDTH = 480
"""Frames wider than this are scaled down (aspect kept)."""
STRIP_FRAMES = 8
"""Frames in a PNG strip."""


@dataclass
class Film:
    """Frames of rendered episodes, thinned as they come (see :data:`MAX_FRAMES`)."""

    fps: float
    frames: list = field(default_factory=list)
    stride: int = 1
    """One frame in ``stride`` of those drawn is kept."""
    seen: int = 0
    returns: list[float] = field(default_factory=list)
    steps: list[int] = field(default_factory=list)

    def add(self, frame: np.ndarray) -> None:
        from PIL import Image

        if self.seen % self.stride == 0:
            image = Image.fromarray(np.ascontiguousarray(frame[..., :3], dtype=np.uint8))
            if image.width > MAX_WIDTH:
                image = image.resize((MAX_WIDTH, max(1, round(image.height * MAX_WIDTH / image.width))))
            self.frames.append(image)
            if len(self.frames) > MAX_FRAMES:
                self.frames, self.stride = self.frames[::2], 2 * self.stride
        self.seen += 1

    def save(self, out: Path) -> None:
        if out.suffix.lower() == ".gif":
            duration = max(20, round(1000 * self.stride / self.fps))  # ms per kept frame (GIF: 10 ms steps)
            self.frames[0].save(out, format="GIF", save_all=True, append_images=self.frames[1:], duration=duration,
                                loop=0, optimize=False)
            return
        from PIL import Image

        picks = np.unique(np.linspace(0, len(self.frames) - 1, min(STRIP_FRAMES, len(self.frames))).round().astype(int))
        chosen = [self.frames[i] for i in picks]
        gap = 4
        width = sum(f.width for f in chosen) + gap * (len(chosen) - 1)
        strip = Image.new("RGB", (width, max(f.height for f in chosen)), "white")
        x = 0
        for frame in chosen:
            strip.paste(frame, (x, 0))
            x += frame.width + gap
        strip.save(out, format="PNG")


def make_render_env(config: EnvConfig) -> gym.Env:
    """One copy of the configured env drawing ``rgb_array`` frames; EnvError naming the env if it
    cannot (a batched exarl env, no ``render_mode`` argument, no ``rgb_array`` mode)."""
    what = cut(config.id)
    ctor = resolve(config.id)
    if getattr(ctor, "batched", False):
        raise EnvError(f"{what} draws no frames (a batched simulation, no 'rgb_array' render mode): exarl render "
                       "needs an env that renders itself, e.g. LunarLanderContinuous-v3")
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # frames are drawn off-screen: no display wanted (pygame)
    kwargs = dict(config.kwargs, render_mode="rgb_array")
    gym_id = config.id in gym.registry and config.id not in EXARL_ENVS
    if gym_id and config.max_episode_steps:
        kwargs["max_episode_steps"] = config.max_episode_steps
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gym.make warns of a render mode the env lacks: refused below instead
        try:
            env = ctor(**kwargs)
        except TypeError as err:
            why = "its constructor takes no render_mode" if "render_mode" in str(err) else "bad env arguments"
            raise EnvError(f"{what} cannot render frames: {why} ({cut(' '.join(str(err).split()), 120)})") from None
        except (gym.error.Error, ValueError, ImportError) as err:
            raise EnvError(f"{what}: cannot build it to render frames: {cut(' '.join(str(err).split()), 160)}") \
                from None
    modes = list(getattr(env, "metadata", {}).get("render_modes", []))
    if "rgb_array" not in modes:
        env.close()
        raise EnvError(f"{what} has no 'rgb_array' render mode (its modes: {', '.join(map(str, modes)) or 'none'}): "
                       "exarl render needs an env that renders itself")
    if config.max_episode_steps and not gym_id:
        env = gym.wrappers.TimeLimit(env, config.max_episode_steps)
    return env


def _frame(env: gym.Env, env_id: str) -> np.ndarray:
    try:
        frame = env.render()
    except (gym.error.Error, ImportError) as err:  # e.g. DependencyNotInstalled: pygame
        raise EnvError(f"{cut(env_id)}: cannot render frames: {cut(' '.join(str(err).split()), 160)}") from None
    if not (isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] in (3, 4)):
        raise EnvError(f"{cut(env_id)}: render() returned {type(frame).__name__}"
                       f"{getattr(frame, 'shape', '')}, not an RGB frame (height, width, 3)")
    return frame


def render_policy(policy: LoadedPolicy, path: str | Path, out: Path, episodes: int = 1, seed: int = 0) -> Film:
    """Render ``episodes`` episodes of ``policy`` (loaded from ``path``, a run directory or policy
    file) into ``out`` (``.gif`` or ``.png``); episode e starts from ``seeding.test_seed(seed, e)``
    (as in ``exarl evaluate``)."""
    config = EnvConfig(**policy.meta["env"])
    env = make_render_env(config)
    try:
        policy.check_env(env, config.id, path)
        film = Film(float(env.metadata.get("render_fps") or 30))
        for e in range(episodes):
            obs, _ = env.reset(seed=seeding.test_seed(seed, e))
            policy.reset()
            film.add(_frame(env, config.id))
            total, steps, done = 0.0, 0, False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(policy(obs))
                total, steps, done = total + float(reward), steps + 1, terminated or truncated
                film.add(_frame(env, config.id))
            film.returns.append(total)
            film.steps.append(steps)
    finally:
        env.close()
    film.save(out)
    return film
