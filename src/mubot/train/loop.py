"""The training loop (thesis Fig. 4-2): each episode asks the optimiser for its rollouts' CPG
parameters, simulates them as one batch, scores them, tells the optimiser and logs.

Deterministic: the same configuration and seed give the same run bit for bit, and a run
resumed from its checkpoint continues exactly as if it had not stopped.
"""

from __future__ import annotations

import os
import platform
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, replace
from dataclasses import fields as dataclass_fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numba
import numpy as np
import scipy
import tomli_w

from ..version import __version__
from ..cpg import CPGRollout, Start, cpg_controller, cpg_rollout, gait_stats, write_cpg_toml
from ..errors import ConfigError, RunDirError
from ..optim import Optimizer, key_to_dict, new_key
from ..robot import Robot
from ..robot.design import constraints_at
from ..sim import SimConfig
from ..sim.config import whole_multiple
from ..sim.io import write_joint_angles_csv, write_voltages_csv
from .answer import choose_answer
from .config import TrainConfig
from .evaluation import aggregate, measured, perturbed_starts
from .identity import check_identity, identity_fields
from .verify import Problem, flag_line, verify
from .rundir import MetricsLog, RunLock, read_json, read_metrics, write_atomic, write_json
from .runfiles import checked_checkpoint, checked_state

__all__ = ["Evaluation", "Evaluator", "evaluate", "train", "Interrupted"]


class Interrupted(Exception):
    """Ctrl-C during training: the last finished episode is checkpointed."""

    def __init__(self, run_dir: Path, episodes_done: int):
        super().__init__(f"interrupted after episode {episodes_done}; resume with: mubot train --resume {run_dir}")
        self.run_dir = run_dir
        self.episodes_done = episodes_done


@dataclass
class Evaluation:
    rewards: np.ndarray
    metrics: dict[str, np.ndarray]
    rollout: CPGRollout | None  # None when the rollouts ran elsewhere (Ray actors)
    t_diverged: np.ndarray  # s; where a rollout diverged, else NaN
    refused: list[str | None] | None = None  # with a body search: why each row's body was refused (None: it was not)


#: an episode's evaluator: (configuration, parameter vectors (B, d)) -> their Evaluation; the
#: default is :func:`evaluate` in this process, mubot.cluster has one over Ray actors
Evaluator = Callable[["TrainConfig", np.ndarray], Evaluation]


