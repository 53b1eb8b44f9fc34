"""A run's identity: what a checkpoint must match before a run resumes from it.

A checkpoint stores the configuration the run started with as written into its ``config.toml``
(``identity``: every setting but the name, the description, the episode count, the backend and
the end-of-run verification, which change no number), the schema version of the run files (:data:`SCHEMA`) and a hash of
both (``config_sha``). Resuming resolves that stored table with this version of mubot and
compares it with the configuration at hand, so a setting a later version adds with a default
changes nothing, while a setting the user changed is refused, naming it.

Schema 1 (mubot 0.2.0 and before) stored only a hash of the resolved table; such a checkpoint is
migrated when the hash matches its run's ``config.toml`` as written then.
"""

from __future__ import annotations

import copy
import hashlib
import json
from typing import Any

import tomli_w

from ..errors import ConfigError, RunDirError
from .config import TrainConfig, resolve

__all__ = ["SCHEMA", "IGNORED", "identity_fields", "check_identity", "first_difference"]

#: the run files' schema: 2 stores the configuration itself (1: a hash of the resolved table)
SCHEMA = 2
#: top-level settings that are not part of a run's identity
IGNORED = ("name", "description", "episodes", "backend", "verification")


def _identity_table(table: dict) -> dict:
    return {k: copy.deepcopy(v) for k, v in table.items() if k not in IGNORED}


def _sha(identity: dict) -> str:
    text = json.dumps({"schema": SCHEMA, "config": identity}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def identity_fields(cfg: TrainConfig) -> dict[str, Any]:
    """The checkpoint's identity keys: ``schema``, ``config_sha``, ``identity``."""
    ident = _identity_table(cfg.table)
    return {"schema": SCHEMA, "config_sha": _sha(ident), "identity": ident}


def _schema1_sha(written: dict) -> str:
    """mubot 0.2.0's hash: the resolved table but its episode count and backend, as TOML."""
    t = {k: v for k, v in written.items() if k not in ("episodes", "backend")}
    return hashlib.sha256(tomli_w.dumps(t).encode()).hexdigest()[:16]


def first_difference(a: Any, b: Any, prefix: str = "") -> tuple[str, Any, Any] | None:
    """(dotted key, value in ``a``, value in ``b``) of the first setting that differs, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            d = first_difference(a.get(k, "(unset)"), b.get(k, "(unset)"), f"{prefix}{k}.")
            if d is not None:
                return d
        return None
    return None if a == b else (prefix.rstrip("."), a, b)


def check_identity(ck: dict, cfg: TrainConfig, where: str, written: dict | None = None) -> dict:
    """``ck`` (a checked checkpoint) with its identity keys in this schema, after checking that
    it belongs to ``cfg``; ``written``: the run's config.toml as read (migrates a schema-1
    checkpoint). Refuses, naming the first differing setting."""
    schema = ck.get("schema", 1)
    if not isinstance(schema, int) or isinstance(schema, bool) or not 1 <= schema <= SCHEMA:
        raise RunDirError(f"{where}: schema {schema!r}: written by another mubot (this one reads schemas 1 to {SCHEMA})")
    if schema == 1:
        if written is None or ck["config_sha"] != _schema1_sha(written):
            raise RunDirError(f"{where}: written by another configuration than config.toml (a checkpoint of mubot 0.2.0 "
                              f"holds only a hash: the setting that differs cannot be named)")
        ck = {**ck, "schema": SCHEMA, "identity": _identity_table(written)}
        ck["config_sha"] = _sha(ck["identity"])
    ident = ck.get("identity")
    if not isinstance(ident, dict):
        raise RunDirError(f"{where}: missing 'identity' (the configuration the run started with)")
    now = _identity_table(cfg.table)
    if _sha(ident) == _sha(now):
        return ck
    try:
        then = _identity_table(resolve({**ident, "episodes": cfg.episodes}).table)
    except ConfigError as exc:
        raise RunDirError(f"{where}: the configuration this run started with is no longer valid ({exc})") from None
    diff = first_difference(then, now)
    if diff is not None:
        key, old, new = diff
        raise RunDirError(f"{where}: written by another configuration: {key} is {new!r} now, {old!r} when the run started")
    return ck
