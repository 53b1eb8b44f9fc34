"""Shared fixtures: robots with verification-friendly settings, and an optimiser driver."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mubot.optim import key_from_dict, key_to_dict, new_key
from mubot.physics import Fluid
from mubot.robot import load_robot
from mubot.train.loop import Interrupted, train


def constant_k_robot(name: str = "mubot-5"):
    """The preset with K(φ) = k0 (k2 = 0), back-EMF and joint stops off: torque = k0 V / R exactly,
    so a voltage schedule is a torque schedule another engine can be driven with."""
    return lossless(load_robot(name).with_joints(actuator={"k2": 0.0}))


RIGID = Fluid(added_mass=False, end_terms="off", drag=False, friction=False)
IDEAL = Fluid(added_mass=True, end_terms="off", drag=False, friction=False)


def lossless(robot, stops: bool = False):
    """``robot`` without back-EMF and, unless ``stops``, without joint stops: with RIGID or IDEAL
    only conservative forces and the commanded torques act."""
    return load_robot(robot).with_joints(actuator={"back_emf": False}, stops="hard" if stops else "none")


def run_optimizer(opt, f, rounds: int, seed: int = 0, checkpoint_at: int | None = None):
    """(final state, every asked point) of ``rounds`` ask/tell rounds of ``opt`` maximising ``f``;
    at round ``checkpoint_at`` the state and the key go through JSON and back, as a checkpoint does."""
    key = new_key(seed)
    st = opt.init(key)
    seen = []
    for k in range(rounds):
        if k == checkpoint_at:
            st = opt.state_from_dict(json.loads(json.dumps(opt.state_to_dict(st))))
            key = key_from_dict(json.loads(json.dumps(key_to_dict(key))))
        X, st = opt.ask(st, key)
        seen.append(X)
        st = opt.tell(st, X, f(X))
    return st, np.concatenate(seen)


@pytest.fixture
def rng():
    return np.random.default_rng(20261215)


def interrupt_at_episode(cfg, run_dir, episode: int = 2) -> Interrupted:
    """Train ``cfg`` into ``run_dir`` with Ctrl-C pressed once ``episode`` episodes are done (the
    progress callback raises KeyboardInterrupt, as the signal would): the Interrupted it ends with."""
    def stop(p: dict) -> None:
        if p["episode"] == episode:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted) as exc:
        train(cfg, run_dir, progress=stop)
    return exc.value