def evaluate(cfg: TrainConfig, X: np.ndarray, record: str = "minimal", sim: SimConfig | None = None) -> Evaluation:
    """Simulate the networks of the parameter vectors X (B, d) and score them, as ``[evaluation]``
    says: each from its K starts (their rewards and metrics aggregated; the rollout kept is each
    vector's start 0, or its worst start under ``aggregate = "min"``) with the soft start. With a
    body search each row swims its own body; a body the rules of a robot file or a constraint
    refuse is a penalised rollout (``divergence_penalty``, metrics 0, its reason in ``refused``),
    simulated on the base robot only to keep the batch whole."""
    ev = cfg.evaluation
    k = ev.starts
    start = Start(ramp_s=ev.ramp_s)
    X = np.atleast_2d(np.asarray(X, dtype=float))
    bodies = cfg.design.bodies(X)
    Xc = cfg.design.cpg_part(X)
    if k > 1:
        dz, pose = perturbed_starts(cfg.robot, n_cpg_states(cfg), k, ev.perturbation)
        Xc = np.repeat(Xc, k, axis=0)
        start = Start(ev.ramp_s, np.tile(dz, (Xc.shape[0] // k, 1)), np.tile(pose, (Xc.shape[0] // k, 1)))
    variants = None if bodies is None else [(b.robot or cfg.robot, cfg.fluid) for b in bodies for _ in range(k)]
    roll = cpg_rollout(cfg.robot, cfg.space, Xc, sim or cfg.sim, mode=cfg.mode, control_rate=cfg.control_rate,
                       fluid=cfg.fluid, record=record, start=start, variants=variants)
    rec = roll.recording
    rewards, metrics = cfg.reward(rec), rec.metrics(cfg.reward.window(cfg.sim.duration))
    if k == 1:
        out = Evaluation(rewards, metrics, roll, rec.t_diverged)
    else:
        rewards, metrics, rows = aggregate(rewards, metrics, k, ev.aggregate)
        t_div = np.nanmin(np.where(np.isnan(rec.t_diverged), np.inf, rec.t_diverged).reshape(-1, k), axis=1)
        out = Evaluation(rewards, metrics, _rows_of(roll, rows), np.where(np.isinf(t_div), np.nan, t_div))
    return _refused(cfg, out, bodies)


def _refused(cfg: TrainConfig, ev: Evaluation, bodies: list | None) -> Evaluation:
    """``ev`` with each refused body's rollout penalised: reward ``divergence_penalty``, metrics 0."""
    if bodies is None:
        return ev
    ev.refused = [b.reason for b in bodies]
    bad = np.array([b.robot is None for b in bodies])
    if bad.any():
        ev.rewards = np.where(bad, cfg.reward.divergence_penalty, ev.rewards)
        ev.metrics = {key: (np.where(bad, False, v) if v.dtype == bool else np.where(bad, 0.0, v))
                      for key, v in ev.metrics.items()}
    return ev


def n_cpg_states(cfg: TrainConfig) -> int:
    """The number of states (x, x', interneurons included) of the configuration's CPG."""
    return int(cpg_controller([cfg.space.network(cfg.space.defaults())], cfg.robot.n_joints).z0.shape[1])


def _rows_of(roll: CPGRollout, rows: np.ndarray) -> CPGRollout:
    """The rollouts ``rows`` of a batch's recording (the one start that stands for each vector)."""
    rec = roll.recording
    keep = {f.name: getattr(rec, f.name) for f in dataclass_fields(rec)}
    for name in ("q", "qd", "z", "command", "voltage", "current", "torque", "energy", "max_abs_joint_angle",
                 "diverged", "t_diverged", "masses", "lengths"):
        if keep.get(name) is not None:
            keep[name] = keep[name][rows]
    z = roll.cpg_z[rows] if roll.cpg_z.shape[0] else roll.cpg_z
    v = roll.cpg_voltage[rows] if roll.cpg_voltage.shape[0] else roll.cpg_voltage
    return CPGRollout(type(rec)(**keep), roll.cpg_t, z, v, roll.mode)


def _columns(names: list[str]) -> list[str]:
    """metrics.csv: per episode, its rollouts' rewards and speeds; the mean parameters' own
    rollout (``mean_params_*``, the distribution the episode sampled from); the best rollout so
    far (``best_so_far_*``); μ and σ of every parameter."""
    return (["episode", "reward_mean", "reward_std", "reward_min", "reward_max", "speed_mean_m_s", "speed_best_m_s",
             "power_mean_w", "lateral_mean_m_s", "diverged", "rollouts", "mean_params_reward",
             "mean_params_speed_m_s", "mean_params_power_w", "best_so_far_reward", "best_so_far_speed_m_s"]
            + [f"mu_{n}" for n in names] + [f"sigma_{n}" for n in names])


def _summary_of(ev: Evaluation, i: int = 0) -> dict[str, Any]:
    m = ev.metrics
    return {
        "reward": float(ev.rewards[i]),
        "speed_m_s": float(m["mean_forward_speed_m_s"][i]),
        "body_lengths_per_s": float(m["body_lengths_per_s"][i]),
        "lateral_speed_m_s": float(m["mean_lateral_speed_m_s"][i]),
        "power_per_actuator_w": float(m["mean_power_per_actuator_w"][i]),
        "final_x_m": float(m["final_x_m"][i]),
        "final_y_m": float(m["final_y_m"][i]),
        "max_joint_angle_rad": float(m["max_joint_angle_rad"][i]),
        "diverged": bool(m["diverged"][i]),
        "cost_of_transport_j_per_kg_m": _finite(m["cost_of_transport_j_per_kg_m"][i]),
    }


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _written(run_dir: Path) -> dict | None:
    """The run's config.toml as written (None if unreadable: the checkpoint's own identity decides)."""
    try:
        return tomllib.loads((run_dir / "config.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


def _versions() -> dict[str, str]:
    return {"mubot": __version__, "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "platform": platform.platform(), "cpus": str(os.cpu_count())}


@dataclass
class _Run:
    """A training run in progress: where it is, the optimiser and its state, the best so far."""

    cfg: TrainConfig
    run_dir: Path
    opt: Optimizer
    state: Any
    key: np.random.Generator  # the run's random stream: the optimiser's samples
    done: int
    best: dict | None
    initial: dict
    meta: dict
    metrics: MetricsLog
    rollouts: int = 0
    evaluator: Evaluator = evaluate

    @property
    def log_path(self) -> Path:
        return self.run_dir / "train.log"


def _start(cfg: TrainConfig, run_dir: Path, opt: Optimizer, metrics: MetricsLog, config_text: str) -> _Run:
    run_dir.mkdir(parents=True, exist_ok=True)
    write_atomic(run_dir / "config.toml", config_text)
    metrics.start()
    write_atomic(run_dir / "train.log", "")
    ev0 = evaluate(cfg, cfg.design.defaults()[None])
    initial = {"parameters": cfg.design.as_dict(cfg.design.defaults()), **_summary_of(ev0), **_body_of(cfg, cfg.design.defaults())}
    meta = {"versions": _versions(), "seed": cfg.seed, "sessions": [], "initial": initial}
    key = new_key(cfg.seed)
    return _Run(cfg, run_dir, opt, opt.init(key), key, 0, None, initial, meta, metrics)


def _resume(cfg: TrainConfig, run_dir: Path, opt: Optimizer, metrics: MetricsLog) -> _Run:
    where = f"{run_dir}/checkpoint.json"
    ck = checked_checkpoint(read_json(run_dir / "checkpoint.json"), where, cfg.design.dim)
    migrated = check_identity(ck, cfg, where, written=_written(run_dir))
    _, state, key = checked_state(cfg, ck, where)
    if migrated is not ck:  # a checkpoint of an older schema: rewritten before config.toml is
        write_json(run_dir / "checkpoint.json", migrated)
    meta = read_json(run_dir / "meta.json")
    if not isinstance(meta, dict) or not isinstance(meta.get("initial"), dict):
        raise RunDirError(f"{run_dir}/meta.json: missing the initial evaluation ('initial')")
    metrics.start(keep_rows=ck["episodes_done"])
    return _Run(cfg, run_dir, opt, state, key, ck["episodes_done"], ck["best"], meta["initial"], meta, metrics, ck["rollouts_done"])


def _update_best(best: dict | None, ep: int, r: np.ndarray, X: np.ndarray, m: dict) -> dict:
    ib = int(np.argmax(r))
    fastest = float(np.max(np.where(m["diverged"], -np.inf, m["mean_forward_speed_m_s"])))
    if best is None or r[ib] > best["reward"]:
        best = {"episode": ep + 1, "rollout": ib, "reward": float(r[ib]), "parameters": [float(x) for x in X[ib]],
                "speed_m_s": float(m["mean_forward_speed_m_s"][ib]),
                "fastest_m_s": max(fastest, best["fastest_m_s"]) if best else fastest}
    else:
        best["fastest_m_s"] = max(best["fastest_m_s"], fastest)
    # the best rollout of the latest episode: what the thesis's Figures 5-3, 5-9 show
    best["last_episode"] = {"episode": ep + 1, "rollout": ib, "reward": float(r[ib]), "parameters": [float(x) for x in X[ib]]}
    return best


def _episode(run: _Run, ep: int) -> dict:
    """Ask, simulate, score, tell, log and checkpoint episode ``ep`` (0-based); returns progress."""
    cfg, opt = run.cfg, run.opt
    names = cfg.design.names
    mu, sigma = opt.mean(run.state), opt.std(run.state)
    X, state_next = opt.ask(run.state, run.key)
    # the mean's rollout rides in the same batch: one more row costs next to nothing
    both = run.evaluator(cfg, np.vstack([X, mu[None]]))
    k = X.shape[0]
    r = measured(both.rewards[:k], cfg.evaluation, cfg.seed, ep + 1)  # what the optimiser sees ([evaluation] noise)
    m = {key: v[:k] for key, v in both.metrics.items()}
    div = np.nonzero(m["diverged"])[0]
    if div.size:
        tdiv = both.t_diverged
        with run.log_path.open("a", encoding="utf-8") as fh:
            for i in div:
                fh.write(f"episode {ep + 1}: rollout {i} diverged at t = {tdiv[i]:.4f} s; reward "
                         f"{cfg.reward.divergence_penalty:g}; parameters {cfg.design.as_dict(X[i])}\n")
    refused = [(i, why) for i, why in enumerate((both.refused or [])[:k]) if why]
    if refused:
        with run.log_path.open("a", encoding="utf-8") as fh:
            for i, why in refused:
                fh.write(f"episode {ep + 1}: rollout {i} body refused ({why}); reward {cfg.reward.divergence_penalty:g}; "
                         f"body {cfg.design.body_values(X[i])}\n")
    run.best = _update_best(run.best, ep, r, X, m)
    state_next = opt.tell(state_next, X, r)
    row = {"episode": ep + 1, "rollouts": k, "reward_mean": r.mean(), "reward_std": r.std(), "reward_min": r.min(),
           "reward_max": r.max(), "speed_mean_m_s": m["mean_forward_speed_m_s"].mean(),
           "speed_best_m_s": m["mean_forward_speed_m_s"].max(),
           "power_mean_w": m["mean_power_per_actuator_w"].mean(),
           "lateral_mean_m_s": m["mean_lateral_speed_m_s"].mean(), "diverged": int(div.size),
           "mean_params_reward": both.rewards[k], "mean_params_speed_m_s": both.metrics["mean_forward_speed_m_s"][k],
           "mean_params_power_w": both.metrics["mean_power_per_actuator_w"][k],
           "best_so_far_reward": run.best["reward"], "best_so_far_speed_m_s": run.best["speed_m_s"]}
    row.update({f"mu_{n}": v for n, v in zip(names, mu)})
    row.update({f"sigma_{n}": v for n, v in zip(names, sigma)})
    run.metrics.append(row)
    run.state = state_next
    run.rollouts += k
    write_json(run.run_dir / "checkpoint.json", {"episodes_done": ep + 1, "rollouts_done": run.rollouts,
                                                 **identity_fields(cfg), "state": opt.state_to_dict(run.state),
                                                 "key": key_to_dict(run.key),
                                                 "best": run.best})
    run.done = ep + 1
    return {"episode": ep + 1, "episodes": cfg.episodes, "reward_mean": float(r.mean()), "reward_std": float(r.std()),
            "best_speed_m_s": run.best["fastest_m_s"]}


def train(cfg: TrainConfig, run_dir: Path, resume: bool = False, progress: Callable[[dict], None] | None = None,
          evaluator: Evaluator | None = None) -> dict:
    """Run (or resume) training into ``run_dir``, holding its lock; returns the summary. A run
    stopped before its first episode finished (no checkpoint yet) resumes from the start.
    ``evaluator`` scores each episode's batch (default :func:`evaluate`, here; ``backend.kind =
    "ray"`` needs one from :mod:`mubot.cluster`, which ``mubot.cluster.train`` passes)."""
    run_dir = Path(run_dir)
    if evaluator is None and cfg.backend.kind != "local":
        raise ConfigError(f"backend.kind: {cfg.backend.kind!r} needs mubot.cluster.train (or mubot train), "
                          f"not mubot.train.train")
    opt = cfg.make_optimizer()  # before the lock creates the directory: a refused optimiser leaves nothing
    with RunLock(run_dir):
        return _train(cfg, run_dir, resume and (run_dir / "checkpoint.json").is_file(), progress, evaluator or evaluate, opt)


def _train(cfg: TrainConfig, run_dir: Path, resume: bool, progress: Callable[[dict], None] | None,
           evaluator: Evaluator, opt: Optimizer) -> dict:
    metrics = MetricsLog(run_dir / "metrics.csv", _columns(cfg.design.names))
    config_text = cfg.to_toml()
    t_start = time.perf_counter()
    run = _resume(cfg, run_dir, opt, metrics) if resume else _start(cfg, run_dir, opt, metrics, config_text)
    run.evaluator = evaluator
    session = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"), "from_episode": run.done}
    run.meta.setdefault("sessions", []).append(session)
    write_atomic(run_dir / "config.toml", config_text)
    write_json(run_dir / "meta.json", run.meta)
    try:
        for ep in range(run.done, cfg.episodes):
            p = _episode(run, ep)
            if progress:
                progress({**p, "elapsed_s": time.perf_counter() - t_start})
    except KeyboardInterrupt:
        with run.log_path.open("a", encoding="utf-8") as fh:
            fh.write(f"interrupted during episode {run.done + 1}\n")
        session["wall_time_s"] = time.perf_counter() - t_start
        session["interrupted"] = True
        write_json(run_dir / "meta.json", run.meta)
        raise Interrupted(run_dir, run.done) from None
    return _finish(run, session, t_start)


def _body_of(cfg: TrainConfig, x: np.ndarray) -> dict[str, Any]:
    """With a body search, the body of vector ``x``: its values and the constraints active there."""
    if cfg.design.body is None:
        return {}
    body = cfg.design.body.body(np.asarray(x, dtype=float)[cfg.space.dim:])
    return {"body": body.values, "constraints": constraints_at(cfg.design.body, body)}


def _write_bodies(cfg: TrainConfig, run_dir: Path, learned: np.ndarray, best: np.ndarray) -> Robot:
    """robot.toml (the base body); with a body search robot_learned.toml (the learned mean's body)
    and robot_best.toml (the best rollout's). Returns the robot the learned CPG swims in."""
    (run_dir / "robot.toml").write_text(tomli_w.dumps(cfg.table["robot"]), encoding="utf-8")
    if cfg.design.body is None:
        return cfg.robot
    robot = cfg.robot
    for name, x in (("robot_learned.toml", learned), ("robot_best.toml", best)):
        body = cfg.design.body.body(np.asarray(x, dtype=float)[cfg.space.dim:])
        if body.table is not None:
            (run_dir / name).write_text(tomli_w.dumps(body.table), encoding="utf-8")
            robot = body.robot if name == "robot_learned.toml" else robot
    return robot


def _learned_parameters(cfg: TrainConfig, learned: np.ndarray) -> dict[str, Any]:
    """The learned means as a CPG file's [parameters] (one value, or a list per module), beside
    the parameters the search holds fixed (e.g. the wave CPG's u): the file is the whole CPG."""
    kinds: dict[str, list[float]] = {}
    for name, v in cfg.space.as_dict(cfg.design.cpg_part(learned)).items():
        kinds.setdefault(name.rsplit("_", 1)[0] if cfg.space.layout == "per-module" else name, []).append(v)
    return {**cfg.cpg.to_table().get("parameters", {}), **{k: (v[0] if len(v) == 1 else v) for k, v in kinds.items()}}


def _voltage_notes(cfg: TrainConfig) -> list[str]:
    """voltages.csv's header: what its samples are and which command reproduces best.json."""
    d = f"--robot robot.toml --duration {cfg.sim.duration!r} --dt {cfg.sim.dt!r}"
    notes = [f"voltages the best rollout of {cfg.name} applied, one row per {1e3 / cfg.control_rate:g} ms "
             f"({cfg.control_rate:g} Hz), joint 1 nearest the head"]
    if cfg.mode == "precomputed":
        notes.append(f"the CPG was solved ahead and held at this rate, as here: `mubot simulate --voltages voltages.csv "
                     f"{d}` reproduces best.json's rollout")
        return notes
    fb = " with joint-angle feedback" if np.any(np.asarray(cfg.cpg.network.feedback_gain) != 0) else ""
    ramp = f" (with the run's {cfg.evaluation.ramp_s:g} s soft start)" if cfg.evaluation.ramp_s > 0 else ""
    starts = (f"; best.json's reward is the {cfg.evaluation.aggregate} over that start and {cfg.evaluation.starts - 1} "
              f"perturbed ones ([evaluation] starts)" if cfg.evaluation.starts > 1 else "")
    notes.append(f"the CPG ran inside the time loop{fb}, continuously: replaying these samples held between rows does NOT "
                 f"reproduce best.json's speed; `mubot simulate --cpg cpg_best.toml {d}` does{ramp}, from rest{starts}")
    return notes


#: record rate (Hz) of the learned gait's analysis in final.json: 25 samples a period at 20 Hz
GAIT_RECORD_RATE = 500.0


def _gait_config(sim: SimConfig) -> SimConfig:
    """The run's time settings recording at GAIT_RECORD_RATE, or the nearest rate below it that
    is a whole number of steps (and divides the duration), or the run's own record rate."""
    every = max(1, int(round(1.0 / (GAIT_RECORD_RATE * sim.dt))))
    rate = 1.0 / (every * sim.dt)
    if whole_multiple(sim.duration * rate, 1.0) is None:
        rate = sim.record_rate
    return SimConfig(duration=sim.duration, dt=sim.dt, record_rate=rate, threads=sim.threads)


def _answer(cfg: TrainConfig, run_dir: Path, final_mean: np.ndarray) -> tuple[np.ndarray, dict]:
    """The run's answer and final.json's ``answer`` block (mubot.train.answer): the final mean,
    or when it does not hold at dt/4 the best of the last episodes' means that do."""
    plain = replace(cfg, evaluation=replace(cfg.evaluation, starts=1))  # from rest, as verification

    def speeds(X: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ev = evaluate(plain, X, sim=SimConfig(duration=cfg.sim.duration, dt=dt, record_rate=cfg.sim.record_rate,
                                              threads=cfg.sim.threads))
        bad = np.asarray(ev.metrics["diverged"], bool) | np.array([w is not None for w in (ev.refused or [None] * len(X))])
        return ev.metrics["mean_forward_speed_m_s"], ev.rewards, bad

    n = cfg.verification.fallback
    means, episodes = np.zeros((0, len(final_mean))), np.zeros(0, dtype=int)
    if n:
        m = read_metrics(run_dir)
        means = np.column_stack([m[f"mu_{name}"] for name in cfg.design.names])
        episodes = m["episode"].astype(int)
    return choose_answer(final_mean, means, episodes, speeds, cfg.sim.dt, cfg.verification.tolerance, n)


def _finish(run: _Run, session: dict, t_start: float) -> dict:
    cfg, run_dir, opt, best, initial, meta = run.cfg, run.run_dir, run.opt, run.best, run.initial, run.meta
    learned, answer = _answer(cfg, run_dir, opt.mean(run.state))
    ev = evaluate(cfg, learned[None], record="full", sim=_gait_config(cfg.sim))
    window = cfg.reward.window(cfg.sim.duration) or (cfg.sim.duration / 2, cfg.sim.duration)
    final = {"parameters": cfg.design.as_dict(learned), "sigma": dict(zip(cfg.design.names, opt.std(run.state).tolist())),
             **_summary_of(ev), "gait": gait_stats(ev.rollout.recording, 0, tuple(window)), **_body_of(cfg, learned)}
    last = best["last_episode"]
    # the best rollout again, fully recorded, and its voltages at the control rate for the robot
    bx = np.asarray(best["parameters"])[None]
    evb = evaluate(cfg, bx, record="full", sim=SimConfig(duration=cfg.sim.duration, dt=cfg.sim.dt, record_rate=cfg.control_rate,
                                                         threads=cfg.sim.threads))
    rec = evb.rollout.recording
    write_voltages_csv(run_dir / "voltages.csv", rec.voltage[0, :-1], cfg.control_rate, _voltage_notes(cfg))
    write_joint_angles_csv(run_dir / "joint_angles.csv", rec.joint_angles[0, :-1], cfg.control_rate, [
        f"the joint angles of best.json's rollout at the start of each control period ({cfg.control_rate:g} Hz), "
        "the rows of voltages.csv: what a CPG with joint-angle feedback saw, sampled", "a bench test feeds row k to the "
        "exported CPG's step (mubot export --which best): held over the period, the angles differ from what the in-loop CPG "
        "felt between samples, so outputs agree to ~0.1 V without feedback and drift apart within seconds with it"])
    learned_robot = _write_bodies(cfg, run_dir, learned, bx[0])
    write_cpg_toml(run_dir / "cpg_best.toml", cfg.cpg, name=f"{cfg.name}-best",
                   description=f"the best rollout of {cfg.name}", parameters=_learned_parameters(cfg, bx[0]))
    best_out = {k: v for k, v in best.items() if k != "last_episode"}
    write_json(run_dir / "best.json", {**best_out, "parameters": cfg.design.as_dict(bx), "evaluation": _summary_of(evb), **_body_of(cfg, bx[0]),
                                       "note": "the rollout of highest reward; fastest_m_s is the fastest rollout seen"})
    write_cpg_toml(run_dir / "cpg_learned.toml", cfg.cpg, name=f"{cfg.name}-learned",
                   description=f"CPG learned by {cfg.name} ({cfg.episodes} episodes; {answer['source']})", parameters=_learned_parameters(cfg, learned))
    # the answer checked: at dt/2 and dt/4, and from perturbed starts
    verification = verify(replace(Problem.of(cfg), robot=learned_robot), cfg.design.cpg_part(learned), cfg.verification)
    session["wall_time_s"] = time.perf_counter() - t_start
    session["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    meta["episodes"] = cfg.episodes
    meta["wall_time_s"] = sum(s.get("wall_time_s", 0.0) for s in meta["sessions"])
    write_json(run_dir / "meta.json", meta)
    # final.json last: its presence (for this episode count) is what marks a run finished
    write_json(run_dir / "final.json", {"episodes": cfg.episodes, "initial": initial, "final": final,
                                        "window_s": cfg.reward.window(cfg.sim.duration), "improvement": _ratio(final["speed_m_s"], initial["speed_m_s"]),
                                        "best_of_final_episode": {**last, "parameters": cfg.design.as_dict(np.asarray(last["parameters"]))},
                                        "answer": answer, "verification": verification})
    return _run_summary(run, final, verification, answer)


def _run_summary(run: _Run, final: dict, verification: dict, answer: dict) -> dict:
    """What ``mubot train`` prints: the run's figures and its verification's flags."""
    cfg, initial, best, meta = run.cfg, run.initial, run.best, run.meta
    return {
        "name": cfg.name,
        "episodes": cfg.episodes,
        "rollouts": run.rollouts,
        "wall_time_s": meta["wall_time_s"],
        "initial_speed_m_s": initial["speed_m_s"],
        "final_speed_m_s": final["speed_m_s"],
        "best_speed_m_s": best["fastest_m_s"],
        "improvement": _ratio(final["speed_m_s"], initial["speed_m_s"]),
        "final_power_per_actuator_w": final["power_per_actuator_w"],
        "final_lateral_speed_m_s": final["lateral_speed_m_s"],
        "final_reward": final["reward"],
        "final_frequency_hz": final["gait"]["frequency_hz"],
        "final_phase_lags_rad": final["gait"]["phase_lags_rad"],
        "final_time_on_clip": final["gait"]["time_on_clip"],
        "final_speed_dt4_m_s": verification["speeds_m_s"][2],
        "dt_sensitive": verification["dt_sensitive"],
        "start_sensitive": verification["start_sensitive"],
        "verification": flag_line(verification),
        "answer": answer["source"],
        "run_dir": str(run.run_dir),
    }


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None
