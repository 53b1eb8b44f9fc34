"""The reference figures of ``benchmarks/references.json`` (written by ``python benchmarks/run.py
references``), for the benchmarks' percentage marks: no best-known figure is typed by hand.

``["mubot-5"]["thesis-trial1"]`` is a task's best known gait in any parameter space,
``…["spaces"]["thesis"]`` the best in one space (speeds in m/s, rewards in the task preset's
units)."""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

FILE = Path(__file__).resolve().parent / "references.json"
ROBOT = "mubot-5"


@lru_cache(maxsize=1)
def references() -> dict:
    """The whole file, keyed by robot, then task."""
    return json.loads(FILE.read_text(encoding="utf-8"))


def entry(task: str, space: str | None = None, robot: str = ROBOT) -> dict:
    """The reference of ``task`` on ``robot``: the best of every space, or of ``space`` alone."""
    e = references()[robot][task]
    return e if space is None else e["spaces"][space]


def reward(task: str, space: str | None = None, robot: str = ROBOT) -> float:
    return float(entry(task, space, robot)["reward"])


def speed(task: str, space: str | None = None, robot: str = ROBOT) -> float:
    """m/s, over the task reward's window."""
    return float(entry(task, space, robot)["speed_m_s"])


#: stand-ins for a physical robot, each mubot-5 with mis-modelled settings (``--set`` style): a
#: model that got the hydrodynamics wrong (lateral drag c_d 2.5 instead of 1.75, skin friction
#: c_f 0.02 instead of 0.01, added mass c_m 0.8 instead of 1.0; the warm-start benchmark's)
STAND_INS = {"mubot-5-stand-in": ["robot.hydrodynamics.c_d=2.5", "robot.hydrodynamics.c_f=0.02",
                                  "robot.hydrodynamics.c_m=0.8"]}
