"""What a batch of rollouts recorded, and the summary metrics users compare gaits by."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..physics.dynamics import segment_poses
from ..physics.model import Model
from ..robot.model import Robot
from .config import SimConfig

__all__ = ["Recording", "window_metrics", "window_indices", "body_heading", "PATH_CHORD_S"]

#: the chords a path speed sums: longer than a gait period (the head's wiggle averages out);
#: each is corrected to the circular arc its heading change implies (_turning)
PATH_CHORD_S = 1.0


def body_heading(q: np.ndarray) -> np.ndarray:
    """The body's heading (rad), the circular mean of its segments' yaws, of poses q (…, N+2):
    it moves far less with the gait than the head's yaw does."""
    th = q[..., 2:]
    return np.arctan2(np.sin(th).mean(axis=-1), np.cos(th).mean(axis=-1))


@dataclass
class Recording:
    """What a batch of rollouts recorded. Coordinates: x forward (the initial heading), y to the
    left, yaw counter-clockwise; joint k between segment k and k + 1, joint 1 at the head.
    Arrays are (B, T, ·): batch first, then time; the full-record ones are None after a
    ``record="minimal"`` simulation."""

    robot: Robot
    config: SimConfig
    t: np.ndarray  # (T,) s
    q: np.ndarray  # (B, T, N+2): x, y of the head tip, absolute yaw of every segment
    qd: np.ndarray | None  # (B, T, N+2)
    z: np.ndarray | None  # (B, T, n_state) controller state
    command: np.ndarray | None  # (B, T, N−1): the controller's output before the actuator clip, V
    voltage: np.ndarray | None  # (B, T, N−1) applied (after the clip), V
    current: np.ndarray | None  # A
    torque: np.ndarray | None  # actuator torque, N m
    energy: np.ndarray  # (B, T, N−1) Joule energy since t = 0, J
    max_abs_joint_angle: np.ndarray  # (B, N−1) rad, over every step
    diverged: np.ndarray  # (B,) bool
    t_diverged: np.ndarray  # (B,) s, nan where valid
    model: Model = field(repr=False)
    #: (B,) kg and m: each rollout's body mass and length where the rollouts swam different bodies
    #: (``simulate(..., variants=...)``); None: every rollout is ``robot``'s
    masses: np.ndarray | None = None
    lengths: np.ndarray | None = None

    @property
    def batch(self) -> int:
        return int(self.q.shape[0])

    @property
    def head_xy(self) -> np.ndarray:
        return self.q[..., 0:2]

    @property
    def joint_angles(self) -> np.ndarray:
        """(B, T, N−1) φ_k = θ_{k+1} − θ_k (rad)."""
        return self.q[..., 3:] - self.q[..., 2:-1]

    def _full(self, name: str) -> np.ndarray:
        a = getattr(self, name)
        if a is None:
            raise ValueError(f"recording: {name} was not recorded (record='minimal')")
        return a

    @property
    def joint_rates(self) -> np.ndarray:
        qd = self._full("qd")
        return qd[..., 3:] - qd[..., 2:-1]

    @property
    def power(self) -> np.ndarray:
        """(B, T, N−1) Joule power I²R of each actuator (W)."""
        return self._full("current") ** 2 * self.model.resistance

    def segment_points(self) -> np.ndarray:
        """(B, T, N+1, 2) positions (m) of the head tip, the joints and the tail tip."""
        return segment_poses(self.model, self.q)

    def window_indices(self, window: tuple[float, float] | None) -> tuple[int, int]:
        """Record indices of a time window (s); None: the whole rollout."""
        return window_indices(self.t, window)

    def metrics(self, window: tuple[float, float] | None = None, gravity: float = 9.81) -> dict[str, np.ndarray]:
        """Summary metrics per rollout over ``window`` (s; default: the whole rollout): those of
        :func:`window_metrics` on this recording."""
        i0, i1 = self.window_indices(window)
        mass = float(np.sum(self.model.body_mass)) if self.masses is None else self.masses
        length = self.robot.length if self.lengths is None else self.lengths
        return window_metrics(self.t, self.q, self.energy, self.max_abs_joint_angle, self.diverged,
                              mass, length, self.config.record_rate, i0, i1, gravity)


