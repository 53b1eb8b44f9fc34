"""The body's midline, ends and heading from its weighted pixels in tank metres.

The blob's principal axis e (weighted second moments) orders its points by s along e; the
midline is the weighted centroid of each of BINS equal slices of s; an end is the centroid of
the END_SHARE of the weight nearest to it along the end segment, moved out to the tip; the body heading is the direction from the
back end to the front end (for a body of equal segments, like the MUBot's, the tail-to-head chord
is exactly the circular mean of the segments' yaws, :func:`mubot.sim.recording.body_heading`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BodyPose", "body_pose", "BINS", "END_SHARE"]

BINS = 10
END_SHARE = 0.04


@dataclass(frozen=True)
class BodyPose:
    """One frame's body in metres: its ends along the axis (``front`` where e points), the
    midline front to back, the heading (rad) of e and the length along it (m)."""

    front: np.ndarray  # (2,)
    back: np.ndarray  # (2,)
    midline: np.ndarray  # (BINS, 2), front first
    centre: np.ndarray  # (2,) the weighted centroid
    heading: float
    length: float
    axis: np.ndarray  # (2,) unit e

    def flipped(self) -> "BodyPose":
        return BodyPose(self.back, self.front, self.midline[::-1].copy(), self.centre,
                        float(np.angle(-np.exp(1j * self.heading))), self.length, -self.axis)


class _Sorted:
    """Points ordered by a projection s, with their cumulative weight: weighted quantiles and the
    centroids of slices between two of them, from one sort."""

    def __init__(self, p: np.ndarray, s: np.ndarray, w: np.ndarray):
        self.order = np.argsort(s)
        self.s, self.p, self.w = s[self.order], p[self.order], w[self.order]
        self.c = np.cumsum(self.w)

    def rank(self, q: float) -> int:
        return int(min(np.searchsorted(self.c, q * self.c[-1]), len(self.c) - 1))

    def quantile(self, q: float) -> float:
        return float(self.s[self.rank(q)])

    def centroid(self, q0: float, q1: float) -> np.ndarray:
        """The weighted centroid of the points between the weighted quantiles q0 and q1."""
        i, j = self.rank(q0), self.rank(q1) + 1
        return (self.p[i:j] * self.w[i:j, None]).sum(axis=0) / self.w[i:j].sum()


def _end(p: np.ndarray, w: np.ndarray, along: _Sorted, front: bool, length: float) -> np.ndarray:
    """The tip at one end: the centroid of the END_SHARE of the weight beyond a cut across the end
    segment's own direction (from the end's slice towards a slice 13 % in), moved half that share
    of the length out along it (a body of even width)."""
    q = (lambda a, b: (a, b)) if front else (lambda a, b: (1.0 - b, 1.0 - a))
    c = along.centroid(*q(1.0 - END_SHARE, 1.0))
    d = c - along.centroid(*q(0.84, 0.90))
    for _ in range(2):  # cut across the end segment's own direction, then refine that direction
        d = d / (np.linalg.norm(d) or 1.0)
        own = _Sorted(p, (p - c) @ d, w)
        c = own.centroid(1.0 - END_SHARE, 1.0)
        d = c - own.centroid(1.0 - 0.16 * (1.0 - END_SHARE), 1.0 - 0.10 * (1.0 - END_SHARE))
    return c + 0.5 * END_SHARE * length * d / (np.linalg.norm(d) or 1.0)


def body_pose(xy: np.ndarray, w: np.ndarray, prev_axis: np.ndarray | None) -> BodyPose:
    """The pose of points ``xy`` (n, 2) m with weights ``w``; e keeps the sense of ``prev_axis``."""
    m = (xy * w[:, None]).sum(axis=0) / w.sum()
    r = xy - m
    cov = (r * w[:, None]).T @ r / w.sum()
    evals, evecs = np.linalg.eigh(cov)
    e = evecs[:, 1]
    if prev_axis is not None and e @ prev_axis < 0:
        e = -e
    s = r @ e
    n = r @ np.array([-e[1], e[0]])
    along = _Sorted(xy, s, w)
    lo, hi = along.quantile(0.002), along.quantile(0.998)
    edges = np.linspace(lo, hi, BINS + 1)
    k = np.clip(np.searchsorted(edges, s) - 1, 0, BINS - 1)
    ws = np.bincount(k, w, BINS)
    ok = ws > 0
    sm = np.bincount(k, w * s, BINS)[ok] / ws[ok]
    nm = np.bincount(k, w * n, BINS)[ok] / ws[ok]
    mid = m + np.outer(sm, e) + np.outer(nm, [-e[1], e[0]])
    front, back = _end(xy, w, along, True, hi - lo), _end(xy, w, along, False, hi - lo)
    heading = float(np.arctan2(*(front - back)[::-1]))
    return BodyPose(front, back, mid[::-1].copy(), m, heading, float(hi - lo), e)
