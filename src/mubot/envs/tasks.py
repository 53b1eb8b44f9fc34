"""Tasks over the simulator (dm_control's physics / task / environment split): how an action
becomes a controller, what is observed, how a step is rewarded. Batched: a task holds N
rollouts, which the single environments use with N = 1 and the vector ones with N = num_envs.

The simulator state is a :class:`mubot.sim.State`, stepped by :func:`mubot.sim.advance` once per
control period; rewards are :class:`mubot.rewards.Reward` terms evaluated on the step's metrics.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.heading import steerable_controller, steered_rows
from ..cpg import load_cpg
from ..errors import ConfigError
from ..physics.fluid import Fluid
from ..physics.dynamics import segment_poses
from ..physics.model import model_for
from ..report.render import render_body
from ..rewards import Reward, RewardTerm
from ..robot import load_robot
from ..sim import DEFAULT_DT, ControllerBatch, State, advance, schedule
from ..sim.config import whole_multiple
from ..sim.recording import window_metrics
from ..sim.controllers import matsuoka
from ..sim.kernel import MAX_RATE
from ..train.config import apply_overrides, load_train_config, resolve
from ..train.loop import evaluate

__all__ = ["SwimTask", "CPGSwimTask", "TuneTask", "ReachTask", "ReachPD", "REACH_ACTIONS"]


def _positive(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
        raise ConfigError(f"{name}: must be a positive number, got {v!r}")
    return float(v)


def _finite(name: str, v: Any, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or (nonneg and v < 0):
        raise ConfigError(f"{name}: expected a finite number{' >= 0' if nonneg else ''}, got {v!r}")
    return float(v)



def checked_action(action, num: int, dim: int) -> np.ndarray:
    """``action`` as a (num, dim) float array, or a one-line :class:`ConfigError` (a scalar, a
    string, None, the wrong number of values, NaN)."""
    try:
        if action is None or isinstance(action, (str, bytes)):
            raise TypeError
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"action: expected {dim} numbers per rollout, got {str(action)[:60]!r}") from None
    if a.ndim == 0 or a.shape[-1] != dim or a.size != num * dim:
        raise ConfigError(f"action: expected shape ({num}, {dim}) ({dim} numbers per rollout), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError("action: non-finite value")
    return a.reshape(num, dim)

class SwimTask:
    """Swim forward under joint-voltage actions (``mubot/Swim-v0``).

    Action: the joint voltages normalised to [−1, 1] (× the actuator's limit), held for one
    control period. Observation: joint angles (rad) and rates (rad/s), the head's velocity in its
    own frame (forward, lateral; m/s) and yaw rate (rad/s); with ``include_position`` also x, y
    (m) and yaw (rad). Reward per step: ``forward_reward_weight`` × forward head velocity (m/s,
    mean over the step) − ``power_cost_weight`` × mean Joule power per actuator (W)."""

    def __init__(self, num: int, robot="mubot-5", duration: float = 11.0, control_rate: float = 20.0,
                 forward_reward_weight: float = 1.0, power_cost_weight: float = 0.05, reset_noise_scale: float = 0.01,
                 include_position: bool = False, dt: float = DEFAULT_DT, fluid: Fluid | None = None, **extra: Any):
        self.robot = load_robot(robot)
        self.fluid = fluid or Fluid()
        duration, control_rate, dt = (_positive(n, v) for n, v in (("duration", duration), ("control_rate", control_rate), ("dt", dt)))
        w_fwd = _finite("forward_reward_weight", forward_reward_weight)
        w_pow = _finite("power_cost_weight", power_cost_weight)
        self.noise = _finite("reset_noise_scale", reset_noise_scale, nonneg=True)
        spc = whole_multiple(1.0 / control_rate, dt)
        if spc is None:
            raise ConfigError(f"control_rate: the period 1/{control_rate:g} s must be a whole number of steps of dt = {dt:g} s")
        self.num, self.dt, self.steps_per_control = num, dt, spc
        self.period = spc * dt
        self.max_steps = int(np.floor(duration / self.period + 1e-9))
        if self.max_steps < 1:
            raise ConfigError(f"duration: shorter than one control period ({self.period:g} s)")
        self.reward = Reward((RewardTerm("forward_velocity", w_fwd, unit="m/s"), RewardTerm("power_per_actuator", -w_pow)),
                             divergence_penalty=0.0, name="swim")
        self.include_position = bool(include_position)
        self.vmax = self.robot.joints[0].actuator.voltage_limit
        self.nj = self.robot.n_joints
        self.body_mass = float(np.sum(model_for(self.robot, self.fluid)[0].body_mass))
        self.controller = self._controller(**extra)
        self.state: State | None = None
        self.t_steps = np.zeros(num, dtype=np.int64)

    # --- what the kind of task changes
    def _controller(self, **extra) -> ControllerBatch:
        if extra:
            raise ConfigError(f"unknown argument(s): {', '.join(sorted(extra))}")
        return schedule(np.zeros((self.num, 1, self.nj)), 1.0 / self.period)

    def action_dim(self) -> int:
        return self.nj

    def apply_action(self, a: np.ndarray) -> None:
        self.controller.rows[:] = np.clip(a, -1.0, 1.0) * self.vmax

    def _reset_controller(self, rows: np.ndarray) -> None:
        self.controller.rows[rows] = 0.0

    def obs_extra_dim(self) -> int:
        return 0

    def obs_extra(self) -> np.ndarray:
        return np.zeros((self.num, 0))

    # --- common
    def obs_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Finite bounds the observation never leaves: the joint range, the simulator's
        divergence limit on rates (MAX_RATE), and wide limits on positions and CPG states."""
        lim = self.robot.joint_limits()
        r = np.full(self.nj, MAX_RATE)
        lo = [lim[:, 0] - 1e-9, -r, -np.full(3, MAX_RATE)]
        hi = [lim[:, 1] + 1e-9, r, np.full(3, MAX_RATE)]
        if self.include_position:
            lo.append(np.full(3, -1e9))
            hi.append(np.full(3, 1e9))
        e = self.obs_extra_dim()
        lo.append(np.full(e, -1e9))
        hi.append(np.full(e, 1e9))
        return np.concatenate(lo), np.concatenate(hi)

    def reset_rows(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        """Put rollouts ``rows`` back at rest, joint angles and rates perturbed by the reset noise."""
        n = self.robot.n_segments + 2
        k = rows.size
        q = np.zeros((k, n))
        qd = np.zeros((k, n))
        if self.noise > 0:
            lim = self.robot.joint_limits()
            q[:, 3:] = np.clip(rng.uniform(-self.noise, self.noise, size=(k, self.nj)), lim[:, 0], lim[:, 1])
            qd[:, 3:] = rng.uniform(-self.noise, self.noise, size=(k, self.nj))
        if self.state is None:
            self.state = State.initial(self.robot, self.controller.z0)
        self.state.assign(rows, State.initial(self.robot, self.controller.z0[rows], q, qd))
        self.t_steps[rows] = 0
        self._reset_controller(rows)

    def observe(self) -> np.ndarray:
        s = self.state
        phi = s.q[:, 3:] - s.q[:, 2:-1]
        phid = s.qd[:, 3:] - s.qd[:, 2:-1]
        c, sn = np.cos(s.q[:, 2]), np.sin(s.q[:, 2])
        u = c * s.qd[:, 0] + sn * s.qd[:, 1]
        v = -sn * s.qd[:, 0] + c * s.qd[:, 1]
        parts = [phi, phid, u[:, None], v[:, None], s.qd[:, 2:3]]
        if self.include_position:
            parts.append(s.q[:, :3])
        parts.append(self.obs_extra())
        return np.concatenate(parts, axis=1)

    def step(self, action: np.ndarray):
        """Apply the actions, advance every rollout one control period; (obs, reward, terminated,
        truncated, info) as arrays over the rollouts."""
        a = checked_action(action, self.num, self.action_dim())
        self.apply_action(a)
        s = self.state
        q0, e0 = s.q.copy(), s.energy.copy()
        was = s.diverged.copy()
        advance(self.robot, self.controller, s, self.steps_per_control, self.dt, self.fluid,
                threads=None if self.num > 1 else 1)
        self.t_steps += 1
        step_metrics = self._step_metrics(q0, e0)
        vx, vy, p = (step_metrics[k] for k in ("mean_forward_speed_m_s", "mean_lateral_speed_m_s", "total_power_w"))
        r_fwd, r_pow = self.reward.term_values(lambda window: step_metrics, self.nj)[:2]  # the task's two terms
        reward = self.reward.evaluate(lambda window: step_metrics, self.nj, s.diverged)
        terminated = s.diverged.copy()
        truncated = (self.t_steps >= self.max_steps) & ~terminated
        info = {"x_position": s.q[:, 0].copy(), "y_position": s.q[:, 1].copy(), "x_velocity": vx, "y_velocity": vy,
                "power_w": p, "reward_forward": r_fwd, "reward_power": r_pow, "diverged": (s.diverged & ~was) | s.diverged,
                "distance_from_origin": np.hypot(s.q[:, 0], s.q[:, 1])}
        return self.observe(), reward, terminated, truncated, info

    def _step_metrics(self, q0: np.ndarray, e0: np.ndarray) -> dict[str, np.ndarray]:
        """The metrics of the control period just stepped, from its first pose ``q0`` and
        energies ``e0``: :func:`mubot.sim.recording.window_metrics` on those two samples, so every
        reward term of training reads the same here."""
        s = self.state
        return window_metrics(np.array([0.0, self.period]), np.stack([q0, s.q], axis=1), np.stack([e0, s.energy], axis=1),
                              s.max_abs_joint_angle, s.diverged, self.body_mass, self.robot.length, 1.0 / self.period, 0, 1)

    def render_rows(self, i: int = 0, size=(480, 270)) -> np.ndarray:
        """An RGB image (H, W, 3) of rollout ``i``: the body from above, the clock."""
        pts = segment_poses(model_for(self.robot, self.fluid)[0], self.state.q[i])
        return render_body(pts, self.robot, size, f"t = {self.t_steps[i] * self.period:.2f} s")


class CPGSwimTask(SwimTask):
    """Swim forward under a Matsuoka CPG integrated in the loop (``mubot/CPGSwim-v0``; default:
    the Table 4-1 means). Action: modulation of each module's command input,
    u_k = u0_k (1 + ``modulation`` a_k), held for the control period: the state-feedback loop of
    the thesis's abstract. The observation adds the CPG state (x, x') divided by the mean u0."""

    def _controller(self, cpg="thesis-table-4-1", modulation: float = 1.0, **extra) -> ControllerBatch:
        if extra:
            raise ConfigError(f"unknown argument(s): {', '.join(sorted(extra))}")
        self.modulation = _finite("modulation", modulation, nonneg=True)
        spec = load_cpg(cpg).resized(self.nj)
        net = spec.space.network(spec.space.defaults()).to_matsuoka()
        row = net.controller_row()
        self.base_row = row
        self.u0 = matsuoka.inputs(row)[0, 0::2]  # one input per module (both neurons share it)
        self.u_scale = float(np.mean(np.abs(self.u0))) or 1.0
        return ControllerBatch(matsuoka.KIND, np.tile(row, (self.num, 1)), np.tile(net.z0(), (self.num, 1)), None, self.nj)

    def apply_action(self, a):
        u = self.u0 * (1.0 + self.modulation * np.clip(a, -1.0, 1.0))
        self.controller.rows[:] = matsuoka.with_inputs(self.controller.rows, np.repeat(u, 2, axis=1))

    def _reset_controller(self, rows):
        self.controller.rows[rows] = self.base_row

    def obs_extra_dim(self) -> int:
        return self.controller.z0.shape[1]

    def obs_extra(self):
        return self.state.z / self.u_scale


class TuneTask:
    """One CPG parameter vector per episode (``mubot/CPGTune-v0``): the action, normalised to
    the bounds ([−1, 1] → [lower, upper]), is one rollout of a training configuration (default
    ``thesis-trial1``: its robot, CPG, duration and reward); the reward is that rollout's."""

    def __init__(self, num: int, config: str = "thesis-trial1", robot: str | None = None, duration: float | None = None):
        data = load_train_config(config)
        if robot is not None:
            data["robot"] = robot
        if duration is not None:
            data = apply_overrides(data, [f"sim.duration_s={_positive('duration', duration)!r}"])
        self.cfg = resolve(data)
        self.space = self.cfg.space
        self.lo, self.hi = self.space.lower(), self.space.upper()
        self.num = num

    def parameters_of(self, a: np.ndarray) -> np.ndarray:
        a = np.clip(checked_action(a, self.num, self.space.dim), -1.0, 1.0)
        return self.lo + (a + 1.0) / 2.0 * (self.hi - self.lo)

    def evaluate(self, a):
        x = self.parameters_of(a)
        ev = evaluate(self.cfg, x)
        return ev.rewards, x, ev.metrics


#: a ReachTask's action spaces: the joint voltages, or one steering command to the CPG
REACH_ACTIONS = ("voltages", "cpg-steer")


class ReachTask(SwimTask):
    """Swim to a target in the plane (``mubot/Reach-v0``; dm_control swimmer's task).

    Each episode a target is drawn at a distance in ``target_distance`` (m) and a bearing in
    [−π, π) from the head (which starts at rest heading +x). Observation: SwimTask's, then the
    target in the head's frame (forward, left; m) and its distance (m); with the CPG action also
    the current steer. Reward per step: the approach speed (m/s, the distance's decrease over the
    step / its duration), plus ``success_bonus`` when the head comes within ``reach_radius`` (m),
    which ends the episode (terminated). Actions: ``voltages`` (as Swim-v0), or ``cpg-steer``:
    one number in [−1, 1] × ``steer_limit``, the steering asymmetry of the CPG ``cpg`` running in
    the loop (> 0 turns left)."""

    def __init__(self, num: int, action: str = "voltages", cpg: str = "wave", target_distance=(0.3, 0.6),
                 reach_radius: float = 0.08, success_bonus: float = 1.0, steer_limit: float = 0.12, duration: float = 30.0,
                 **kwargs: Any):
        if action not in REACH_ACTIONS:
            raise ConfigError(f"action: expected one of {', '.join(REACH_ACTIONS)}; got {action!r}")
        if not isinstance(target_distance, (list, tuple)) or len(target_distance) != 2:
            raise ConfigError(f"target_distance: expected (min, max) in m, got {target_distance!r}")
        lo, hi = (_positive("target_distance", v) for v in target_distance)
        if lo > hi:
            raise ConfigError(f"target_distance: min > max ({lo:g} > {hi:g})")
        self.action_kind, self.cpg_name, self.target_range = action, cpg, (lo, hi)
        self.reach_radius = _positive("reach_radius", reach_radius)
        self.bonus = _finite("success_bonus", success_bonus, nonneg=True)
        self.steer_limit = _finite("steer_limit", steer_limit, nonneg=True)
        self.steer = np.zeros(num)
        self.target = np.zeros((num, 2))
        self.distance = np.zeros(num)
        super().__init__(num, duration=duration, **kwargs)

    def _controller(self, **extra) -> ControllerBatch:
        if self.action_kind == "voltages":
            return super()._controller(**extra)
        if extra:
            raise ConfigError(f"unknown argument(s): {', '.join(sorted(extra))}")
        ctrl, self.u2 = steerable_controller(load_cpg(self.cpg_name), self.nj)
        self.base_row = ctrl.rows[0].copy()
        return ControllerBatch(matsuoka.KIND, np.tile(ctrl.rows, (self.num, 1)), np.tile(ctrl.z0, (self.num, 1)), None, self.nj)

    def action_dim(self) -> int:
        return self.nj if self.action_kind == "voltages" else 1

    def apply_action(self, a: np.ndarray) -> None:
        if self.action_kind == "voltages":
            return super().apply_action(a)
        self.steer = np.clip(a[:, 0], -1.0, 1.0) * self.steer_limit
        self.controller.rows[:] = steered_rows(self.controller.rows, self.u2, self.steer)

    def _reset_controller(self, rows: np.ndarray) -> None:
        if self.action_kind == "voltages":
            return super()._reset_controller(rows)
        self.controller.rows[rows] = self.base_row
        self.steer[rows] = 0.0

    def reset_rows(self, rows: np.ndarray, rng: np.random.Generator) -> None:
        super().reset_rows(rows, rng)
        d = rng.uniform(*self.target_range, size=rows.size)
        bearing = rng.uniform(-np.pi, np.pi, size=rows.size)
        self.target[rows] = np.stack([d * np.cos(bearing), d * np.sin(bearing)], axis=1)
        self.distance[rows] = self._distance()[rows]

    def _distance(self) -> np.ndarray:
        return np.hypot(self.target[:, 0] - self.state.q[:, 0], self.target[:, 1] - self.state.q[:, 1])

    def obs_extra_dim(self) -> int:
        return 3 + (self.action_kind == "cpg-steer")

    def obs_extra(self) -> np.ndarray:
        s = self.state
        dx, dy = self.target[:, 0] - s.q[:, 0], self.target[:, 1] - s.q[:, 1]
        c, sn = np.cos(s.q[:, 2]), np.sin(s.q[:, 2])
        parts = [c * dx + sn * dy, -sn * dx + c * dy, np.hypot(dx, dy)]
        if self.action_kind == "cpg-steer":
            parts.append(self.steer / (self.steer_limit or 1.0))
        return np.stack(parts, axis=1)

    def step(self, action: np.ndarray):
        obs, _, terminated, truncated, info = super().step(action)
        d = self._distance()
        reached = d <= self.reach_radius
        reward = (self.distance - d) / self.period + self.bonus * reached
        reward = np.where(self.state.diverged, 0.0, reward)
        self.distance = d
        terminated = terminated | reached
        truncated = truncated & ~terminated
        info.update(distance_to_target=d, is_success=reached, target_x=self.target[:, 0].copy(), target_y=self.target[:, 1].copy())
        return obs, reward, terminated, truncated, info


class ReachPD:
    """The heading controller as a Reach-v0 (``action="cpg-steer"``) policy: the target's
    bearing in the head's frame is the heading error, ``steer = clip(kp · bearing, ±1)`` of the
    limit (the head's yaw wiggles with the gait; the bearing is only used through its sign and
    size, and a proportional law settles without a filter here)."""

    def __init__(self, kp: float = 3.0):
        self.kp = _finite("kp", kp, nonneg=True)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.atleast_2d(obs)
        fwd, left = obs[:, -4], obs[:, -3]
        return np.clip(self.kp * np.arctan2(left, fwd), -1.0, 1.0)[:, None].astype(np.float32)