def window_indices(t: np.ndarray, window: tuple[float, float] | None) -> tuple[int, int]:
    """Indices into sample times ``t`` (s, from 0) of a time window (s); None: all of them (a
    recording's records, a video's frames)."""
    T = t[-1]
    if window is None:
        return 0, len(t) - 1
    t0, t1 = window
    if not (0.0 <= t0 < t1 <= T + 1e-9):
        raise ConfigError(f"window: expected 0 <= start < end <= {T:g} s, got ({t0:g}, {t1:g})")
    i0 = int(np.argmin(np.abs(t - t0)))
    i1 = int(np.argmin(np.abs(t - t1)))
    if i1 <= i0:
        raise ConfigError(f"window: ({t0:g}, {t1:g}) s is shorter than one record period")
    return i0, i1


def window_metrics(t: np.ndarray, q: np.ndarray, energy: np.ndarray, max_abs_joint_angle: np.ndarray,
                   diverged: np.ndarray, mass: float | np.ndarray, length: float | np.ndarray, record_rate: float,
                   i0: int, i1: int, gravity: float = 9.81) -> dict[str, np.ndarray]:
    """The metrics every reward term reads, per rollout, over the samples ``i0``…``i1`` of a
    record: times ``t`` (T,) s, poses ``q`` (B, T, N+2), actuator energies ``energy`` (B, T, N−1)
    J, sampled at ``record_rate`` Hz, of a body of ``mass`` kg and ``length`` m (or one per rollout, (B,)). The one metrics
    function of mubot: a recording's (:meth:`Recording.metrics`, training) and a control step's
    (the environments, two samples).

    Means are exact over the window: a mean velocity is displacement / duration (m/s) and a mean
    power is the Joule energy integrated by the solver / duration (W). Cost of transport is total
    mean power / (m g v), dimensionless, and per unit mass and distance, P / (m v) in J/(kg m)
    (``cost_of_transport_j_per_kg_m``); both inf where the body does not move forward. ``final_x_m``/``final_y_m`` are the head's at the last
    sample (m). Turning: the mean yaw rate of the body heading (:func:`body_heading`, rad/s, > 0
    to the left), the path speed (m/s) and the final heading (rad), see :func:`_turning`."""
    dt = t[i1] - t[i0]
    vx = (q[:, i1, 0] - q[:, i0, 0]) / dt
    vy = (q[:, i1, 1] - q[:, i0, 1]) / dt
    p_mean = (energy[:, i1] - energy[:, i0]) / dt  # (B, N−1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cot_si = np.where(vx > 0, p_mean.sum(axis=1) / (mass * vx), np.inf)
        cot = cot_si / gravity
    return {
        "mean_forward_speed_m_s": vx,
        "body_lengths_per_s": vx / length,
        "mean_lateral_speed_m_s": vy,
        "final_x_m": q[:, -1, 0].copy(),
        "final_y_m": q[:, -1, 1].copy(),
        "mean_power_per_actuator_w": p_mean.mean(axis=1),
        "total_power_w": p_mean.sum(axis=1),
        "cost_of_transport": cot,
        "cost_of_transport_j_per_kg_m": cot_si,
        "body_mass_kg": np.broadcast_to(np.asarray(mass, dtype=float), vx.shape).copy(),
        "max_joint_angle_rad": max_abs_joint_angle.max(axis=1),
        **_turning(t, q, record_rate, i0, i1),
        "diverged": diverged.copy(),
    }


def _turning(t: np.ndarray, q: np.ndarray, record_rate: float, i0: int, i1: int) -> dict[str, np.ndarray]:
    """Mean yaw rate (the body heading's change, unwrapped, over the window), path speed (the
    head's chords of PATH_CHORD_S, summed, over the window's duration) and final heading."""
    psi = np.unwrap(body_heading(q[:, i0:i1 + 1]), axis=1)
    dt = t[i1] - t[i0]
    every = max(1, int(round(PATH_CHORD_S * record_rate)))
    idx = np.unique(np.r_[np.arange(i0, i1, every), i1])
    chord = np.linalg.norm(np.diff(q[:, idx, :2], axis=1), axis=2)
    # a chord of a circular arc that turns by Δψ is the arc × sin(Δψ/2)/(Δψ/2): undone here,
    # so a tight turn's speed is not underestimated (exact on circles, 1 on straight paths)
    half = 0.5 * np.diff(psi[:, idx - i0], axis=1)
    arc = np.where(np.abs(half) > 1e-6, half / np.sin(np.where(np.abs(half) > 1e-6, half, 1.0)), 1.0)
    chords = (chord * arc).sum(axis=1)
    return {"mean_yaw_rate_rad_s": (psi[:, -1] - psi[:, 0]) / dt, "path_speed_m_s": chords / dt,
            "final_heading_rad": body_heading(q[:, -1])}
