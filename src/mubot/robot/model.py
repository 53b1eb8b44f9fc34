"""Robot morphology: a planar chain of rigid segments joined by actuated revolute joints.

Segment i runs from its cranial end (towards the head, s = 0) to its caudal end (s = l_i). Its
cross-section is an ellipse of lateral width W(s) and vertical depth H(s), each linear in s between
the values given at the two ends, so heads and tails can taper. Mass and planar inertia default to
a uniform body of the given density (neutral buoyancy: the fluid's density) filling that volume.

All quantities are SI: metres, kilograms, seconds, radians, volts, ohms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import special

from ..errors import ConfigError, check_bool, check_choice, check_number

__all__ = ["Segment", "Joint", "VoiceCoil", "Robot", "STOP_MODELS", "END_SHAPES", "ellipse_perimeter"]

# Gauss–Legendre nodes on [0, 1]: 8 points integrate polynomials up to degree 15 exactly, which
# covers every moment below (W·H·s², H²·s², ...); the ellipse perimeter is smooth, not polynomial.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_GL_S = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def ellipse_perimeter(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Perimeter of an ellipse with semi-axes ``a`` and ``b`` (m): 4 a E(1 − b²/a²) with a ≥ b and
    E the complete elliptic integral of the second kind."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    big = np.maximum(a, b)
    small = np.minimum(a, b)
    ratio = np.divide(small, big, out=np.zeros_like(big), where=big > 0)
    return 4.0 * big * special.ellipe(1.0 - ratio**2)


@dataclass(frozen=True)
class Segment:
    """One rigid segment. Widths and depths are the full axes of the elliptical section (m)."""

    length: float
    width: tuple[float, float]  # lateral extent at the (cranial, caudal) ends
    depth: tuple[float, float]  # vertical extent at the (cranial, caudal) ends
    mass: float | None = None  # kg; None: density × volume
    inertia: float | None = None  # kg m², about the vertical axis through the centre of mass
    name: str = ""

    def __post_init__(self) -> None:
        where = f"segment {self.name!r}" if self.name else "segment"
        check_number(self.length, f"{where}.length", minimum=0.0, strict_min=True)
        for key in ("width", "depth"):
            pair = getattr(self, key)
            if len(pair) != 2:
                raise ConfigError(f"{where}.{key}: expected [cranial, caudal], got {pair!r}")
            for v in pair:
                check_number(v, f"{where}.{key}", minimum=0.0)
        if max(self.depth) <= 0.0 or max(self.width) <= 0.0:
            raise ConfigError(f"{where}: width and depth must be positive somewhere along the segment")
        if self.mass is not None:
            check_number(self.mass, f"{where}.mass", minimum=0.0, strict_min=True)
        if self.inertia is not None:
            check_number(self.inertia, f"{where}.inertia", minimum=0.0, strict_min=True)

    def _profile(self, s_unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = self.width[0] + (self.width[1] - self.width[0]) * s_unit
        h = self.depth[0] + (self.depth[1] - self.depth[0]) * s_unit
        return w, h

    def section_area(self, s: np.ndarray) -> np.ndarray:
        """Cross-section area π W H / 4 (m²) at distance ``s`` (m) from the cranial end."""
        w, h = self._profile(np.asarray(s) / self.length)
        return math.pi * w * h / 4.0

    def volume(self) -> float:
        """The segment's volume ∫ π W H / 4 ds (m³), by Gauss–Legendre quadrature."""
        w, h = self._profile(_GL_S)
        return float(self.length * np.sum(_GL_W * math.pi * w * h / 4.0))

    def mass_properties(self, density: float) -> tuple[float, float, float]:
        """(mass kg, centre-of-mass distance from the cranial end m, inertia about it kg m²).

        A uniform elliptical slice of semi-axes a = W/2 (lateral) and b = H/2 has, about the
        vertical axis through its centre, the second moment (mass per length) · a²/4; the
        segment's inertia adds the parallel-axis terms of the slices."""
        s = _GL_S * self.length
        w, h = self._profile(_GL_S)
        area = math.pi * w * h / 4.0
        vol = self.volume()
        com = self.length * np.sum(_GL_W * area * s) / vol
        j_uniform = density * self.length * np.sum(_GL_W * area * ((s - com) ** 2 + w**2 / 16.0))
        m_uniform = density * vol
        mass = m_uniform if self.mass is None else float(self.mass)
        if self.inertia is not None:
            inertia = float(self.inertia)
        else:
            # A given mass with no given inertia keeps the uniform body's distribution.
            inertia = float(j_uniform * mass / m_uniform)
        return float(mass), float(com), inertia

    def added_mass_moments(self, density: float, c_m: float) -> tuple[float, float, float]:
        """Lateral added mass per unit length m(s) = c_m ρ π H(s)²/4 (Lighthill), integrated:
        (∫m ds, ∫m s ds, ∫m s² ds) in (kg, kg m, kg m²)."""
        s = _GL_S * self.length
        _, h = self._profile(_GL_S)
        m = c_m * density * math.pi * h**2 / 4.0
        return tuple(float(self.length * np.sum(_GL_W * m * s**p)) for p in (0, 1, 2))  # type: ignore[return-value]

    def wetted_area(self) -> float:
        """Lateral surface ∫ P(s) ds (m²), P the perimeter of the elliptical section (eq. 4.4)."""
        w, h = self._profile(_GL_S)
        return float(self.length * np.sum(_GL_W * ellipse_perimeter(w / 2.0, h / 2.0)))


