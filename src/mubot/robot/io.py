"""Robot descriptions in TOML: loading, procedural generation from a body profile, presets.

A description names the body (segment count, length, cross-section, optionally a piecewise
linear profile of width and depth along the body, so heads and tails can taper), the joints and
the actuator; see ``presets/mubot-5.toml`` for a commented example::

    name = "mubot-5"
    [body]      segments, length_m or segment_lengths_m, width_m and depth_m or [body.profile]
                (s, width_m, depth_m: fractions of the length and the section there), density_kg_m3,
                head and tail = "blunt" | "rounded" | "pointed" (their faces' form drag)
    [joints]    range_deg, or lower_deg and upper_deg; stops = "hard" | "compliant" | "none";
                stiffness_nm_per_rad, damping_nms_per_rad (passive, default 0);
                stop_stiffness_nm_per_rad, stop_damping_nms_per_rad (compliant stops)
    [actuator]  model = "voice-coil", resistance_ohm, k0_nm_per_a, k2_nm_per_a_rad2,
                voltage_limit_v, back_emf
    [hydrodynamics]  c_d, c_f, c_m, form_drag: coefficients measured for this body (mubot
                calibrate writes them); they replace the fluid's
    [[segment]] index, mass_kg, inertia_kg_m2, width_m, depth_m: per-segment overrides

Values a table leaves out take the defaults of :class:`~mubot.robot.model.VoiceCoil`,
:class:`~mubot.robot.model.Joint` and the body defaults below (the MUBot of the thesis).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, check_bool, check_choice, check_int, check_keys, check_number
from ..presets import PresetDir
from .model import Joint, Robot, Segment, VoiceCoil

__all__ = ["PRESETS", "load_robot", "robot_from_dict", "list_presets"]

PRESETS = PresetDir("mubot.robot", "robot")

_TOP_KEYS = ("name", "description", "body", "joints", "actuator", "segment", "hydrodynamics")
#: the thesis's MUBot (ch. 1) and our chosen section (docs/physics.md, "Defaults the thesis does not give")
BODY_DEFAULTS = {"segments": 5, "length_m": 0.16, "width_m": 0.022, "depth_m": 0.030}
_BODY_KEYS = ("segments", "length_m", "segment_lengths_m", "width_m", "depth_m", "density_kg_m3", "profile", "head", "tail")
_PROFILE_KEYS = ("s", "width_m", "depth_m")
#: TOML key of the [joints] table → Joint field (besides the range)
_JOINT_FIELDS = {"stops": "stops", "stiffness_nm_per_rad": "stiffness", "damping_nms_per_rad": "damping",
                 "stop_stiffness_nm_per_rad": "stop_stiffness", "stop_damping_nms_per_rad": "stop_damping"}
_JOINT_KEYS = ("range_deg", "lower_deg", "upper_deg", *_JOINT_FIELDS)
#: the joints' range when a description gives none (ch. 1: ±9.7°)
RANGE_DEG = 9.7
#: TOML key of the [actuator] table → VoiceCoil field
_ACT_FIELDS = {"resistance_ohm": "resistance", "k0_nm_per_a": "k0", "k2_nm_per_a_rad2": "k2",
               "voltage_limit_v": "voltage_limit", "back_emf": "back_emf"}
_SEG_KEYS = ("index", "mass_kg", "inertia_kg_m2", "width_m", "depth_m")


def list_presets() -> list[str]:
    """Names of the robot presets shipped with mubot."""
    return PRESETS.names()


def load_robot(spec: str | Path | Robot | dict[str, Any]) -> Robot:
    """A :class:`Robot` from a preset name, a TOML file path, a parsed table, or a Robot."""
    if isinstance(spec, Robot):
        return spec
    if isinstance(spec, dict):
        return robot_from_dict(spec)
    data, source = PRESETS.read(spec)
    return robot_from_dict(data, source=source)


def _float_list(value: Any, field: str, n: int | None = None) -> list[float]:
    if not isinstance(value, list):
        raise ConfigError(f"{field}: expected a list of numbers, got {value!r}")
    out = [check_number(v, field) for v in value]
    if n is not None and len(out) != n:
        raise ConfigError(f"{field}: expected {n} values, got {len(out)}")
    return out


def _pair(value: Any, field: str) -> tuple[float, float]:
    if isinstance(value, list):
        a, b = _float_list(value, field, 2)
        return (check_number(a, field, minimum=0.0), check_number(b, field, minimum=0.0))
    v = check_number(value, field, minimum=0.0, strict_min=True)
    return (v, v)


def _table(data: dict[str, Any], key: str) -> dict[str, Any]:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise ConfigError(f"{key}: expected a table [{key}], got {t!r}")
    return t


def _lengths(body: dict[str, Any], n: int) -> list[float]:
    """Segment lengths (m) from ``segment_lengths_m`` or an equal split of ``length_m``."""
    if "segment_lengths_m" in body:
        lengths = _float_list(body["segment_lengths_m"], "body.segment_lengths_m", n)
        for v in lengths:
            check_number(v, "body.segment_lengths_m", minimum=0.0, strict_min=True)
        if "length_m" in body and not math.isclose(sum(lengths), float(body["length_m"]), rel_tol=1e-9):
            raise ConfigError("body.length_m: disagrees with the sum of body.segment_lengths_m")
        return lengths
    total = check_number(body.get("length_m", BODY_DEFAULTS["length_m"]), "body.length_m", minimum=0.0, strict_min=True)
    return [total / n] * n


def _sections(body: dict[str, Any], ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Width and depth (m) at each segment end, from a uniform section or [body.profile]."""
    n1 = ends.size
    if "profile" not in body:
        w = check_number(body.get("width_m", BODY_DEFAULTS["width_m"]), "body.width_m", minimum=0.0, strict_min=True)
        d = check_number(body.get("depth_m", BODY_DEFAULTS["depth_m"]), "body.depth_m", minimum=0.0, strict_min=True)
        return np.full(n1, w), np.full(n1, d)
    if "width_m" in body or "depth_m" in body:
        raise ConfigError("body: give either width_m/depth_m or [body.profile], not both")
    prof = body["profile"]
    check_keys(prof, "body.profile", _PROFILE_KEYS)
    for key in _PROFILE_KEYS:
        if key not in prof:
            raise ConfigError(f"body.profile.{key}: missing (give s, width_m and depth_m)")
    s = _float_list(prof["s"], "body.profile.s")
    if len(s) < 2 or s[0] != 0.0 or s[-1] != 1.0 or any(b <= a for a, b in zip(s, s[1:])):
        raise ConfigError("body.profile.s: expected increasing fractions of the body length from 0 to 1")
    pw = _float_list(prof["width_m"], "body.profile.width_m", len(s))
    pd = _float_list(prof["depth_m"], "body.profile.depth_m", len(s))
    for v in pw + pd:
        check_number(v, "body.profile", minimum=0.0)
    frac = ends / ends[-1]
    return np.interp(frac, s, pw), np.interp(frac, s, pd)


