"""``mubot report``: the figures of a training run (thesis Figures 5-1 to 5-13) and one
self-contained HTML page with them, the summary and the configuration.

The rollout figures re-simulate, fully recorded, the best rollout of the final episode (what the
thesis plots) from the parameters the run saved; the learning figures read metrics.csv.
"""

from __future__ import annotations

import base64
import html
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import outputs
from ..cpg import CPGRollout, Start, analyze, cpg_rollout
from ..optim import display_name
from ..sim import SimConfig
from ..robot.design import ACTUATOR_DEPTH_M, ACTUATOR_WIDTH_M
from ..train.config import TrainConfig
from ..train.runfiles import RunFiles, open_run
from ..train.verify import flag_line
from . import figures
from .style import plt

__all__ = ["RunRollout", "load_run_rollout", "make_report", "FIGURES"]

FIGURES = (
    "learning_curve.png",
    "parameters.png",
    "cpg_output.png",
    "joint_angles.png",
    "snapshots.png",
    "speed_power.png",
    "trajectory.png",
)
#: a co-designed run's body before and after (with [search] body only)
BODY_FIGURE = "body_outline.png"


@dataclass
class RunRollout:
    cfg: TrainConfig
    params: np.ndarray
    label: str
    rollout: CPGRollout


def load_run_rollout(run_dir: str | Path | RunFiles, which: str = "best-final", record_rate: float = 100.0) -> RunRollout:
    """Re-simulate a run's ``which`` parameters (:meth:`mubot.train.runfiles.RunFiles.parameters`;
    an unfinished run answers from its checkpoint), fully recorded."""
    run = run_dir if isinstance(run_dir, RunFiles) else open_run(run_dir)
    cfg = run.cfg
    p, label = run.parameters(which)
    x = np.array([p[n] for n in cfg.design.names])
    sim = SimConfig(duration=cfg.sim.duration, dt=cfg.sim.dt, record_rate=record_rate)
    robot = cfg.design.robot_of(x, cfg.robot) or cfg.robot  # a co-designed run's rollout swims its own body
    roll = cpg_rollout(robot, cfg.space, cfg.design.cpg_part(x)[None], sim, mode=cfg.mode, control_rate=cfg.control_rate,
                       fluid=cfg.fluid, start=Start(cfg.evaluation.ramp_s))
    return RunRollout(cfg, x, label, roll)


def _zoom(t_end: float, period: float) -> tuple[float, float]:
    span = min(t_end / 4, max(3 * period, 0.5))
    return (t_end - span, t_end)


def _figures(run: RunFiles, rr: RunRollout, zoom: tuple[float, float]) -> dict:
    cfg, rec = rr.cfg, rr.rollout.recording
    opt = display_name(cfg.optimizer_name)
    return {
        "learning_curve.png": figures.learning_curve(run.metrics, title=f"{cfg.name}: {opt} learning (mean ± σ)"),
        "parameters.png": figures.parameter_histories(run.metrics, cfg.design.names, title=f"{cfg.name}: parameter distributions"),
        "cpg_output.png": figures.cpg_figure(rr.rollout.cpg_t, rr.rollout.cpg_voltage[0], True, zoom=zoom,
                                             title=f"{cfg.name}: CPG output, {rr.label}", ylabel="CPG output voltage (V)"),
        "joint_angles.png": figures.joint_angle_figure(rec.t, rec.joint_angles[0], cfg.robot.joints[0].upper, zoom=zoom,
                                                       title=f"{cfg.name}: joint angles, {rr.label}"),
        "snapshots.png": figures.snapshots_figure(rec, 0, every=2.0, title=f"{cfg.name}: {rr.label}"),
        "speed_power.png": figures.speed_power_figure(rec, 0, title=f"{cfg.name}: {rr.label}"),
        "trajectory.png": figures.trajectory_figure(rec, 0, title=f"{cfg.name}: {rr.label}"),
        **_body_figure(cfg, rr),
    }


def _body_figure(cfg: TrainConfig, rr: RunRollout) -> dict:
    """A co-designed run's body outline, before (the base robot) and after (the rollout shown's)."""
    if cfg.design.body is None:
        return {}
    sp = cfg.design.body
    after = rr.rollout.recording.robot
    minimum = (ACTUATOR_WIDTH_M, ACTUATOR_DEPTH_M) if sp.actuator_section else None
    return {BODY_FIGURE: figures.body_outline_figure({f"before: {cfg.robot.name}": cfg.robot, f"after: {rr.label}": after},
                                                     minimum, title=f"{cfg.name}: body outline")}


def _summary(run: RunFiles, rr: RunRollout, stats) -> dict:
    cfg = run.cfg
    m = rr.rollout.recording.metrics(cfg.reward.window(cfg.sim.duration))
    summary = {"run": cfg.name, "episodes": run.episodes, "finished": run.finished, "rollout shown": rr.label,
               "speed of the rollout shown (m/s)": float(m["mean_forward_speed_m_s"][0])}
    if run.finished:
        final = run.final
        summary.update({
            "initial speed (m/s)": final["initial"]["speed_m_s"], "learned speed (m/s)": final["final"]["speed_m_s"],
            "improvement": final.get("improvement"), "best speed seen (m/s)": run.best["fastest_m_s"],
            "learned power per actuator (W)": final["final"]["power_per_actuator_w"],
            "learned lateral speed (m/s)": final["final"]["lateral_speed_m_s"],
        })
        answer = final.get("answer") or {}
        if answer.get("episode") is not None:  # the final mean did not hold at dt/4 (mubot.train.answer)
            fm = answer.get("final_mean", {}).get("speeds_m_s", [None, None])
            summary["answer"] = (f"the {answer['source']}: the final mean swam {fm[0]:.4g} m/s at dt and {fm[1]:.4g} "
                                 f"at dt/4" if None not in fm else answer["source"])
        summary.update(_verification_rows(final.get("verification")))
        if "body" in final["final"]:  # a co-designed run: its learned body and the constraints active there
            summary["learned body"] = final["final"]["body"]
            summary["constraints active at the learned body"] = final["final"].get("constraints", {}).get("active")
            summary["learned cost of transport (J/(kg m))"] = final["final"].get("cost_of_transport_j_per_kg_m")
    else:
        last = {k: float(v[-1]) for k, v in run.metrics.items() if v.size}
        summary.update({"speed of the mean parameters, last episode (m/s)": last.get("mean_params_speed_m_s"),
                        "best speed seen (m/s)": run.checkpoint["best"]["fastest_m_s"]})
    summary["CPG frequency of the rollout shown (Hz)"] = stats.frequency_hz
    summary["phase lags between modules (rad)"] = [None if x is None else round(x, 3) for x in stats.phase_lags_rad]
    return summary


