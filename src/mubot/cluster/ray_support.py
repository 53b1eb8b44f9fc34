"""The one place that imports Ray: a missing extra is a one-line error, and connecting reuses a
running Ray instance (a test's ``ray.init(num_cpus=2)``, a user's cluster) before starting one."""

from __future__ import annotations

import socket

from ..errors import ConfigError

try:  # optional: pip install ".[cluster]"
    import ray
except ImportError:  # pragma: no cover - depends on the environment
    ray = None

__all__ = ["ray", "require_ray", "connect"]

EXTRA = 'pip install "mubot[cluster]" (or ".[cluster]" in a checkout)'
#: s to wait for a cluster's head to accept a connection (Ray's own join waits without end)
CONNECT_TIMEOUT_S = 10.0


def _reachable(address: str, field: str) -> None:
    """Refuse, within CONNECT_TIMEOUT_S, a ``host:port`` (or ``ray://host:port``) nobody answers at;
    ``auto`` is Ray's own lookup of this machine's cluster."""
    if address == "auto":
        return
    field = "--address" if field.startswith("--") else "backend.address"
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"{field}: expected host:port or auto, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise ConfigError(f"{field}: no Ray cluster answers at {address} "
                          f"({exc.strerror or 'no answer within %g s' % CONNECT_TIMEOUT_S})") from None


def require_ray(field: str = "backend") -> None:
    if ray is None:
        raise ConfigError(f"{field}: ray is not installed; {EXTRA}")


def connect(address: str = "", num_cpus: int | None = None, field: str = "backend") -> None:
    """Join the Ray cluster at ``address`` ("auto": the one this machine belongs to), or start a
    local one with ``num_cpus``; nothing if this process is already connected."""
    require_ray(field)
    if ray.is_initialized():
        return
    if address:
        _reachable(address, field)
    try:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    except (ConnectionError, ValueError, RuntimeError) as exc:
        raise ConfigError(f"{field}: cannot connect to Ray at {address or 'a new local instance'} ({exc})") from None
