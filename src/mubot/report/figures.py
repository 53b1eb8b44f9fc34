"""Figures of CPG outputs and rollouts (thesis Figures 2-2, 2-4, 5-3 to 5-13).

Each function draws from plain arrays, returns the figure (so tests can read the plotted data
back from the artists) and writes it when given a path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.patches import Polygon

from .style import joint_label, new_figure, save

__all__ = [
    "cpg_figure", "outputs_axes", "joints_axes", "simulation_figure", "learning_curve", "parameter_histories",
    "group_by_magnitude", "grouped_curves", "joint_angle_figure", "trajectory_figure", "body_polygons", "snapshots_figure", "speed_power_figure",
    "body_outline_figure",
]



def _finish(fig, path):
    """Lay the figure out and, given a path, save it (kept open: callers may draw on it)."""
    fig.tight_layout()
    if path is not None:
        save(fig, path, close=False)
    return fig

def outputs_axes(ax, t: np.ndarray, y: np.ndarray, labels: list[str], ylabel: str, window: tuple[float, float] | None = None):
    """Lines y[:, k] against t on ``ax``, restricted to ``window`` (s) when given."""
    sel = slice(None) if window is None else (t >= window[0]) & (t <= window[1])
    for k in range(y.shape[1]):
        ax.plot(t[sel], y[sel, k], label=labels[k], lw=1.2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if y.shape[1] > 1:
        ax.legend(loc="upper right", fontsize=8, ncol=min(4, y.shape[1]))
    return ax


def joints_axes(ax, t, phi, limit: float | None, window=None):
    """Joint angles (rad) with the joint limits drawn."""
    outputs_axes(ax, t, phi, [joint_label(k) for k in range(phi.shape[1])], "joint angle (rad)", window)
    if limit is not None:
        for s in (1, -1):
            ax.axhline(s * limit, color="k", ls="--", lw=0.8, label="_limit")
    return ax


def cpg_figure(t: np.ndarray, outputs: np.ndarray, modular: bool, path: str | Path | None = None,
               zoom: tuple[float, float] | None = None, title: str = "", ylabel: str | None = None):
    """CPG outputs as Fig. 2-2 (neuron outputs y_i of the original network) or Fig. 2-4 (module
    outputs y_out,k, one per actuator), full and, if ``zoom``, a steady-state section."""
    rows = 2 if zoom else 1
    fig, axes = new_figure(rows, 1, sharex=False)
    labels = [joint_label(k) if modular else f"$y_{k + 1}$" for k in range(outputs.shape[1])]
    ylabel = ylabel or ("module output $y_{out}$" if modular else "neuron output $y$")
    outputs_axes(axes[0, 0], t, outputs, labels, ylabel)
    axes[0, 0].set_title(title or ("Modular Matsuoka CPG output" if modular else "Matsuoka CPG output"))
    if zoom:
        outputs_axes(axes[1, 0], t, outputs, labels, ylabel, window=zoom)
        axes[1, 0].set_title(f"steady state, {zoom[0]:g}–{zoom[1]:g} s")
    return _finish(fig, path)


def simulation_figure(rec, index: int = 0, path: str | Path | None = None, window: tuple[float, float] | None = None):
    """One rollout: joint angles with limits, applied voltages, head speed, actuator power."""
    t = rec.t
    fig, axes = new_figure(4, 1, height=2.3)
    lim = rec.robot.joints[0].upper
    joints_axes(axes[0, 0], t, rec.joint_angles[index], lim)
    axes[0, 0].set_title(f"{rec.robot.name}: rollout {index}")
    if rec.voltage is not None:
        outputs_axes(axes[1, 0], t, rec.voltage[index], [joint_label(k) for k in range(rec.robot.n_joints)], "voltage (V)")
        v = rec.qd[index, :, 0]
        axes[2, 0].plot(t, v, lw=1.0, label="forward $v_x$")
        axes[2, 0].plot(t, rec.qd[index, :, 1], lw=1.0, label="lateral $v_y$")
        axes[2, 0].set_ylabel("head velocity (m/s)")
        axes[2, 0].legend(loc="upper right", fontsize=8)
        axes[2, 0].grid(True, alpha=0.3)
        axes[2, 0].set_xlabel("time (s)")
        outputs_axes(axes[3, 0], t, rec.power[index], [joint_label(k) for k in range(rec.robot.n_joints)], "power $I^2R$ (W)")
    if window is not None:
        for ax in axes[:, 0]:
            ax.axvspan(window[0], window[1], color="0.9", zorder=0)
    return _finish(fig, path)


def learning_curve(metrics: dict[str, np.ndarray], path=None, title: str = "PGPE learning"):
    """Mean rollout reward per episode with its ±σ band (Figures 5-1, 5-5), and where recorded
    the reward of the mean parameters and the best rollout so far."""
    fig, axes = new_figure(1, 1, height=3.5)
    ax = axes[0, 0]
    ep, m, sd = metrics["episode"], metrics["reward_mean"], metrics["reward_std"]
    ax.fill_between(ep, m - sd, m + sd, alpha=0.3, label="mean ± σ over the rollouts")
    ax.plot(ep, m, lw=1.5, label="mean rollout reward")
    # the optimiser's mean itself and the best rollout so far, where the run recorded them: a
    # mean of the samples can lag both (a wide σ explores around a good mean)
    if "mean_params_reward" in metrics and np.isfinite(metrics["mean_params_reward"]).any():
        ax.plot(ep, metrics["mean_params_reward"], lw=1.2, ls="--", label="reward of the mean parameters")
    if "best_so_far_reward" in metrics and np.isfinite(metrics["best_so_far_reward"]).any():
        ax.plot(ep, metrics["best_so_far_reward"], lw=1.0, ls=":", color="k", label="best rollout so far")
    ax.set_xlabel("episode")
    ax.set_ylabel("reward")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _finish(fig, path)


def group_by_magnitude(values: dict[str, float], max_groups: int = 3) -> list[list[str]]:
    """Parameter names grouped by the order of magnitude of their values, largest first: the
    thesis's Figures 5-2 and 5-6 use three panels (u; a and b; τ1, τ2 and w)."""
    names = sorted(values, key=lambda n: -abs(values[n]))
    logs = [np.log10(max(abs(values[n]), 1e-12)) for n in names]
    if len(names) <= 1:
        return [names]
    gaps = np.diff(logs)  # negative: next is smaller
    cuts = sorted(np.argsort(gaps)[: max_groups - 1] + 1) if len(names) > 1 else []
    cuts = [c for c in cuts if gaps[c - 1] < -np.log10(3.0)]  # split only at ≥ 3× drops
    groups, start = [], 0
    for c in cuts:
        groups.append(names[start:c])
        start = c
    groups.append(names[start:])
    return groups


