"""Gymnasium environments of the MUBot (the thesis's "task environment"), single and vectorised,
over the tasks of :mod:`mubot.envs.tasks` (where actions, observations and rewards are defined).

``mubot/Swim-v0``     joint voltages as actions (:class:`~mubot.envs.tasks.SwimTask`);
``mubot/CPGSwim-v0``  the CPG's inputs modulated each control step (:class:`~mubot.envs.tasks.CPGSwimTask`);
``mubot/CPGTune-v0``  one CPG parameter vector per one-step episode (:class:`~mubot.envs.tasks.TuneTask`);
``mubot/Reach-v0``    swim to a random target; joint voltages or one CPG steering command
                      (``action="cpg-steer"``) as the action (:class:`~mubot.envs.tasks.ReachTask`).

Keyword arguments of ``gymnasium.make`` are the task's: ``robot`` (preset or TOML), ``duration``
(s), ``control_rate`` (Hz), reward weights, ``reset_noise_scale``, ``render_mode="rgb_array"``;
for CPGTune ``config`` (a training preset or TOML), ``robot``, ``duration``.
The vector versions (``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``)
step all N rollouts as one batch of the compiled simulator and reset finished ones on the next
step (Gymnasium's next-step autoreset).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers import TimeLimit

from ..errors import ConfigError
from .tasks import CPGSwimTask, ReachTask, SwimTask, TuneTask, checked_action

__all__ = ["SwimEnv", "SwimVectorEnv", "CPGSwimEnv", "CPGSwimVectorEnv", "CPGTuneEnv", "CPGTuneVectorEnv",
           "ReachEnv", "ReachVectorEnv", "make_swim", "make_cpg_swim", "make_reach"]


def _check_reset(needed: bool) -> None:
    if needed:
        raise ResetNeeded("call reset() before step(): the environment is new or its episode has ended")


def _vector_seeds(seed: int | list | None, n: int) -> list:
    """One seed per sub-environment: None, an int (seed, seed + 1, …) or a list of n."""
    if seed is None or isinstance(seed, (int, np.integer)):
        return [None if seed is None else int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ConfigError(f"seed: expected {n} seeds, one per sub-environment, got {len(seeds)}")
    return seeds


def _make(cls):
    """An entry point for ``gymnasium.make``: the environment under a TimeLimit of its own episode
    length (``spec.max_episode_steps``), which follows ``duration`` and ``control_rate``."""
    def make(**kwargs: Any) -> gym.Env:
        env = cls(**kwargs)
        return TimeLimit(env, env.max_episode_steps) if env.max_episode_steps is not None else env
    make.__name__ = make.__qualname__ = f"make_{cls.__name__}"
    return make


class SwimEnv(gym.Env):
    """``mubot/Swim-v0`` (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    _task_cls = SwimTask

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.task = self._task_cls(1, **kwargs)
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=int(round(1.0 / self.task.period)))
        self.max_episode_steps = self.task.max_steps
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.task.action_dim(),), dtype=np.float32)
        self.observation_space = spaces.Box(*self.task.obs_bounds(), dtype=np.float64)
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.task.reset_rows(np.arange(1), self.np_random)
        self._needs_reset = False
        return self.task.observe()[0], {"x_position": float(self.task.state.q[0, 0]), "y_position": float(self.task.state.q[0, 1])}

    def step(self, action):
        _check_reset(self._needs_reset)
        obs, r, term, trunc, info = self.task.step(checked_action(action, 1, self.task.action_dim()))
        self._needs_reset = bool(term[0] or trunc[0])
        return obs[0], float(r[0]), bool(term[0]), bool(trunc[0]), {k: (v[0].item() if hasattr(v[0], "item") else v[0]) for k, v in info.items()}

    def render(self):
        if self.render_mode == "rgb_array":
            return self.task.render_rows(0)
        return None


class CPGSwimEnv(SwimEnv):
    """``mubot/CPGSwim-v0`` (see the module docstring)."""

    _task_cls = CPGSwimTask