@dataclass(frozen=True)
class VoiceCoil:
    """The MUBot's voice-coil actuator (eq. 4.7–4.8): torque constant K(φ) = k0 + k2 φ² (N m/A),
    coil resistance R (Ω), current I = (V − φ̇ K(φ))/R, torque τ = K(φ) I, command clipped to
    ±voltage_limit (V)."""

    resistance: float = 90.0
    k0: float = -0.01271
    k2: float = 0.00449
    voltage_limit: float = 15.0
    back_emf: bool = True  # the φ̇ K(φ) term of eq. 4.7 (off only for verification)

    def __post_init__(self) -> None:
        check_number(self.resistance, "actuator.resistance_ohm", minimum=0.0, strict_min=True)
        check_number(self.k0, "actuator.k0_nm_per_a")
        check_number(self.k2, "actuator.k2_nm_per_a_rad2")
        check_number(self.voltage_limit, "actuator.voltage_limit_v", minimum=0.0, strict_min=True)
        check_bool(self.back_emf, "actuator.back_emf")


#: what ends a joint's range: ``hard`` inelastic stops (:mod:`mubot.physics.stops`), ``compliant``
#: stops (a spring and damper past the limit that only push), or ``none`` (a free joint, for
#: verification)
STOP_MODELS = ("hard", "compliant", "none")
#: end shapes of the body, for the form drag of its head and tail faces (``physics.fluid``)
END_SHAPES = ("blunt", "rounded", "pointed")


@dataclass(frozen=True)
class Joint:
    """A revolute joint between two consecutive segments, with its range (rad), the stops that
    end it, its passive compliance and its actuator.

    ``stiffness`` (N m/rad) and ``damping`` (N m s/rad): a torsional spring to φ = 0 and a
    damper, −k φ − c φ̇ on the joint (both 0 by default: the thesis's joints are free between
    their stops). ``stop_stiffness``/``stop_damping``: the compliant stop model's spring and
    damper past the limit; the defaults let the actuator's largest torque (2.1 mN m) press a
    joint about 0.5° into its stop; in mubot-5's free chain the stop is overdamped (damping ratio
    1.4–1.6; 0.67 for one segment against a fixed base: docs/physics.md, "Joint stops")."""

    lower: float
    upper: float
    actuator: VoiceCoil = field(default_factory=VoiceCoil)
    stops: str = "hard"
    stiffness: float = 0.0
    damping: float = 0.0
    stop_stiffness: float = 0.25
    stop_damping: float = 2.5e-3

    def __post_init__(self) -> None:
        check_number(self.lower, "joints.lower_deg", maximum=0.0)
        check_number(self.upper, "joints.upper_deg", minimum=0.0)
        if self.upper - self.lower <= 0.0:
            raise ConfigError("joints: range must have upper > lower")
        check_choice(self.stops, "joints.stops", STOP_MODELS)
        check_number(self.stiffness, "joints.stiffness_nm_per_rad", minimum=0.0)
        check_number(self.damping, "joints.damping_nms_per_rad", minimum=0.0)
        check_number(self.stop_stiffness, "joints.stop_stiffness_nm_per_rad", minimum=0.0, strict_min=True)
        check_number(self.stop_damping, "joints.stop_damping_nms_per_rad", minimum=0.0)


