"""The flat form of a robot in a fluid that the dynamics consume: per-segment and per-joint
arrays (SI units), and their packed table for the compiled kernel.

:class:`Model` is the one table of the layout: its fields, in order, are the rows of the packed
array (``Model.packed()``, shape (rows, N)); per-joint rows fill the first N − 1 columns. The
kernel addresses a row by name (``row("mass")``), so adding a quantity is a field here, its line
in :func:`build_model`, and its use in the kernel and in the NumPy reference.

:data:`TERMS` lists every term of the dynamics that can be switched on or off, with the settings
that switch it on; the kernel-against-reference test runs each of them, and all together
(``docs/extending.md``, "A fluid term").
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from ..errors import check_keys
from ..robot.model import Robot
from .fluid import FORM_DRAG, Fluid

__all__ = ["Model", "Term", "TERMS", "HYDRO_KEYS", "build_model", "check_hydrodynamics", "model_for", "row"]


class Model(NamedTuple):
    """Per-segment (N,) and per-joint (N − 1,) arrays of a robot in a fluid.

    Segment inertia about its cranial point p_i, in its frame (e_i axial, n_i lateral, ω):
    ``[[m, 0, 0], [0, mvv, mvw], [0, mvw, mww]]`` — the rigid body plus the lateral added mass
    of its slices (the fluid kinetic energy ½ ∫ m_a(s) w(s)² ds, docs/physics.md)."""

    # --- per segment
    length: np.ndarray  # m
    mass: np.ndarray  # rigid mass (kg): the axial inertia (no axial added mass in Lighthill's model)
    mvv: np.ndarray  # lateral: body + added mass (kg)
    mvw: np.ndarray  # lateral–yaw coupling about p_i (kg m)
    mww: np.ndarray  # yaw inertia about p_i, body + added (kg m²)
    ma_cranial: np.ndarray  # added mass per length at s = 0 (kg/m), 0 where the end terms are off
    ma_caudal: np.ndarray  # ... at s = l
    depth0: np.ndarray  # H at s = 0 (m)
    depth_slope: np.ndarray  # dH/ds
    drag_k: np.ndarray  # ½ ρ c_d (kg/m³), 0 when drag is off
    friction_k: np.ndarray  # ½ ρ c_f ∫P ds (kg/m), 0 when friction is off
    form_fwd: np.ndarray  # ½ ρ C A of the form drag while the segment moves forward (u > 0), kg/m
    form_bwd: np.ndarray  # ... backward (u < 0); nonzero on the head and tail segments only
    com: np.ndarray  # body centre-of-mass distance from the cranial end (m)
    body_mass: np.ndarray  # rigid mass (kg), for metrics
    # --- per joint
    lower: np.ndarray  # rad
    upper: np.ndarray
    resistance: np.ndarray  # Ω
    inv_resistance: np.ndarray  # 1/Ω (the kernel multiplies: divisions are slow)
    k0: np.ndarray  # N m/A
    k2: np.ndarray  # N m/(A rad²)
    vmax: np.ndarray  # V
    emf: np.ndarray  # 1.0 with back-EMF, 0.0 without
    stops: np.ndarray  # 1.0 with hard joint stops, 0.0 otherwise
    stiffness: np.ndarray  # N m/rad, passive spring to φ = 0
    damping: np.ndarray  # N m s/rad, passive damper
    stop_k: np.ndarray  # N m/rad, compliant stops' spring past the limit (0: not compliant)
    stop_c: np.ndarray  # N m s/rad, their damper

    @property
    def n_segments(self) -> int:
        return int(self.length.shape[0])

    def packed(self) -> np.ndarray:
        """The (rows, N) float64 array the compiled kernel reads, one row per field."""
        out = np.zeros((len(self._fields), self.n_segments))
        for i, a in enumerate(self):
            a = np.asarray(a, dtype=float)
            out[i, : a.shape[0]] = a
        return out


class Term(NamedTuple):
    """A switchable term of the dynamics and the settings that turn it on: ``fluid`` fields of
    :class:`Fluid`, ``joints`` fields of every joint, ``actuator`` fields of every voice coil and
    ``hydro`` coefficients of the robot's ``[hydrodynamics]`` table (the keys a robot file may
    carry are those the terms name: :data:`HYDRO_KEYS`), with values that make it act (not the
    defaults)."""

    fluid: dict[str, Any] = {}
    joints: dict[str, Any] = {}
    actuator: dict[str, Any] = {}
    hydro: dict[str, float] = {}

    def on(self, robot: Robot, fluid: Fluid) -> tuple[Robot, Fluid]:
        """``robot`` and ``fluid`` with this term switched on."""
        robot = robot.with_joints(dict(self.actuator) or None, **self.joints)
        if self.hydro:
            robot = replace(robot, hydrodynamics=tuple({**dict(robot.hydrodynamics), **self.hydro}.items()))
        return robot, replace(fluid, **self.fluid)


#: every term the kernel and the NumPy reference (``dynamics.py``) compute that a setting turns on
#: or scales, by name (docs/physics.md has each, under its name)
TERMS: dict[str, Term] = {
    "added_mass": Term(fluid={"added_mass": True}, hydro={"c_m": 1.3}),
    "end_terms_body": Term(fluid={"end_terms": "body"}),
    "end_terms_segments": Term(fluid={"end_terms": "segments"}),
    "lateral_drag": Term(fluid={"drag": True}, hydro={"c_d": 2.1}),
    "skin_friction": Term(fluid={"friction": True}, hydro={"c_f": 0.03}),
    "form_drag": Term(fluid={"form_drag": True}, hydro={"form_drag": 1.5}),
    "back_emf": Term(actuator={"back_emf": True}),
    "joint_spring": Term(joints={"stiffness": 2e-3}),
    "joint_damper": Term(joints={"damping": 3e-5}),
    "compliant_stops": Term(joints={"stops": "compliant"}),
}


#: the coefficients a robot's ``[hydrodynamics]`` table may carry (measured for that body, e.g. by
#: ``mubot calibrate``, replacing the fluid's): those a term of TERMS reads, so a new term's
#: coefficient is a robot key once its entry names it
HYDRO_KEYS: tuple[str, ...] = tuple(sorted({key for term in TERMS.values() for key in term.hydro}))


def check_hydrodynamics(robot: Robot) -> None:
    """Refuse a robot whose ``[hydrodynamics]`` table names a coefficient no term reads."""
    check_keys(dict(robot.hydrodynamics), "hydrodynamics", HYDRO_KEYS)


def row(name: str) -> int:
    """The packed-table row of the :class:`Model` field ``name``."""
    return Model._fields.index(name)


def _segment_tables(robot: Robot, fluid: Fluid, c_m: float) -> dict[str, np.ndarray]:
    rho_b = robot.body_density(fluid.density)
    out: dict[str, list[float]] = {k: [] for k in ("l", "m", "c", "J", "A", "B", "C", "ma0", "mal", "h0", "hk", "S")}
    end = c_m * fluid.density * np.pi / 4.0
    for seg in robot.segments:
        m, c, J = seg.mass_properties(rho_b)
        A, B, C = seg.added_mass_moments(fluid.density, c_m) if fluid.added_mass else (0.0, 0.0, 0.0)
        for key, v in (("l", seg.length), ("m", m), ("c", c), ("J", J), ("A", A), ("B", B), ("C", C),
                       ("ma0", end * seg.depth[0] ** 2), ("mal", end * seg.depth[1] ** 2), ("h0", seg.depth[0]),
                       ("hk", (seg.depth[1] - seg.depth[0]) / seg.length), ("S", seg.wetted_area())):
            out[key].append(v)
    return {k: np.asarray(v, dtype=float) for k, v in out.items()}


def build_model(robot: Robot, fluid: Fluid | None = None) -> Model:
    """Flatten ``robot`` in ``fluid`` into a :class:`Model` (NumPy arrays)."""
    fluid = Fluid() if fluid is None else fluid
    if not isinstance(robot, Robot):
        raise TypeError(f"robot: expected a Robot, got {type(robot).__name__}")
    if not isinstance(fluid, Fluid):
        raise TypeError(f"fluid: expected a Fluid, got {type(fluid).__name__}")
    check_hydrodynamics(robot)
    c_m, c_d, c_f = robot.hydro("c_m", fluid.c_m), robot.hydro("c_d", fluid.c_d), robot.hydro("c_f", fluid.c_f)
    t = _segment_tables(robot, fluid, c_m)
    n = robot.n_segments
    cranial_on = np.zeros(n)
    caudal_on = np.zeros(n)
    if fluid.end_terms == "segments":
        cranial_on[:] = caudal_on[:] = 1.0
    elif fluid.end_terms == "body":
        cranial_on[0] = caudal_on[-1] = 1.0
    coils = [j.actuator for j in robot.joints]
    resistance = np.array([c.resistance for c in coils])
    return Model(
        length=t["l"],
        mass=t["m"],
        mvv=t["m"] + t["A"],
        mvw=-t["m"] * t["c"] - t["B"],
        mww=t["J"] + t["m"] * t["c"] ** 2 + t["C"],
        ma_cranial=cranial_on * t["ma0"],
        ma_caudal=caudal_on * t["mal"],
        depth0=t["h0"],
        depth_slope=t["hk"],
        drag_k=np.full(n, 0.5 * fluid.density * c_d if fluid.drag else 0.0),
        friction_k=(0.5 * fluid.density * c_f * t["S"]) if fluid.friction else np.zeros(n),
        **_form_drag(robot, fluid),
        com=t["c"],
        body_mass=t["m"],
        lower=np.array([j.lower for j in robot.joints]),
        upper=np.array([j.upper for j in robot.joints]),
        resistance=resistance,
        inv_resistance=1.0 / resistance,
        k0=np.array([c.k0 for c in coils]),
        k2=np.array([c.k2 for c in coils]),
        vmax=np.array([c.voltage_limit for c in coils]),
        emf=np.array([1.0 if c.back_emf else 0.0 for c in coils]),
        stops=np.array([1.0 if j.stops == "hard" else 0.0 for j in robot.joints]),
        stiffness=np.array([j.stiffness for j in robot.joints]),
        damping=np.array([j.damping for j in robot.joints]),
        stop_k=np.array([j.stop_stiffness if j.stops == "compliant" else 0.0 for j in robot.joints]),
        stop_c=np.array([j.stop_damping if j.stops == "compliant" else 0.0 for j in robot.joints]),
    )


def _form_drag(robot: Robot, fluid: Fluid) -> dict[str, np.ndarray]:
    """½ ρ C A of the head and tail faces for motion forward and backward (fluid.FORM_DRAG): the
    head leads when the body moves forward, the tail when it moves backward."""
    n = robot.n_segments
    fwd, bwd = np.zeros(n), np.zeros(n)
    factor = robot.hydro("form_drag", 1.0 if fluid.form_drag else 0.0)
    if factor > 0.0:
        half = 0.5 * fluid.density * factor
        head_area = max(robot.segments[0].section_area(np.array([0.0, robot.segments[0].length])))
        tail = robot.segments[-1]
        tail_area = max(tail.section_area(np.array([0.0, tail.length])))
        fore_h, base_h = FORM_DRAG[robot.head]
        fore_t, base_t = FORM_DRAG[robot.tail]
        fwd[0] += half * fore_h * head_area
        bwd[0] += half * base_h * head_area
        fwd[-1] += half * base_t * tail_area
        bwd[-1] += half * fore_t * tail_area
    return {"form_fwd": fwd, "form_bwd": bwd}


@lru_cache(maxsize=64)
def model_for(robot: Robot, fluid: Fluid) -> tuple[Model, np.ndarray]:
    """(model, packed table) of ``robot`` in ``fluid``: built once per pair, the last 64 kept
    (robots and fluids are immutable, so their pair is the key)."""
    m = build_model(robot, fluid)
    return m, m.packed()