def _segments(data: dict[str, Any], body: dict[str, Any]) -> tuple[Segment, ...]:
    """The [body] table and the [[segment]] overrides → the segments, head first."""
    n = check_int(body.get("segments", BODY_DEFAULTS["segments"]), "body.segments", minimum=2, maximum=64)
    lengths = _lengths(body, n)
    ends = np.concatenate([[0.0], np.cumsum(lengths)])
    widths, depths = _sections(body, ends)
    seg_kw: list[dict[str, Any]] = [
        dict(
            length=lengths[i],
            width=(float(widths[i]), float(widths[i + 1])),
            depth=(float(depths[i]), float(depths[i + 1])),
            name="head" if i == 0 else ("tail" if i == n - 1 else f"segment {i + 1}"),
        )
        for i in range(n)
    ]
    overrides = data.get("segment", [])
    if not isinstance(overrides, list):
        raise ConfigError("segment: expected an array of tables [[segment]]")
    for k, ov in enumerate(overrides):
        where = f"segment[{k}]"
        check_keys(ov, where, _SEG_KEYS)
        idx = check_int(ov.get("index"), f"{where}.index", minimum=0, maximum=n - 1)
        if "mass_kg" in ov:
            seg_kw[idx]["mass"] = check_number(ov["mass_kg"], f"{where}.mass_kg", minimum=0.0, strict_min=True)
        if "inertia_kg_m2" in ov:
            seg_kw[idx]["inertia"] = check_number(ov["inertia_kg_m2"], f"{where}.inertia_kg_m2", minimum=0.0, strict_min=True)
        if "width_m" in ov:
            seg_kw[idx]["width"] = _pair(ov["width_m"], f"{where}.width_m")
        if "depth_m" in ov:
            seg_kw[idx]["depth"] = _pair(ov["depth_m"], f"{where}.depth_m")
    return tuple(Segment(**kw) for kw in seg_kw)