#: Bounds of the bodies the default step (2 ms) integrates (measured, ``mubot simulate --sine
#: 15,8,1.3`` on 5 segments of 32 mm): a segment of 1 mm × 1 mm section (mass + lateral added mass
#: 0.05 g) diverges at the first steps, one of 1.5 mm runs; a body of density 0.01 kg/m³ diverges,
#: one of 0.1 runs. Below these a robot is refused, not simulated into NaN.
MIN_SEGMENT_MASS = 1e-4  # kg: own mass + lateral added mass (c_m = 1, water)
MIN_DENSITY = 1.0  # kg/m³, about air's


@dataclass(frozen=True)
class Robot:
    """A chain of N segments (head first) and N − 1 joints (joint 1 nearest the head)."""

    name: str
    segments: tuple[Segment, ...]
    joints: tuple[Joint, ...]
    density: float | None = None  # body density kg/m³; None: neutrally buoyant in the fluid
    description: str = ""
    head: str = "blunt"  # shape of the head's front face (form drag)
    tail: str = "blunt"  # shape of the tail's end
    hydrodynamics: tuple[tuple[str, float], ...] = ()  # coefficients measured for this body (c_d, c_f, c_m, form_drag)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("name: expected a non-empty string")
        if len(self.segments) < 2:
            raise ConfigError(f"robot {self.name!r}: needs at least 2 segments, got {len(self.segments)}")
        if len(self.joints) != len(self.segments) - 1:
            raise ConfigError(
                f"robot {self.name!r}: needs {len(self.segments) - 1} joints for {len(self.segments)} segments, "
                f"got {len(self.joints)}"
            )
        if self.density is not None:
            check_number(self.density, "body.density_kg_m3", minimum=MIN_DENSITY)
        for seg in self.segments:
            m = seg.mass_properties(self.body_density(1000.0))[0] + seg.added_mass_moments(1000.0, 1.0)[0]
            if m < MIN_SEGMENT_MASS:
                raise ConfigError(f"robot {self.name!r}: {seg.name or 'a segment'} is too small to simulate (mass + added mass "
                                  f"{m * 1e3:.3g} g, at least {MIN_SEGMENT_MASS * 1e3:g} g: make its section wider or deeper)")
        check_choice(self.head, "body.head", END_SHAPES)
        check_choice(self.tail, "body.tail", END_SHAPES)
        # which keys exist is the physics' to say (physics.model.HYDRO_KEYS: those its terms read)
        for key, value in self.hydrodynamics:
            if not isinstance(key, str) or not key:
                raise ConfigError(f"hydrodynamics: expected coefficient names, got {key!r}")
            check_number(value, f"hydrodynamics.{key}", minimum=0.0)

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def length(self) -> float:
        """Body length (m), head tip to tail tip."""
        return float(sum(s.length for s in self.segments))

    def body_density(self, fluid_density: float) -> float:
        return fluid_density if self.density is None else float(self.density)

    def mass(self, fluid_density: float = 1000.0) -> float:
        """Total body mass (kg)."""
        rho = self.body_density(fluid_density)
        return float(sum(s.mass_properties(rho)[0] for s in self.segments))

    def with_joints(self, actuator: dict | None = None, **changes) -> "Robot":
        """The same robot with ``changes`` to every joint (``stops="none"``, ``lower=...``) and
        ``actuator`` changes to every coil (``{"back_emf": False}``)."""
        joints = []
        for j in self.joints:
            coil = replace(j.actuator, **actuator) if actuator else j.actuator
            joints.append(replace(j, actuator=coil, **changes))
        return replace(self, joints=tuple(joints))

    def hydro(self, key: str, default: float) -> float:
        """This body's measured hydrodynamic coefficient ``key`` (``physics.model.HYDRO_KEYS``),
        else ``default``."""
        return float(dict(self.hydrodynamics).get(key, default))

    def joint_limits(self) -> np.ndarray:
        """(N − 1, 2) array of [lower, upper] joint angles (rad)."""
        return np.array([[j.lower, j.upper] for j in self.joints], dtype=float)

    def max_width(self) -> float:
        return float(max(max(s.width) for s in self.segments))

    def max_depth(self) -> float:
        return float(max(max(s.depth) for s in self.segments))
