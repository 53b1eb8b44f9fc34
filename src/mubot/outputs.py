"""Output directories written all at once: a command fills a temporary sibling that replaces the
target only when it is complete, so an error, Ctrl-C or a full disk never leaves half an output.

Every directory made this way holds a marker file, ``.mubot-output``; an existing directory is
replaced only if it is empty or carries that marker (never a directory of the user's own, nor the
current directory or one of its parents).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import ConfigError

__all__ = ["MARKER", "atomic_dir", "check_target", "check_file", "write_file", "umask"]

MARKER = ".mubot-output"


def check_target(target: str | Path, overwrite: bool = False, field: str = "output", ours: tuple[str, ...] = ()) -> None:
    """Refuse, in one line naming ``field``, a ``target`` that :func:`atomic_dir` may not replace;
    ``ours``: file names that also mark a directory as written by mubot (outputs of versions
    before the marker)."""
    target = Path(target)
    if not target.exists():
        return
    if not target.is_dir():
        raise ConfigError(f"{field}: {target} exists and is not a directory")
    if not any(target.iterdir()):
        return
    if not overwrite:
        raise ConfigError(f"{field}: {target} exists and is not empty (pass --overwrite to replace it)")
    here = Path.cwd().resolve()
    t = target.resolve()
    if t == here or t in here.parents:
        raise ConfigError(f"{field}: {target} is the current directory or holds it; refusing to replace it")
    if not (target / MARKER).is_file() and not (ours and {p.name for p in target.iterdir()} <= set(ours)):
        raise ConfigError(f"{field}: {target} was not written by mubot (no {MARKER}); refusing to replace it")


@contextmanager
def atomic_dir(target: str | Path, overwrite: bool = False, field: str = "output", ours: tuple[str, ...] = ()) -> Iterator[Path]:
    """Yield a temporary directory that becomes ``target`` when the block completes (see the
    module docstring and :func:`check_target`); errors name ``field``."""
    target = Path(target)
    check_target(target, overwrite, field, ours)
    parent = target.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=parent))
    try:
        (tmp / MARKER).write_text("written by mubot; replaced whole by the next run with --overwrite\n", encoding="utf-8")
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    os.chmod(tmp, 0o777 & ~umask())  # mkdtemp's 0700 would make the output private
    old = None
    try:
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=parent))
            os.replace(target, old / "d")
        os.replace(tmp, target)
    except BaseException:
        if old is not None and (old / "d").exists() and not target.exists():
            os.replace(old / "d", target)  # put the previous output back
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def check_file(target: str | Path, overwrite: bool = False, field: str = "--out") -> None:
    """Refuse, in one line naming ``field``, an existing file ``target`` unless ``overwrite``."""
    target = Path(target)
    if target.exists() and not overwrite:
        raise ConfigError(f"{field}: {target} exists (pass --overwrite to replace it)")


def write_file(target: str | Path, text: str, overwrite: bool = False, field: str = "--out") -> None:
    """Write ``text`` to the file ``target`` whole (a temporary sibling renamed over it), never
    replacing an existing file unless ``overwrite``."""
    target = Path(target)
    check_file(target, overwrite, field)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~umask())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def umask() -> int:
    """This process's umask (read without changing it for longer than a call)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask
