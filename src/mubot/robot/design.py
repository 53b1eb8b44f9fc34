"""Bodies as search parameters (co-design, issue 27): a body of a base robot's segment count built
from named values — a taper law of the section along the joints, the head and tail end shapes, a
caudal fin, the segment lengths, the mass and the joints' compliance — under stated physical
constraints, and written as an ordinary robot TOML table (so every designed body is checked by the
rules of a robot file, ``robot_from_dict``, and ``robot_learned.toml`` is that table).

Parameters (the keys of ``[search] body`` in a training configuration; SI units):

  head.width_m, head.depth_m   the section (full axes of its ellipse) at joint 1, the head's actuator end, m
  tail.width_m, tail.depth_m   the section at the last joint, the tail's actuator end, m
  taper.exponent               p of the taper law between them: at joint k of N − 1,
                               X_k = X_head + (X_tail − X_head) ((k − 1)/(N − 2))^p (X: width or depth);
                               each segment's section is linear between its two ends (robot/model.py)
  head.shape, tail.shape       categorical, ``END_SHAPES``: the end's form drag (physics.fluid, Hoerner) and its
                               tip's section, TIP_RATIO × the section at its joint (blunt 1, rounded 0.6,
                               pointed 0.3: eel-tapered's pointed head)
  fin.height_m, fin.length_m   a caudal fin, a thin plate behind the tail: the tail segment lengthened by
                               fin.length_m, its trailing edge FIN_THICKNESS_M wide and fin.height_m deep
                               (no fin at fin.length_m = 0); Lighthill's end term rewards its depth through
                               the tail tip's added mass c_m ρ π H² / 4
  length_m                     the body's length without the fin, m (the segments scaled together)
  segment.ratio                l_{i+1} / l_i, segment lengths in a geometric progression summing to length_m
                               (unset: the base robot's relative lengths)
  mass_scale                   body mass / the neutrally buoyant mass ρ_fluid × volume (mass = "free" only)
  joints.stiffness_nm_per_rad, joints.damping_nms_per_rad   the joints' spring and damper (N m/rad, N m s/rad)

Constraints (``[search] actuator_section``, ``mass``, ``size``):

  actuator_section  every segment end at a joint holds that joint's two magnets and coil (thesis ch. 1,
                    Fig. 1-2), so its section is at least ACTUATOR_WIDTH_M × ACTUATOR_DEPTH_M: mubot-5's
                    22 mm × 30 mm, the segments made "as narrow and shallow as possible" around them
                    (robot/presets/mubot-5.toml; mubot-5-thesis's priors 22 ± 3 mm and 32 ± 6 mm). The tips
                    (nose, tail tip, fin) hold no actuator and may be smaller.
  mass              "neutral": mass = ρ_fluid × volume (the thesis's robot is trimmed to neutral buoyancy);
                    "fixed": the base robot's total mass, spread uniformly over the designed volume;
                    "free": mass_scale × the neutral mass (ballast; the planar model does not see the
                    buoyancy a real robot would need trimmed).
  size              "free" (the default): the length follows length_m and the fin; "length": the total length,
                    fin included, held at the base robot's (the segments before the fin scaled to
                    L_base − fin.length_m); "volume": the volume held at the base robot's (every length, fin
                    included, scaled by V_base / V: a segment's volume is linear in its length). With
                    "length" or "volume", length_m is not searched.

The base robot's ``[[segment]]`` mass and inertia overrides are not carried into a designed body
(its mass follows the constraint); its joints' range and stops, its actuator and its
``[hydrodynamics]`` are.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError, check_bool, check_choice, check_keys, check_number
from .io import robot_from_dict
from .model import END_SHAPES, Robot

__all__ = ["BodySpace", "Body", "body_space_from_dict", "design_table", "CONTINUOUS", "CATEGORICAL",
           "ACTUATOR_WIDTH_M", "ACTUATOR_DEPTH_M", "MASS_CONSTRAINTS", "SIZE_CONSTRAINTS", "SLENDER_FIN_RATIO", "FIN_THICKNESS_M", "TIP_RATIO", "constraints_at",
           "on_bound"]

#: the smallest section of a segment end that holds a joint's magnets and coil (module docstring), m
ACTUATOR_WIDTH_M = 0.022
ACTUATOR_DEPTH_M = 0.030
#: the caudal fin's trailing edge: a plate this wide (m)
FIN_THICKNESS_M = 0.003
#: an end's tip section as a share of the section at its joint, by end shape
TIP_RATIO = {"blunt": 1.0, "rounded": 0.6, "pointed": 0.3}
MASS_CONSTRAINTS = ("neutral", "fixed", "free")
SIZE_CONSTRAINTS = ("free", "length", "volume")
#: continuous parameters: (smallest lower bound, whether it is strict, what it is)
CONTINUOUS = {
    "length_m": (0.0, True, "body length without the fin, m"),
    "segment.ratio": (0.0, True, "ratio of consecutive segment lengths"),
    "head.width_m": (0.0, True, "section width at joint 1, m"),
    "head.depth_m": (0.0, True, "section depth at joint 1, m"),
    "tail.width_m": (0.0, True, "section width at the last joint, m"),
    "tail.depth_m": (0.0, True, "section depth at the last joint, m"),
    "taper.exponent": (0.0, True, "exponent of the taper law"),
    "fin.height_m": (0.0, True, "caudal fin height, m"),
    "fin.length_m": (0.0, False, "caudal fin length, m (0: no fin)"),
    "mass_scale": (0.0, True, "body mass / neutrally buoyant mass"),
    "joints.stiffness_nm_per_rad": (0.0, False, "joint spring, N m/rad"),
    "joints.damping_nms_per_rad": (0.0, False, "joint damper, N m s/rad"),
}
#: categorical parameters and the values they may take
CATEGORICAL = {"head.shape": END_SHAPES, "tail.shape": END_SHAPES}
_NAMES = (*CONTINUOUS, *CATEGORICAL)
_SECTION = {"head.width_m": ACTUATOR_WIDTH_M, "tail.width_m": ACTUATOR_WIDTH_M, "head.depth_m": ACTUATOR_DEPTH_M,
            "tail.depth_m": ACTUATOR_DEPTH_M}


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """``{"tail": {"depth_m": [..]}}`` and ``{"tail.depth_m": [..]}`` alike → dotted keys."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _range(name: str, value: Any) -> tuple[float, float]:
    where = f"search.body.{name}"
    lo_min, strict, what = CONTINUOUS[name]
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where}: expected [lower, upper] ({what}), got {value!r}")
    lo = check_number(value[0], where, minimum=lo_min, strict_min=strict)
    hi = check_number(value[1], where)
    if not lo < hi:
        raise ConfigError(f"{where}: expected [lower, upper] with lower < upper, got {value!r}")
    return lo, hi


def _choices(name: str, value: Any) -> tuple[str, ...]:
    where = f"search.body.{name}"
    allowed = CATEGORICAL[name]
    if not isinstance(value, list) or len(value) < 2 or len(set(map(str, value))) != len(value):
        raise ConfigError(f"{where}: expected a list of at least two different values from {', '.join(allowed)}, got {value!r}")
    return tuple(check_choice(v, where, allowed) for v in value)


@dataclass(frozen=True)
class Body:
    """One designed body: its values by name, its robot table and the Robot (None, with the
    reason, where the rules of a robot file or a constraint refuse it)."""

    values: dict[str, Any]
    table: dict | None
    robot: Robot | None
    reason: str | None = None


@dataclass(frozen=True)
class BodySpace:
    """The body parameters searched (``ranges``: continuous, ``choices``: categorical), the
    constraints, and the base robot (its table and values) that supplies everything else.

    A vector holds the continuous values as they are and each categorical one as a coordinate in
    [0, K], cut into K cells of one choice each (value = choices[min(⌊x⌋, K − 1)]): one encoding
    every optimiser of the registry searches, checkpoints and resumes unchanged."""

    ranges: dict[str, tuple[float, float]]
    choices: dict[str, tuple[str, ...]]
    base_table: dict = field(repr=False)
    base: Robot = field(repr=False)
    actuator_section: bool = True
    mass: str = "neutral"
    fluid_density: float = 1000.0
    size: str = "free"

    @property
    def names(self) -> list[str]:
        return [n for n in _NAMES if n in self.ranges or n in self.choices]

    @property
    def dim(self) -> int:
        return len(self.names)

    def lower(self) -> np.ndarray:
        return np.array([self.ranges[n][0] if n in self.ranges else 0.0 for n in self.names])

    def upper(self) -> np.ndarray:
        return np.array([self.ranges[n][1] if n in self.ranges else float(len(self.choices[n])) for n in self.names])

    def base_values(self) -> dict[str, Any]:
        """The base robot's value of every parameter (the designed body's where unsearched)."""
        r, segs = self.base, self.base.segments
        j = r.joints[0]
        return {"length_m": r.length, "segment.ratio": 1.0, "head.width_m": segs[0].width[1], "head.depth_m": segs[0].depth[1],
                "tail.width_m": segs[-1].width[0], "tail.depth_m": segs[-1].depth[0], "taper.exponent": 1.0,
                "fin.height_m": 0.0, "fin.length_m": 0.0, "mass_scale": r.body_density(self.fluid_density) / self.fluid_density,
                "joints.stiffness_nm_per_rad": j.stiffness, "joints.damping_nms_per_rad": j.damping,
                "head.shape": r.head, "tail.shape": r.tail}

    def defaults(self) -> np.ndarray:
        """The search's start: the base robot's values, inside the box (a categorical one at the
        centre of its cell; the first cell if the base's value is not a choice)."""
        base = self.base_values()
        out = []
        for n in self.names:
            if n in self.ranges:
                out.append(float(np.clip(base[n], *self.ranges[n])))
            else:
                c = self.choices[n]
                out.append((c.index(base[n]) if base[n] in c else 0) + 0.5)
        return np.array(out)

    def sigma(self) -> np.ndarray:
        """A quarter of each coordinate's range (PGPE's initial standard deviations)."""
        return (self.upper() - self.lower()) / 4.0

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        """The body values of one vector (d,), categorical ones as their choice."""
        out: dict[str, Any] = {}
        for n, v in zip(self.names, np.asarray(x, dtype=float)):
            if n in self.ranges:
                out[n] = float(v)
            else:
                c = self.choices[n]
                out[n] = c[min(max(int(math.floor(v)), 0), len(c) - 1)]
        return out

    def body(self, x: np.ndarray) -> Body:
        """The body of one vector: its table and robot, or the reason it is refused."""
        values = self.decode(x)
        try:
            table = design_table(self, values)
            robot = robot_from_dict(copy.deepcopy(table), source=table["name"])
            _check_actuator(self, robot)
        except ConfigError as exc:
            return Body(values, None, None, str(exc))
        return Body(values, table, robot)

    def constraint_table(self) -> dict[str, Any]:
        """The constraints as a ``[search]`` table's keys (``size`` only where it is not "free": the
        configurations of runs before it keep their bytes)."""
        return {"actuator_section": self.actuator_section, "mass": self.mass,
                **({"size": self.size} if self.size != "free" else {})}

    def to_dict(self) -> dict[str, Any]:
        return {**{n: list(self.ranges[n]) for n in self.names if n in self.ranges},
                **{n: list(self.choices[n]) for n in self.names if n in self.choices}}


def _check_actuator(space: BodySpace, robot: Robot) -> None:
    if not space.actuator_section:
        return
    for k in range(robot.n_joints):
        a, b = robot.segments[k], robot.segments[k + 1]
        w, d = min(a.width[1], b.width[0]), min(a.depth[1], b.depth[0])
        if w < ACTUATOR_WIDTH_M - 1e-12 or d < ACTUATOR_DEPTH_M - 1e-12:
            raise ConfigError(f"search.actuator_section: joint {k + 1}'s section {1e3 * w:.4g} × {1e3 * d:.4g} mm is below the "
                              f"actuator's {1e3 * ACTUATOR_WIDTH_M:g} × {1e3 * ACTUATOR_DEPTH_M:g} mm")


def _lengths(space: BodySpace, v: dict[str, Any]) -> list[float]:
    n = space.base.n_segments
    if "segment.ratio" in space.ranges:
        g = np.asarray(v["segment.ratio"], dtype=float) ** np.arange(n)
    else:
        g = np.array([s.length for s in space.base.segments])
    return [float(x) for x in g * (v["length_m"] / g.sum())]


def _joint_sections(v: dict[str, Any], n_joints: int, key: str) -> np.ndarray:
    """The taper law: the section's ``key`` (width_m or depth_m) at each joint, head to tail."""
    a, b = v[f"head.{key}"], v[f"tail.{key}"]
    frac = np.linspace(0.0, 1.0, n_joints) if n_joints > 1 else np.zeros(1)
    return a + (b - a) * frac ** v["taper.exponent"]


def design_table(space: BodySpace, values: dict[str, Any]) -> dict:
    """The robot TOML table of a body: the base robot's values where ``values`` has none."""
    v = {**space.base_values(), **values}
    base = space.base
    n = base.n_segments
    lengths = _lengths(space, v)
    w, d = _joint_sections(v, n - 1, "width_m"), _joint_sections(v, n - 1, "depth_m")
    th, tt = TIP_RATIO[v["head.shape"]], TIP_RATIO[v["tail.shape"]]
    ws = [[w[0] * th, w[0]], *[[w[i], w[i + 1]] for i in range(n - 2)], [w[-1], w[-1] * tt]]
    ds = [[d[0] * th, d[0]], *[[d[i], d[i + 1]] for i in range(n - 2)], [d[-1], d[-1] * tt]]
    if space.size == "length":  # the segments before the fin take what the fin leaves of the base's length
        lengths = [x * (base.length - v["fin.length_m"]) / sum(lengths) for x in lengths]
    if v["fin.length_m"] > 0:
        lengths[-1] += v["fin.length_m"]
        ws[-1][1], ds[-1][1] = FIN_THICKNESS_M, v["fin.height_m"]
    if space.size == "volume":
        scale = base_volume(base) / _volume(ws, ds, lengths)
        lengths = [x * scale for x in lengths]
    body: dict[str, Any] = {"segments": n, "segment_lengths_m": lengths, "head": v["head.shape"], "tail": v["tail.shape"]}
    if space.mass == "fixed":
        body["density_kg_m3"] = base.mass(space.fluid_density) / _volume(ws, ds, lengths)
    elif space.mass == "free":
        body["density_kg_m3"] = v["mass_scale"] * space.fluid_density
    joints = {k: x for k, x in space.base_table.get("joints", {}).items()}
    joints["stiffness_nm_per_rad"] = v["joints.stiffness_nm_per_rad"]
    joints["damping_nms_per_rad"] = v["joints.damping_nms_per_rad"]
    table = {"name": f"{base.name}-designed", "description": f"{base.name} redesigned: " + ", ".join(
        f"{k} = {x:.6g}" if isinstance(x, float) else f"{k} = {x}" for k, x in values.items()), "body": body, "joints": joints}
    for key in ("actuator", "hydrodynamics"):
        if key in space.base_table:
            table[key] = copy.deepcopy(space.base_table[key])
    table["segment"] = [{"index": i, "width_m": [float(a) for a in ws[i]], "depth_m": [float(a) for a in ds[i]]} for i in range(n)]
    return table


def base_volume(robot: Robot) -> float:
    """A robot's volume, m³ (its segments' elliptic sections, robot/model.py)."""
    return float(sum(s.volume() for s in robot.segments))


def _volume(ws: list, ds: list, lengths: list[float]) -> float:
    """∫ π W H / 4 ds of linear W and H per segment (m³): exact (Simpson's rule on a quadratic)."""
    vol = 0.0
    for (w0, w1), (d0, d1), l in zip(ws, ds, lengths):
        vol += math.pi / 4 * l * (w0 * d0 + 4 * (w0 + w1) * (d0 + d1) / 4 + w1 * d1) / 6
    return vol


def constraints_at(space: BodySpace, body: Body, rel: float = 1e-3) -> dict[str, Any]:
    """Which constraints hold with equality at a body: the actuator section (the smallest joint
    section's margin over the actuator's, active within ``rel`` of it) and the mass."""
    out: dict[str, Any] = {"mass": {"kind": space.mass, "active": space.mass != "free"}}
    if body.robot is None:
        return {**out, "refused": body.reason}
    r = body.robot
    out["mass"]["total_kg"] = r.mass(space.fluid_density)
    segs = r.segments
    w = min(min(segs[k].width[1], segs[k + 1].width[0]) for k in range(r.n_joints))
    d = min(min(segs[k].depth[1], segs[k + 1].depth[0]) for k in range(r.n_joints))
    act = {"enabled": space.actuator_section, "min_width_m": ACTUATOR_WIDTH_M, "min_depth_m": ACTUATOR_DEPTH_M,
           "smallest_joint_width_m": w, "smallest_joint_depth_m": d,
           "width_active": bool(space.actuator_section and w <= ACTUATOR_WIDTH_M * (1 + rel)),
           "depth_active": bool(space.actuator_section and d <= ACTUATOR_DEPTH_M * (1 + rel))}
    out["actuator_section"] = act
    out["size"] = {"kind": space.size, "active": space.size != "free", "total_length_m": r.length,
                   "volume_m3": base_volume(r)}
    out["on_bound"] = on_bound(space, body.values)
    out["active"] = [k for k, on in (("actuator_section.width", act["width_active"]), ("actuator_section.depth", act["depth_active"]),
                                     ("mass." + space.mass, out["mass"]["active"]), ("size." + space.size, out["size"]["active"]))
                     if on]
    return out


#: how near a bound (share of the box's width) a value counts as on it
ON_BOUND = 0.005
#: the deepest trailing edge the fluid model is used for, a share of the base body's length: a
#: trailing edge half as deep as the body is long (80 mm on mubot-5's 160 mm) is far outside the
#: slender bodies Lighthill's elongated-body theory is derived for, whose tip term c_m ρ π H²/4
#: rewards the depth without limit (docs/codesign.md, "The fin's bound")
SLENDER_FIN_RATIO = 0.5