class SwimVectorEnv(VectorEnv):
    """N ``mubot/Swim-v0`` rollouts stepped as one batch of the compiled simulator."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}
    _task_cls = SwimTask

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs: expected a positive integer, got {num_envs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.task = self._task_cls(num_envs, **kwargs)
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.task.action_dim(),), dtype=np.float32)
        self.single_observation_space = spaces.Box(*self.task.obs_bounds(), dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._rngs: list[np.random.Generator] = []
        self._done = np.zeros(num_envs, dtype=bool)
        self._needs_reset = True

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        seeds = _vector_seeds(seed, self.num_envs)
        super().reset(seed=seeds[0])
        self._rngs = [np.random.Generator(np.random.PCG64(s)) if s is not None else np.random.default_rng() for s in seeds]
        for i in range(self.num_envs):
            self.task.reset_rows(np.array([i]), self._rngs[i])
        self._done[:] = False
        self._needs_reset = False
        return self.task.observe(), {}

    def step(self, actions):
        _check_reset(self._needs_reset)
        a = checked_action(actions, self.num_envs, self.task.action_dim())
        redo = np.nonzero(self._done)[0]
        obs, r, term, trunc, info = self.task.step(a)
        # next-step autoreset: the envs that finished last step are reset now instead of stepped
        for i in redo:
            self.task.reset_rows(np.array([i]), self._rngs[i])
        if redo.size:
            obs = self.task.observe()
            r[redo] = 0.0
            term[redo] = False
            trunc[redo] = False
        self._done = term | trunc
        return obs, r, term, trunc, info

    def render(self):
        if self.render_mode == "rgb_array":
            return tuple(self.task.render_rows(i) for i in range(self.num_envs))
        return None


class CPGSwimVectorEnv(SwimVectorEnv):
    _task_cls = CPGSwimTask


class ReachEnv(SwimEnv):
    """``mubot/Reach-v0``: swim to a random target (:class:`~mubot.envs.tasks.ReachTask`)."""

    _task_cls = ReachTask

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)
        t = self.task.target[0]
        return obs, {**info, "target_x": float(t[0]), "target_y": float(t[1])}


class ReachVectorEnv(SwimVectorEnv):
    _task_cls = ReachTask


class CPGTuneEnv(gym.Env):
    """``mubot/CPGTune-v0``: one rollout per episode (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None:
            raise ConfigError("render_mode: CPGTune-v0 has no rendering")
        self.task = TuneTask(1, **kwargs)
        self.render_mode = None
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.task.space.dim,), dtype=np.float32)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
        self.max_episode_steps = 1
        self._needs_reset = True

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._needs_reset = False
        return np.zeros(1), {}

    def step(self, action):
        _check_reset(self._needs_reset)
        a = checked_action(action, 1, self.task.space.dim)  # a refused action does not end the episode
        self._needs_reset = True
        r, x, m = self.task.evaluate(a)
        info = {"parameters": dict(zip(self.task.space.names, x[0].tolist())),
                "mean_forward_speed_m_s": float(m["mean_forward_speed_m_s"][0]),
                "mean_power_per_actuator_w": float(m["mean_power_per_actuator_w"][0]), "diverged": bool(m["diverged"][0])}
        return np.zeros(1), float(r[0]), True, False, info


class CPGTuneVectorEnv(VectorEnv):
    """N ``mubot/CPGTune-v0`` episodes as one batch of rollouts."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs: expected a positive integer, got {num_envs!r}")
        if render_mode is not None:
            raise ConfigError("render_mode: CPGTune-v0 has no rendering")
        self.task = TuneTask(num_envs, **kwargs)
        self.num_envs = num_envs
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.task.space.dim,), dtype=np.float32)
        self.single_observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._done = np.zeros(num_envs, dtype=bool)
        self._needs_reset = True

    def reset(self, *, seed=None, options=None):
        super().reset(seed=_vector_seeds(seed, self.num_envs)[0])
        self._done[:] = False
        self._needs_reset = False
        return np.zeros((self.num_envs, 1)), {}

    def step(self, actions):
        _check_reset(self._needs_reset)
        obs = np.zeros((self.num_envs, 1))
        if self._done.all():  # next-step autoreset of one-step episodes
            self._done[:] = False
            return obs, np.zeros(self.num_envs), np.zeros(self.num_envs, bool), np.zeros(self.num_envs, bool), {}
        r, x, m = self.task.evaluate(actions)
        self._done[:] = True
        info = {"mean_forward_speed_m_s": m["mean_forward_speed_m_s"], "diverged": m["diverged"]}
        return obs, r, np.ones(self.num_envs, bool), np.zeros(self.num_envs, bool), info


make_swim = _make(SwimEnv)
make_cpg_swim = _make(CPGSwimEnv)
make_reach = _make(ReachEnv)
