"""The thesis's two Matsuoka networks and the general form both compile to.

* :class:`OriginalNetwork` — eq. 2.1 (Matsuoka 1985): n neurons, non-negative inhibition a_ij,
  adaptation b and τ, tonic inputs s_i.
* :class:`ModularNetwork` — eq. 2.2 (after Wu & Ma 2009): m modules of two mutually inhibiting
  neurons, module output y_out,k = y_{1,k} − y_{2,k}, module-to-module coupling of weight w
  along a chain head → tail plus an optional feedback link from one module into the head
  (Figure 2-3). Three coupling conventions:
  ``thesis``, the matrix of eq. 2.7, where both neurons of module k receive +w y_out of the
  coupled module (a common-mode input: it cannot lock a phase lag);
  ``antisymmetric``, neuron 1 receives +w y_out and neuron 2 −w y_out (it synchronises);
  ``phase-bias``, which locks a chosen lag: each module k−1 drives module k with a copy of its
  output delayed by the phase bias β (below).
* :class:`MatsuokaNetwork` — τ1 ẋ = −x − C y + s + F φ − b x', τ2 ẋ' = −x' + y, V = O y: what
  the compiled controller runs (:mod:`mubot.sim.controllers.matsuoka`).

Times in seconds, inputs and states dimensionless (the output gain turns y_out into volts).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConfigError
from ..sim.controllers import matsuoka
from .analysis import upward_crossings

__all__ = ["MatsuokaNetwork", "OriginalNetwork", "ModularNetwork", "COUPLINGS", "SymmetricStateWarning", "compile_networks",
           "run_alone"]

COUPLINGS = ("thesis", "antisymmetric", "phase-bias")


class SymmetricStateWarning(UserWarning):
    """A module started with identical neurons, which never start oscillating; it was perturbed."""


def _vec(value, n: int, field_name: str, *, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    a = None if isinstance(value, (float, int)) else np.asarray(value, dtype=float)
    if a is None or a.ndim == 0:  # one value for every neuron: checked without NumPy's reductions (a network per rollout)
        lo = float(value if a is None else a)
        finite = math.isfinite(lo)
        a = np.full(n, lo)
    else:
        if a.shape != (n,):
            raise ConfigError(f"{field_name}: expected 1 or {n} values, got {a.size}")
        finite = bool(np.isfinite(a).all())
        lo = a.min() if n and finite and (positive or nonneg) else 0.0
    if n and not finite:
        raise ConfigError(f"{field_name}: non-finite value")
    if positive and n and lo <= 0:
        raise ConfigError(f"{field_name}: must be > 0, got {lo:g}")
    if nonneg and n and lo < 0:
        raise ConfigError(f"{field_name}: must be >= 0 (Matsuoka weights are inhibitory), got {lo:g}")
    return a


@dataclass(frozen=True)
class MatsuokaNetwork:
    """General Matsuoka network (see module docstring); arrays are per neuron."""

    tau1: np.ndarray
    tau2: np.ndarray
    b: np.ndarray
    s: np.ndarray
    C: np.ndarray
    x0: np.ndarray
    xa0: np.ndarray
    F: np.ndarray | None = None  # (n, n_joints) feedback of joint angles into the inputs
    O: np.ndarray | None = None  # (n_joints, n) output matrix, volts per unit of y

    @property
    def n(self) -> int:
        return int(self.tau1.shape[0])

    @property
    def n_outputs(self) -> int:
        return 0 if self.O is None else int(self.O.shape[0])

    def controller_row(self) -> np.ndarray:
        """The packed row of the compiled ``matsuoka`` controller (:mod:`mubot.sim.controllers.matsuoka`)."""
        return matsuoka.pack(self.tau1, self.tau2, self.b, self.s, self.C, self.F, self.O)

    def z0(self) -> np.ndarray:
        return np.concatenate([self.x0, self.xa0]).astype(float)


@dataclass(frozen=True)
class OriginalNetwork:
    """Eq. 2.1: ẋ_i + x_i = −Σ_j a_ij y_j + s_i − b x'_i, τ ẋ'_i + x'_i = y_i, y = max(0, x).

    ``a[i, j]`` is the inhibition of neuron i by neuron j (the equation's convention). Matsuoka's
    own form has a time constant on ẋ as well: ``tau_x`` (1 in the thesis)."""

    a: np.ndarray
    b: float
    tau: float
    s: np.ndarray
    x0: np.ndarray
    xa0: np.ndarray
    tau_x: float = 1.0

    def __post_init__(self) -> None:
        a = np.asarray(self.a, dtype=float)
        n = a.shape[0]
        if a.ndim != 2 or a.shape != (n, n):
            raise ConfigError(f"cpg.a: expected a square inhibition matrix, got shape {a.shape}")
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ConfigError("cpg.a: inhibition weights must be finite and >= 0 (no excitatory connections)")
        if np.any(np.diag(a) != 0):
            raise ConfigError("cpg.a: the diagonal must be 0 (no self-inhibition)")
        for name in ("b",):
            _vec(getattr(self, name), 1, f"cpg.{name}", nonneg=True)
        _vec(self.tau, 1, "cpg.tau", positive=True)
        _vec(self.tau_x, 1, "cpg.tau_x", positive=True)
        _vec(self.s, n, "cpg.s")
        _vec(self.x0, n, "cpg.initial.x")
        _vec(self.xa0, n, "cpg.initial.x_adapt")

    @property
    def n(self) -> int:
        return int(np.asarray(self.a).shape[0])

    def to_matsuoka(self) -> MatsuokaNetwork:
        n = self.n
        return MatsuokaNetwork(
            tau1=np.full(n, float(self.tau_x)),
            tau2=np.full(n, float(self.tau)),
            b=np.full(n, float(self.b)),
            s=_vec(self.s, n, "cpg.s"),
            C=np.asarray(self.a, dtype=float),
            x0=_vec(self.x0, n, "cpg.initial.x"),
            xa0=_vec(self.xa0, n, "cpg.initial.x_adapt"),
        )


@dataclass(frozen=True)
class ModularNetwork:
    """Eq. 2.2 with m modules; per-module arrays (length m) or one value for all modules.

    Neuron order as in eq. 2.5: (x_{1,1}, x_{2,1}, x_{1,2}, x_{2,2}, …). ``coupling_matrix[k, j]``
    is the weight of module j's output in module k's inputs; by default the chain k−1 → k with
    weight w_k, plus module ``feedback_from`` → module 1 with weight w_1 (1-based; 0: none).

    The ``phase-bias`` coupling adds to each module a pair of interneurons q_1, q_2 (Matsuoka
    neurons without adaptation, driven only by excitation from y_1, y_2: an exact low-pass of
    them, τ_q = κ/ω with ω the head module's angular frequency, measured on the module alone)
    after the 2m oscillators. Module k−1 drives module k through its output and its
    interneurons' output, c_y y_out + c_q q_out into neuron 1 and the opposite into neuron 2, with
    c_y = w_k (cos β_k − sin β_k/κ) and c_q = w_k sin β_k (1 + κ²)/κ: at ω that is w_k y_out
    delayed by β_k, so the lag locks at about ψ0 + β (ψ0 ≈ 0.3–0.4 rad, the coupling's own) for
    every initial state. The head is the pacemaker: no tail → head link (a ring would force the
    lags to sum to a multiple of 2π).

    ``amplitude`` (V, per module; None: use ``gain``): the output gains are set so that each
    module's steady peak |V| equals it (measured on the network alone, so exact without joint
    feedback): a smooth wave up to the actuator's limit instead of a saturated one. The network is
    positively homogeneous in its inputs u, so u then only scales what the gain undoes: it is not
    a parameter of the amplitude mode."""

    modules: int
    tau1: np.ndarray | float
    tau2: np.ndarray | float
    b: np.ndarray | float
    a: np.ndarray | float
    u: np.ndarray | float
    w: np.ndarray | float
    x0: np.ndarray
    xa0: np.ndarray
    coupling: str = "thesis"
    chain: bool = True
    feedback_from: int = 0
    gain: np.ndarray | float = 1.0
    feedback_gain: np.ndarray | float = 0.0  # closed loop: +k φ_k into neuron 1, −k φ_k into neuron 2
    coupling_matrix: np.ndarray | None = field(default=None)
    beta: np.ndarray | float = 0.0  # phase-bias: the bias of each module's incoming link (rad)
    amplitude: np.ndarray | float | None = None  # V: steady peak |V| of each module; None: gain
    kappa: float = 1.0  # phase-bias: τ_q ω of the interneurons
    steer: np.ndarray | float = 0.0  # asymmetry of each module's tonic inputs, |steer| < 1 (> 0 turns left)

    def __post_init__(self) -> None:
        m = self.modules
        if not isinstance(m, (int, np.integer)) or m < 1:
            raise ConfigError(f"cpg.modules: expected a positive integer, got {m!r}")
        if self.coupling not in COUPLINGS:
            raise ConfigError(f"cpg.coupling: expected one of {', '.join(COUPLINGS)}; got {self.coupling!r}")
        _vec(self.tau1, m, "cpg.tau1", positive=True)
        _vec(self.tau2, m, "cpg.tau2", positive=True)
        _vec(self.b, m, "cpg.b", nonneg=True)
        _vec(self.a, m, "cpg.a", nonneg=True)
        _vec(self.u, m, "cpg.u")
        _vec(self.w, m, "cpg.w", nonneg=True)
        _vec(self.gain, m, "cpg.gain_v")
        _vec(self.feedback_gain, m, "cpg.feedback_gain")
        _vec(self.beta, m, "cpg.beta")
        if self.amplitude is not None:
            _vec(self.amplitude, m, "cpg.amplitude", nonneg=True)
        _vec(self.kappa, 1, "cpg.kappa", positive=True)
        if np.any(np.abs(_vec(self.steer, m, "cpg.steer")) >= 1.0):
            raise ConfigError(f"cpg.steer: expected -1 < steer < 1 for each module, got {self.steer!r}")
        _vec(self.x0, 2 * m, "cpg.initial.x")
        _vec(self.xa0, 2 * m, "cpg.initial.x_adapt")
        if not (0 <= int(self.feedback_from) <= m):
            raise ConfigError(f"cpg.feedback_from: expected a module 1..{m}, or 0 for none; got {self.feedback_from}")
        if self.coupling == "phase-bias" and (self.feedback_from or self.coupling_matrix is not None or not self.chain):
            raise ConfigError("cpg.feedback_from: the phase-bias coupling is a head → tail chain: set feedback_from = 0, "
                              "chain = true and no coupling_matrix (a ring forces the lags to sum to a multiple of 2π)")
        if self.coupling_matrix is not None:
            W = np.asarray(self.coupling_matrix, dtype=float)
            if W.shape != (m, m) or not np.all(np.isfinite(W)) or np.any(W < 0):
                raise ConfigError(f"cpg.coupling_matrix: expected a {m}x{m} matrix of weights >= 0")

    @property
    def n_neurons(self) -> int:
        """Neurons of the compiled network: 2 per module, and 2 interneurons each for phase-bias."""
        return (4 if self.coupling == "phase-bias" else 2) * self.modules

    def weights(self) -> np.ndarray:
        """The module coupling matrix W (m, m)."""
        m = self.modules
        if self.coupling_matrix is not None:
            return np.asarray(self.coupling_matrix, dtype=float)
        w = _vec(self.w, m, "cpg.w")
        W = np.zeros((m, m))
        if self.chain:
            for k in range(1, m):
                W[k, k - 1] = w[k]
        if self.feedback_from:
            W[0, int(self.feedback_from) - 1] += w[0]
        return W

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(x0, x'0) of the oscillators, with any module whose two neurons start identical
        perturbed (warning)."""
        x0 = _vec(self.x0, 2 * self.modules, "cpg.initial.x").copy()
        xa0 = _vec(self.xa0, 2 * self.modules, "cpg.initial.x_adapt").copy()
        for k in range(self.modules):
            if x0[2 * k] == x0[2 * k + 1] and xa0[2 * k] == xa0[2 * k + 1]:
                warnings.warn(
                    f"cpg.initial: module {k + 1} starts with identical neurons and would never oscillate; "
                    f"x_1 perturbed by +1e-3",
                    SymmetricStateWarning,
                    stacklevel=3,
                )
                x0[2 * k] += 1e-3
        return x0, xa0

    def head_module(self) -> MatsuokaNetwork:
        """The head module alone (two neurons, no input from the others): its frequency is the
        frequency every module of a phase-bias chain locks to."""
        tau1, tau2, b, a, u = (_vec(getattr(self, p), self.modules, f"cpg.{p}")[0] for p in ("tau1", "tau2", "b", "a", "u"))
        x0, xa0 = self.initial_state()
        s = u * steer_factors(_vec(self.steer, self.modules, "cpg.steer")[:1])
        return MatsuokaNetwork(tau1=np.full(2, tau1), tau2=np.full(2, tau2), b=np.full(2, b), s=s,
                               C=np.array([[0.0, a], [a, 0.0]]), x0=x0[:2], xa0=xa0[:2], F=np.zeros((2, 1)),
                               O=np.array([[1.0, -1.0]]))

    def to_matsuoka(self) -> MatsuokaNetwork:
        """The general form (:func:`compile_networks` of this network alone: what the phase-bias
        coupling and the amplitude mode measure is measured on it)."""
        return compile_networks([self])[0]

    def general_form(self, omega: float | None = None, gains: np.ndarray | None = None) -> MatsuokaNetwork:
        """The general form assembled with ``omega`` (rad/s), the frequency that places the
        phase-bias interneurons, and ``gains`` (V per unit y_out), the amplitude mode's gains:
        what :func:`compile_networks` measures (it calls this; this calls nothing back)."""
        if (self.coupling == "phase-bias" and omega is None) or (self.amplitude is not None and gains is None):
            raise ValueError("general_form: the phase-bias coupling needs omega and the amplitude mode gains "
                             "(compile_networks measures them)")
        m = self.modules
        n = self.n_neurons
        tau1, tau2, b, a, u, g, fb, beta = (_vec(v, m, f"cpg.{p}") for p, v in (
            ("tau1", self.tau1), ("tau2", self.tau2), ("b", self.b), ("a", self.a), ("u", self.u),
            ("gain_v", self.gain if gains is None else gains), ("feedback_gain", self.feedback_gain), ("beta", self.beta)))
        sigma = {"thesis": 1.0, "antisymmetric": -1.0, "phase-bias": -1.0}[self.coupling]
        W = self.weights()
        C = np.zeros((n, n))
        F = np.zeros((n, m))
        O = np.zeros((m, n))
        tau1 = np.concatenate([np.repeat(tau1, 2), np.zeros(n - 2 * m)])
        tau2 = np.concatenate([np.repeat(tau2, 2), np.zeros(n - 2 * m)])
        bb = np.concatenate([np.repeat(b, 2), np.zeros(n - 2 * m)])
        s = np.concatenate([np.repeat(u, 2) * steer_factors(_vec(self.steer, m, "cpg.steer")), np.zeros(n - 2 * m)])
        for k in range(m):
            i1, i2 = 2 * k, 2 * k + 1
            C[i1, i2] = a[k]
            C[i2, i1] = a[k]
            for j in range(m):
                if W[k, j]:
                    cy = W[k, j] if self.coupling != "phase-bias" else W[k, j] * (np.cos(beta[k]) - np.sin(beta[k]) / self.kappa)
                    _drive(C, i1, i2, 2 * j, 2 * j + 1, cy, sigma)
                    if self.coupling == "phase-bias":
                        q = 2 * m + 2 * j
                        _drive(C, i1, i2, q, q + 1, W[k, j] * np.sin(beta[k]) * (1 + self.kappa**2) / self.kappa, sigma)
            F[i1, k] = fb[k]
            F[i2, k] = -fb[k]
            O[k, i1] = g[k]
            O[k, i2] = -g[k]
        if self.coupling == "phase-bias":
            tq = self.kappa / omega
            for k in range(m):  # interneurons, excited by their own module's neurons (C holds inhibition)
                q1, q2 = 2 * m + 2 * k, 2 * m + 2 * k + 1
                C[q1, 2 * k] = C[q2, 2 * k + 1] = -1.0
                tau1[[q1, q2]] = tau2[[q1, q2]] = tq
        x0, xa0 = self.initial_state()
        pad = np.zeros(n - 2 * m)
        return MatsuokaNetwork(tau1=tau1, tau2=tau2, b=bb, s=s, C=C, x0=np.concatenate([x0, pad]),
                               xa0=np.concatenate([xa0, pad]), F=F, O=O)

    def with_values(self, **values) -> "ModularNetwork":
        return replace(self, **values)


#: which neuron of a module a positive steer strengthens: the one whose output bends the joints
#: so that the body turns to its left (counter-clockwise seen from above); tests/test_steering.py
STEER_SIGN = 1.0


def steer_factors(steer: np.ndarray) -> np.ndarray:
    """Per-neuron factors on the tonic input u of each module, (1 + σ steer_k, 1 − σ steer_k) in
    eq. 2.5 order: a steady asymmetry between a module's two neurons shifts its oscillation to
    one side, the offset AmphiBot steers by (Crespi & Ijspeert 2008)."""
    st = STEER_SIGN * np.asarray(steer, dtype=float)
    return np.stack([1.0 + st, 1.0 - st], axis=1).ravel()


def _drive(C: np.ndarray, i1: int, i2: int, j1: int, j2: int, weight: float, sigma: float) -> None:
    """+weight (y_j1 − y_j2) into neuron i1 and +sigma·weight (y_j1 − y_j2) into neuron i2 (C holds
    inhibition, hence the signs)."""
    C[i1, j1] -= weight
    C[i1, j2] += weight
    C[i2, j1] -= sigma * weight
    C[i2, j2] += sigma * weight


def run_alone(nets: list[MatsuokaNetwork], duration: float, dt: float, record_every: int) -> tuple[np.ndarray, np.ndarray]:
    """(z (B, T, 2n), V (B, T, n_outputs)) of networks of one size integrated alone (no body,
    φ = 0) from their initial states, recorded every ``record_every`` steps of ``dt`` s."""
    rows = np.stack([g.controller_row() for g in nets])
    z0 = np.stack([g.z0() for g in nets])
    n_rec = int(round(duration / dt)) // record_every
    out_z = np.zeros((len(nets), n_rec + 1, z0.shape[1]))
    out_v = np.zeros((len(nets), n_rec + 1, nets[0].n_outputs))
    matsuoka.integrate_network(rows, z0, dt, n_rec, record_every, out_z, out_v)
    return out_z, out_v


def _head_omegas(nets: list[ModularNetwork]) -> np.ndarray:
    """Angular frequency (rad/s) of each network's head module alone: the median period of its
    output's upward crossings over the second half of 40 τ2 + 40 τ1 + 1 s (Matsuoka's closed-form
    estimate is up to 10× off for relaxation-type modules). A module that does not oscillate gets
    its closed-form estimate."""
    heads = [n.head_module() for n in nets]
    tau1 = np.array([h.tau1[0] for h in heads])
    tau2 = np.array([h.tau2[0] for h in heads])
    out = np.empty(len(nets))
    # each network's own step and length: what a network compiles to never depends on the
    # other networks of its batch (a training's best rollout re-simulated alone is bit for bit)
    settings = [(float(min(tau1[i] / 10.0, 1e-3)), float(40 * tau2[i] + 40 * tau1[i] + 1.0)) for i in range(len(nets))]
    for (dt, T), group in _groups(settings).items():
        _, V = run_alone([heads[i] for i in group], T, dt, 1)
        t = np.arange(V.shape[1]) * dt
        late = t >= T / 2
        for k, i in enumerate(group):
            out[i] = _head_omega(heads[i], t[late], V[k, late, 0], tau1[i], tau2[i])
    return out


def _head_omega(h: MatsuokaNetwork, t: np.ndarray, y: np.ndarray, tau1: float, tau2: float) -> float:
    """Angular frequency (rad/s) of a head module's output y(t) alone (see :func:`_head_omegas`)."""
    c = upward_crossings(t, y, float(np.mean(y)))
    if len(c) >= 3 and np.ptp(y) > 1e-9:
        return 2 * np.pi / float(np.median(np.diff(c)))
    a, b = h.C[0, 1], h.b[0]  # Matsuoka (2011)'s estimate of a half-centre's frequency
    return float(np.sqrt(max(((tau1 + tau2) * b - tau1 * a) / (tau1 * a), 1e-9)) / tau2)


def _groups(keys: list) -> dict:
    """Indices of equal keys, grouped: networks that share their integration settings run as one
    batch (each network's numbers are the same alone or in it)."""
    groups: dict = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    return groups


#: amplitude mode: the network alone is run this long (s) and its peaks taken over the last part
AMPLITUDE_RUN = (11.0, 8.0)


def _amplitude_gains(nets: list[ModularNetwork], general: list[MatsuokaNetwork]) -> list[np.ndarray]:
    """Per-module gains (V per unit y_out) that make each module's steady peak |V| its amplitude:
    the networks alone with unit gains for 11 s (RK4 at ≤ 2 ms, each at its own step), peaks over 8–11 s."""
    T, t0 = AMPLITUDE_RUN
    peak: list = [None] * len(general)
    for dt, group in _groups([float(min(2e-3, g.tau1.min() / 2.5)) for g in general]).items():
        every = max(1, int(round(0.001 / dt)))
        _, V = run_alone([general[i] for i in group], T, dt, every)
        t = np.arange(V.shape[1]) * dt * every
        for k, i in enumerate(group):
            peak[i] = np.abs(V[k, t >= t0]).max(axis=0)  # (m,), with unit gains
    amp = [_vec(n.amplitude, n.modules, "cpg.amplitude") for n in nets]
    return [np.where(p > 1e-12, a / np.maximum(p, 1e-12), 0.0) for a, p in zip(amp, peak)]


def compile_networks(nets: list) -> list[MatsuokaNetwork]:
    """The general form of each network (:meth:`ModularNetwork.general_form`), with what the
    phase-bias coupling and the amplitude mode measure on the networks alone done in batches of
    networks that share their integration settings: a network compiles to the same row alone or
    in any batch."""
    out: list = [n if isinstance(n, MatsuokaNetwork) else None for n in nets]
    todo = [i for i, n in enumerate(nets) if out[i] is None]
    plain = [i for i in todo if not (isinstance(nets[i], ModularNetwork) and (nets[i].coupling == "phase-bias"
                                                                             or nets[i].amplitude is not None))]
    for i in plain:
        out[i] = nets[i].to_matsuoka() if isinstance(nets[i], OriginalNetwork) else nets[i].general_form()
    special = [i for i in todo if i not in plain]
    if special:
        mods = [nets[i] for i in special]
        bias = [k for k, n in enumerate(mods) if n.coupling == "phase-bias"]
        omegas = np.full(len(mods), np.nan)
        if bias:
            omegas[bias] = _head_omegas([mods[k] for k in bias])
        unit = [n.general_form(omega=None if np.isnan(om) else float(om),
                               gains=np.ones(n.modules) if n.amplitude is not None else None)
                for n, om in zip(mods, omegas)]
        for group in _by_shape(unit):
            amp = [k for k in group if mods[k].amplitude is not None]
            gains = _amplitude_gains([mods[k] for k in amp], [unit[k] for k in amp]) if amp else []
            for k, g in zip(amp, gains):
                unit[k] = mods[k].general_form(omega=None if np.isnan(omegas[k]) else float(omegas[k]), gains=g)
        for i, g in zip(special, unit):
            out[i] = g
    return out


def _by_shape(nets: list[MatsuokaNetwork]) -> list[list[int]]:
    groups: dict[tuple[int, int], list[int]] = {}
    for k, g in enumerate(nets):
        groups.setdefault((g.n, g.n_outputs), []).append(k)
    return list(groups.values())