def on_bound(space: BodySpace, values: dict[str, Any]) -> dict[str, str]:
    """The continuous body values within ON_BOUND of the box's width of a bound: ``lower`` or
    ``upper``, with ``(actuator section)`` where that bound is the actuator's section (a physical
    constraint, not the box's choice), ``(slender-body limit)`` where it is fin.height_m's upper
    bound at SLENDER_FIN_RATIO of the base body's length (the fluid model's), ``(zero)`` where it is
    a lower bound of 0 that nothing can go below (no fin, no spring), else ``(box)``."""
    out = {}
    slender = SLENDER_FIN_RATIO * space.base.length
    for n, (lo, hi) in space.ranges.items():
        v, tol = values[n], ON_BOUND * (hi - lo)
        side = "lower" if v <= lo + tol else "upper" if v >= hi - tol else None
        if side:
            physical = side == "lower" and space.actuator_section and n in _SECTION and lo == _SECTION[n]
            model = side == "upper" and n == "fin.height_m" and math.isclose(hi, slender, rel_tol=1e-9)
            zero = side == "lower" and lo == 0.0 and not CONTINUOUS[n][1]  # no fin, no spring: nothing smaller exists
            out[n] = side + (" (actuator section)" if physical else " (slender-body limit)" if model
                             else " (zero)" if zero else " (box)")
    return out


def _check_size(size: str, ranges: dict[str, tuple[float, float]], base: Robot) -> None:
    """A held length or volume leaves length_m nothing to search; a fin as long as the held length
    leaves no body."""
    if size != "free" and "length_m" in ranges:
        raise ConfigError(f"search.body.length_m: the size constraint is {size!r} (search.size) and sets the length; "
                          f"length_m is searched only with search.size = \"free\"")
    fin = ranges.get("fin.length_m", (0.0, 0.0))[1]
    if size == "length" and fin >= base.length:
        raise ConfigError(f"search.body.fin.length_m: upper bound {fin:g} m is not below the held total length "
                          f"{base.length:g} m (search.size = \"length\"); allowed: < {base.length:g}")


def body_space_from_dict(search: Any, base_table: dict, base: Robot, fluid_density: float = 1000.0) -> BodySpace | None:
    """The ``[search]`` table of a training configuration (``body``, ``actuator_section``,
    ``mass``) → its BodySpace, or None without ``body``. Bad input is one line naming the field
    and what it allows."""
    if search is None:
        return None
    if not isinstance(search, dict):
        raise ConfigError(f"search: expected a table [search] (body, actuator_section, mass), got {search!r}")
    check_keys(search, "search", ("body", "actuator_section", "mass", "size"))
    if "body" not in search:
        return None
    raw = search["body"]
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"search.body: expected a table of body parameters and their ranges ({', '.join(_NAMES)}), got {raw!r}")
    flat = _flatten(raw)
    for name in flat:
        if name not in _NAMES:
            raise ConfigError(f"search.body: unknown parameter {name!r}; parameters: {', '.join(_NAMES)}")
    act = check_bool(search.get("actuator_section", True), "search.actuator_section")
    mass = check_choice(search.get("mass", "neutral"), "search.mass", MASS_CONSTRAINTS)
    size = check_choice(search.get("size", "free"), "search.size", SIZE_CONSTRAINTS)
    ranges = {n: _range(n, v) for n, v in flat.items() if n in CONTINUOUS}
    choices = {n: _choices(n, v) for n, v in flat.items() if n in CATEGORICAL}
    if "mass_scale" in ranges and mass != "free":
        raise ConfigError(f"search.body.mass_scale: the mass constraint is {mass!r} (search.mass); mass_scale is searched "
                          f"only with search.mass = \"free\"")
    _check_size(size, ranges, base)
    for n, floor in _SECTION.items():
        if act and n in ranges and ranges[n][0] < floor:
            raise ConfigError(f"search.body.{n}: lower bound {ranges[n][0]:g} m is below the actuator section "
                              f"({ACTUATOR_WIDTH_M:g} m wide, {ACTUATOR_DEPTH_M:g} m deep at every joint); allowed: >= {floor:g}, "
                              f"or search.actuator_section = false")
    space = BodySpace(ranges, choices, copy.deepcopy(base_table), base, act, mass, fluid_density, size)
    start = space.body(space.defaults())
    if start.robot is None:
        raise ConfigError(f"search.body: the search's start (the base robot's values) is refused: {start.reason}")
    return space
