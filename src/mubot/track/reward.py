"""A run's reward from a track: the run's own reward definition (:mod:`mubot.rewards`) over the
track's metrics, for ``mubot track --tell``. A video measures the path, not the power: a reward
with a power term needs the mean Joule power per actuator (W) measured otherwise."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..rewards import Reward, absolute_window
from ..train.rundir import check_run_dir, load_run_config, read_json
from .metrics import track_metrics
from .tracker import Track

__all__ = ["external_run_config", "track_reward", "POWER_TERMS"]

POWER_TERMS = ("speed_per_power", "power", "power_per_actuator")


def external_run_config(run_dir: str | Path, power: float | None):
    """The config of an external-reward run (``mubot learn init``), checked before any tracking:
    its reward must be measurable from a video (and ``power``, W per actuator, if it has a power term)."""
    d = check_run_dir(run_dir, require=("config.toml", "meta.json"))
    meta = read_json(d / "meta.json")
    if not isinstance(meta, dict) or not meta.get("external"):
        raise ConfigError(f"--tell: {d}: not an external-reward run (make one with mubot learn init)")
    cfg = load_run_config(d)
    needs = [t.type for t in cfg.reward.terms if t.type in POWER_TERMS]
    if needs and power is None:
        raise ConfigError(f"--power: the run's reward {cfg.reward.name!r} has a {needs[0]} term, which a video cannot "
                          "measure; give the measured mean power per actuator in W")
    return cfg


def track_reward(track: Track, reward: Reward, n_joints: int, power: float | None = None) -> float:
    """Σ of the reward's terms over the track (windows relative to its end where they count from
    the end); ``power``: mean Joule power per actuator (W), for power terms."""
    duration = float(track.t[-1])
    reward.check_duration(duration)
    cache: dict = {}

    def metrics_at(window):
        key = absolute_window(tuple(window), duration) if window else None
        if key not in cache:
            m = track_metrics(track, key)
            m["total_power_w"] = np.array([np.nan if power is None else power * n_joints])
            cache[key] = m
        return cache[key]

    r = reward.evaluate(metrics_at, n_joints, np.zeros(1, dtype=bool))
    return float(r[0])