def _voice_coil(act: dict[str, Any]) -> VoiceCoil:
    """The [actuator] table; keys left out keep :class:`VoiceCoil`'s defaults."""
    check_keys(act, "actuator", ("model", *_ACT_FIELDS))
    check_choice(act.get("model", "voice-coil"), "actuator.model", ("voice-coil",))
    kw = {}
    for key, name in _ACT_FIELDS.items():
        if key in act:
            kw[name] = check_bool(act[key], f"actuator.{key}") if name == "back_emf" else check_number(act[key], f"actuator.{key}")
    return VoiceCoil(**kw)


def _joint(jt: dict[str, Any], coil: VoiceCoil) -> Joint:
    """The [joints] table (angles in degrees); ``stops`` keeps :class:`Joint`'s default."""
    check_keys(jt, "joints", _JOINT_KEYS)
    rng = check_number(jt.get("range_deg", RANGE_DEG), "joints.range_deg", minimum=0.0, strict_min=True, maximum=90.0)
    lower = check_number(jt.get("lower_deg", -rng), "joints.lower_deg", minimum=-90.0, maximum=0.0, strict_max=True)
    upper = check_number(jt.get("upper_deg", rng), "joints.upper_deg", minimum=0.0, maximum=90.0, strict_min=True)
    kw = {name: (jt[key] if key == "stops" else check_number(jt[key], f"joints.{key}")) for key, name in _JOINT_FIELDS.items()
          if key in jt}
    return Joint(lower=math.radians(lower), upper=math.radians(upper), actuator=coil, **kw)


def robot_from_dict(data: dict[str, Any], source: str = "robot") -> Robot:
    """Build a :class:`Robot` from a parsed TOML table (schema: module docstring)."""
    if not isinstance(data, dict):
        raise ConfigError(f"robot: expected a table, got {data!r}")
    check_keys(data, "", _TOP_KEYS)
    if "body" not in data:
        raise ConfigError("body: missing table [body]")
    body = _table(data, "body")
    check_keys(body, "body", _BODY_KEYS)
    segments = _segments(data, body)
    joint = _joint(_table(data, "joints"), _voice_coil(_table(data, "actuator")))
    density = body.get("density_kg_m3")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        raise ConfigError("description: expected a string")
    name = data.get("name", Path(source).stem)
    hydro = _table(data, "hydrodynamics")  # its keys are checked by the physics (physics.model.HYDRO_KEYS)
    ends = {k: body[k] for k in ("head", "tail") if k in body}
    return Robot(name=name, segments=segments, joints=tuple([joint] * (len(segments) - 1)), density=density, description=desc,
                 hydrodynamics=tuple((k, check_number(v, f"hydrodynamics.{k}", minimum=0.0)) for k, v in hydro.items()), **ends)

