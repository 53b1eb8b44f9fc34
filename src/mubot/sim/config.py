"""Time settings of a rollout: duration, physics step, recording rate, threads."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError, check_int, check_keys, check_number

__all__ = ["SimConfig", "sim_config_from_dict", "DEFAULT_DT", "whole_multiple"]

#: default physics step (s), from the convergence study (docs/results.md, "Time step")
DEFAULT_DT = 2.0e-3


def whole_multiple(a: float, b: float) -> int | None:
    """a / b when it is (to 1e-9) a whole number ≥ 1, else None."""
    k = a / b
    r = round(k)
    return int(r) if r >= 1 and abs(k - r) < 1e-9 * max(1.0, k) else None


@dataclass(frozen=True)
class SimConfig:
    """Time settings of a rollout (s, Hz)."""

    duration: float = 11.0
    dt: float = DEFAULT_DT
    record_rate: float = 100.0
    threads: int | None = None  # CPU threads for a batch; None: all

    def __post_init__(self) -> None:
        check_number(self.duration, "sim.duration_s", minimum=0.0, strict_min=True, maximum=1.0e5)
        check_number(self.dt, "sim.dt_s", minimum=1.0e-6, maximum=0.05)
        check_number(self.record_rate, "sim.record_rate_hz", minimum=0.0, strict_min=True)
        if self.threads is not None:
            object.__setattr__(self, "threads", check_int(self.threads, "sim.threads", minimum=1))  # 5.0 -> 5
        if self.steps_per_record is None:
            raise ConfigError(
                f"sim.record_rate_hz: the record period 1/{self.record_rate:g} s must be a whole number of steps of "
                f"dt = {self.dt:g} s"
            )
        if self.n_records is None:
            raise ConfigError(
                f"sim.duration_s: {self.duration:g} s must be a whole number of record periods (1/{self.record_rate:g} s)"
            )

    @property
    def steps_per_record(self) -> int | None:
        return whole_multiple(1.0 / self.record_rate, self.dt)

    @property
    def n_records(self) -> int | None:
        return whole_multiple(self.duration * self.record_rate, 1.0)

    @property
    def n_steps(self) -> int:
        return int(self.steps_per_record * self.n_records)  # type: ignore[operator]

    def to_dict(self) -> dict[str, Any]:
        """The ``[sim]`` table of these settings."""
        d = {"duration_s": self.duration, "dt_s": self.dt, "record_rate_hz": self.record_rate}
        if self.threads is not None:
            d["threads"] = self.threads
        return d


_KEYS = {"duration_s": "duration", "dt_s": "dt", "record_rate_hz": "record_rate", "threads": "threads"}


def sim_config_from_dict(data: dict[str, Any] | None) -> SimConfig:
    """A :class:`SimConfig` from a ``[sim]`` config table; keys left out keep the defaults."""
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"sim: expected a table [sim], got {data!r}")
    data = dict(data or {})
    check_keys(data, "sim", _KEYS)
    return SimConfig(**{_KEYS[k]: v for k, v in data.items()})