def parameter_histories(metrics: dict[str, np.ndarray], names: list[str], path=None, title: str = "Parameter distributions"):
    """μ ± σ of every parameter per episode, panels grouped by magnitude (Figures 5-2, 5-6)."""
    means = {n: float(np.mean(np.abs(metrics[f"mu_{n}"]))) for n in names}
    groups = group_by_magnitude(means)
    fig, axes = new_figure(len(groups), 1, height=2.6)
    ep = metrics["episode"]
    for ax, group in zip(axes[:, 0], groups):
        for n in group:
            mu, sd = metrics[f"mu_{n}"], metrics[f"sigma_{n}"]
            line = ax.plot(ep, mu, lw=1.3, label=n)[0]
            ax.fill_between(ep, mu - sd, mu + sd, color=line.get_color(), alpha=0.2)
        ax.set_ylabel("value (μ ± σ)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=min(4, len(group)))
    axes[-1, 0].set_xlabel("episode")
    axes[0, 0].set_title(title + " (s for τ1, τ2; others dimensionless)")
    return _finish(fig, path)


def joint_angle_figure(t, phi, limit, path=None, zoom=None, title: str = "Joint angles"):
    """Joint angles, full and a steady-state zoom, with the joint limits (Figures 5-9 to 5-12)."""
    rows = 2 if zoom else 1
    fig, axes = new_figure(rows, 1, sharex=False)
    joints_axes(axes[0, 0], t, phi, limit)
    axes[0, 0].set_title(title)
    if zoom:
        joints_axes(axes[1, 0], t, phi, limit, window=zoom)
        axes[1, 0].set_title(f"section, {zoom[0]:g}–{zoom[1]:g} s")
    return _finish(fig, path)


def body_polygons(points: np.ndarray, robot) -> list[np.ndarray]:
    """Top-view outline of each segment, to scale: its cranial and caudal widths drawn across
    the segment axis. ``points``: (N + 1, 2) segment ends, head tip first."""
    polys = []
    for i, seg in enumerate(robot.segments):
        a, b = points[i], points[i + 1]
        d = a - b
        L = np.hypot(*d)
        nrm = np.array([-d[1], d[0]]) / (L if L > 0 else 1.0)
        w0, w1 = seg.width[0] / 2, seg.width[1] / 2
        polys.append(np.array([a + w0 * nrm, b + w1 * nrm, b - w1 * nrm, a - w0 * nrm]))
    return polys


def snapshots_figure(rec, index: int = 0, every: float = 2.0, path=None, title: str = "Snapshots"):
    """Top view of the body every ``every`` seconds, to scale (Figure 5-13): each snapshot at its
    true x, stacked in y (offset for clarity, true lateral position kept within each row)."""
    pts = rec.segment_points()[index]
    times = np.arange(0.0, rec.t[-1] + 1e-9, every)
    idx = [int(np.argmin(np.abs(rec.t - tt))) for tt in times]
    gap = max(4.0 * rec.robot.max_width(), 2.0 * float(np.ptp(pts[idx][..., 1])) + rec.robot.max_width())
    fig, axes = new_figure(1, 1, width=9.0, height=0.5 + 0.45 * len(idx))
    ax = axes[0, 0]
    cmap = matplotlib.colormaps["viridis"]
    for k, i in enumerate(idx):
        col = cmap(k / max(1, len(idx) - 1))
        off = np.array([0.0, -k * gap])
        for poly in body_polygons(pts[i], rec.robot):
            ax.add_patch(Polygon(poly + off, closed=True, fc=col, ec="k", lw=0.4))
        ax.plot(*(pts[i] + off).T, color="k", lw=0.5)
        ax.annotate(f"t = {rec.t[i]:g} s", (pts[i, -1, 0] + off[0], pts[i, -1, 1] + off[1]), xytext=(-8, 0),
                    textcoords="offset points", ha="right", va="center", fontsize=8)
    ax.set_aspect("equal")
    allx = pts[idx][..., 0]
    L = rec.robot.length
    ax.set_xlim(allx.min() - 0.9 * L, allx.max() + 0.1 * L)
    ax.set_ylim(-(len(idx) - 0.5) * gap + pts[idx][..., 1].min(), 0.5 * gap + pts[idx][..., 1].max())
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m), rows offset")
    ax.set_title(f"{title}: every {every:g} s")
    ax.grid(True, alpha=0.3)
    return _finish(fig, path)