def _verification_rows(block) -> dict:
    """The report's lines of final.json's verification block (none for runs written before it)."""
    if not isinstance(block, dict) or "speeds_m_s" not in block:
        return {}
    v = block["speeds_m_s"]
    rows = {"learned speed at dt/2, dt/4 (m/s)": [v[1], v[2]], "dt_sensitive": bool(block.get("dt_sensitive")),
            "speed spread over perturbed starts (m/s)": block.get("start_spread_m_s"),
            "start_sensitive": bool(block.get("start_sensitive"))}
    line = flag_line(block) if "dt_change" in block and "start_change" in block else None
    if line:
        rows["WARNING"] = f"the learned gait is {line}"
    return rows


def make_report(run_dir: str | Path, out_dir: str | Path | None = None, overwrite: bool = False) -> dict:
    """Write the figures and report.html into ``out_dir`` (default RUN_DIR/report, replaced each
    time; another non-empty directory only with ``overwrite``), all at once: the run's files are
    checked and the figures drawn before anything is written, and an unfinished run is reported
    on the episodes it has."""
    run = open_run(run_dir)
    out = Path(out_dir) if out_dir else run.path / "report"
    overwrite = overwrite or out_dir is None
    outputs.check_target(out, overwrite=overwrite, field="--out", ours=(*FIGURES, BODY_FIGURE, "report.html"))
    rr = load_run_rollout(run)
    stats = analyze(rr.rollout.cpg_t, rr.rollout.cpg_voltage[0], transient=min(2.0, run.cfg.sim.duration / 3))
    period = 1 / stats.frequency_hz if stats.frequency_hz > 0 else 0.5
    figs = _figures(run, rr, _zoom(run.cfg.sim.duration, period))
    summary = _summary(run, rr, stats)
    with outputs.atomic_dir(out, overwrite=overwrite, field="--out", ours=(*FIGURES, BODY_FIGURE, "report.html")) as tmp:
        for name, fig in figs.items():
            figures.save(fig, tmp / name)
        page = _html(run, summary, tmp, (run.path / "config.toml").read_text(encoding="utf-8"), list(figs))
        (tmp / "report.html").write_text(page, encoding="utf-8")
    plt.close("all")
    return {"out": str(out), "files": {n: str(out / n) for n in (*figs, "report.html")}, "summary": summary}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape(json.dumps(v) if isinstance(v, (list, dict)) else str(v))


def _parameter_rows(run: RunFiles) -> str:
    names = run.cfg.design.names
    if run.finished:
        init, fin = run.final["initial"]["parameters"], run.final["final"]["parameters"]
        sigma = run.final["final"].get("sigma", {})
    else:
        init = {n: run.metrics[f"mu_{n}"][0] for n in names}
        fin = {n: run.metrics[f"mu_{n}"][-1] for n in names}
        sigma = {n: run.metrics[f"sigma_{n}"][-1] for n in names}
    return "".join(f"<tr><th>{html.escape(n)}</th><td>{_fmt(init.get(n))}</td><td>{_fmt(fin.get(n))}</td>"
                   f"<td>{_fmt(sigma.get(n) if isinstance(sigma, dict) else None)}</td></tr>" for n in names)


def _html(run: RunFiles, summary: dict, out: Path, config_text: str, names: list[str]) -> str:
    cfg = run.cfg
    imgs = []
    for name in names:
        data = base64.b64encode((out / name).read_bytes()).decode("ascii")
        imgs.append(f'<figure><img alt="{name}" src="data:image/png;base64,{data}"><figcaption>{name}</figcaption></figure>')
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{_fmt(v)}</td></tr>" for k, v in summary.items())
    prow = _parameter_rows(run)
    learned = "learned μ" if run.finished else f"μ after episode {run.episodes}"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>mubot report: {html.escape(cfg.name)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}}
table{{border-collapse:collapse;margin:1em 0}}th,td{{border:1px solid #ccc;padding:.25em .6em;text-align:left}}
img{{max-width:100%}}figure{{margin:1.5em 0}}pre{{background:#f6f6f6;padding:1em;overflow:auto;font-size:.85em}}</style>
</head><body>
<h1>mubot report: {html.escape(cfg.name)}</h1>
<p>{html.escape(cfg.description)}</p>
<h2>Summary</h2><table>{rows}</table>
<h2>Parameters</h2><table><tr><th>parameter</th><th>initial μ</th><th>{learned}</th><th>learned σ</th></tr>{prow}</table>
<h2>Figures</h2>{''.join(imgs)}
<h2>Configuration (config.toml)</h2><pre>{html.escape(config_text)}</pre>
</body></html>
"""