def speed_power_figure(rec, index: int = 0, path=None, smooth: float = 0.5, title: str = "Speed and power"):
    """Head forward speed (raw and a ``smooth``-second moving mean) and actuator power over time."""
    fig, axes = new_figure(2, 1, height=2.6)
    t = rec.t
    v = rec.qd[index, :, 0]
    k = max(1, int(round(smooth * rec.config.record_rate)))
    vm = np.convolve(v, np.ones(k) / k, mode="same")
    axes[0, 0].plot(t, v, lw=0.6, alpha=0.5, label="head forward velocity $v_x$")
    axes[0, 0].plot(t, vm, lw=1.5, label=f"moving mean over {smooth:g} s")
    axes[0, 0].set_ylabel("velocity (m/s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].grid(True, alpha=0.3)
    axes[0, 0].set_title(title)
    P = rec.power[index]
    axes[1, 0].plot(t, P.sum(axis=1), lw=1.0, label="all actuators")
    axes[1, 0].plot(t, P.mean(axis=1), lw=1.0, label="per actuator (mean)")
    axes[1, 0].set_ylabel("power $I^2R$ (W)")
    axes[1, 0].set_xlabel("time (s)")
    axes[1, 0].legend(loc="upper right", fontsize=8)
    axes[1, 0].grid(True, alpha=0.3)
    return _finish(fig, path)


def grouped_curves(lines: dict[str, tuple[np.ndarray, np.ndarray]], path=None, title: str = "", ylabel: str = "reward"):
    """One line per label against the episode (a sweep's learning curves grouped by an axis)."""
    fig, axes = new_figure(1, 1, height=3.5)
    ax = axes[0, 0]
    for label, (x, y) in lines.items():
        ax.plot(x, y, lw=1.4, label=label)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return _finish(fig, path)


def trajectory_figure(rec, index: int = 0, path=None, every: float = 2.0, targets=None, title: str = "Trajectory"):
    """Top view at true positions (turning gaits, heading control, reaching): the head's path,
    the body to scale every ``every`` s, and ``targets`` ((k, 2) m) if given."""
    pts = rec.segment_points()[index]
    fig, axes = new_figure(1, 1, width=6.5, height=5.5)
    ax = axes[0, 0]
    ax.plot(rec.q[index, :, 0], rec.q[index, :, 1], color="#d95f02", lw=1.0, label="head path")
    cmap = matplotlib.colormaps["viridis"]
    times = np.arange(0.0, rec.t[-1] + 1e-9, every)
    for k, tt in enumerate(times):
        i = int(np.argmin(np.abs(rec.t - tt)))
        for poly in body_polygons(pts[i], rec.robot):
            ax.add_patch(Polygon(poly, closed=True, fc=cmap(k / max(1, len(times) - 1)), ec="k", lw=0.3, alpha=0.85))
    if targets is not None:
        tg = np.atleast_2d(targets)
        ax.plot(tg[:, 0], tg[:, 1], "r*", ms=12, label="target")
    ax.plot(*rec.q[index, 0, :2], "ko", ms=4, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{title}: the body every {every:g} s")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _finish(fig, path)


def _outline(robot, key: str) -> tuple[np.ndarray, np.ndarray]:
    """(s, half extent) along a straight body, head tip at s = 0 (m): each segment's ``key``
    (width or depth) linear between its ends."""
    s, h, x = [], [], 0.0
    for seg in robot.segments:
        pair = getattr(seg, key)
        s += [x, x + seg.length]
        h += [pair[0] / 2, pair[1] / 2]
        x += seg.length
    return np.array(s), np.array(h)


def body_outline_figure(bodies: dict[str, object], minimum: tuple[float, float] | None = None, path=None,
                        title: str = "Body outline"):
    """Top view (width) and side view (depth) of straight bodies, to scale, one colour each
    (``bodies``: label → robot), with the joints marked and, given ``minimum`` (width, depth m),
    the actuator section's half extents dashed."""
    fig, axes = new_figure(2, 1, width=8.0, height=3.4)
    for ax, key, label in ((axes[0, 0], "width", "top view: half width (m)"), (axes[1, 0], "depth", "side view: half depth (m)")):
        for k, (name, robot) in enumerate(bodies.items()):
            s, h = _outline(robot, key)
            col = f"C{k}"
            ax.fill_between(s, -h, h, color=col, alpha=0.25, lw=0)
            ax.plot(s, h, color=col, lw=1.2, label=name)
            ax.plot(s, -h, color=col, lw=1.2)
            ax.plot(s[1:-1:2], np.zeros(len(s[1:-1:2])), "o", color=col, ms=3)
        if minimum is not None:
            m = minimum[0 if key == "width" else 1] / 2
            ax.axhline(m, color="k", ls="--", lw=0.7, label="actuator section")
            ax.axhline(-m, color="k", ls="--", lw=0.7)
        ax.set_aspect("equal")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="upper right")
    axes[1, 0].set_xlabel("distance from the head tip (m); dots: joints")
    axes[0, 0].set_title(title)
    return _finish(fig, path)
