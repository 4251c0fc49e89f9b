"""The trigger-rule protocol: what every self-triggered rule declares.

A rule is a small frozen strategy (a :class:`~optform.comm.SampledModel`, so it
goes straight into ``Scenario(communication=...)``). It owns

* its constants (``sigma``, ``a``, ...), its dead band ``epsilon`` and its
  :class:`Clamp`;
* who takes part in an event, as data read by the engine (never by name):
  ``neighbours_upload`` (neighbours surface and upload too),
  ``neighbours_update`` (neighbours listen and recompute their control),
  ``reschedule_neighbours`` (vehicles next to an updated one recompute their next
  time, because their prediction changed), ``control_from_broadcast`` (the
  control uses the neighbours' last *broadcast* states, as in DFJ, instead of
  the hub's extrapolated records, [P] eq 24);
* its next-time computation: a compiled per-vehicle kernel (``kernel``) that
  both event loops call, with its per-vehicle and global constants
  (:meth:`TriggerRule.prepare`);
* the guarantee it claims (:meth:`TriggerRule.guarantee`: the Lyapunov function,
  the claim, the assumptions, the source) and the analytic conditions of that
  guarantee (:meth:`TriggerRule.conditions`: each with value, bound and source),
  which :func:`optform.analysis.certify_trigger` reads instead of re-deriving.

Notation used by every rule, per vehicle ``i`` and axis: ``e = x - x_f`` the
formation error, ``M`` the law's closed-loop matrix (``e' = -K M e``; ``L`` in
consensus, ``L + A0`` for the displacement law), ``z_i = sum_j M_ij e_j``,
``r_i = sum_j |M_ij|`` (``2 n_i`` in unweighted consensus), ``zhat_i`` the value of
``z_i`` a vehicle computed its held control from, ``u_i = x_f' - K zhat_i``.

Dead band (``epsilon >= 0``, one mechanism for every rule): a vehicle that
broadcasts with ``|zhat_i| <= epsilon`` applies no correction (it holds the
formation's velocity: *idle*) and wakes, with a broadcast, at the first time its
``|z_i|`` may exceed ``DEADBAND_HYSTERESIS * epsilon`` by the rule's own knowledge.
An idle vehicle adds nothing to ``V'``, so every "V never increases" claim
survives the dead band; the claim then adds a practical ball (every idle vehicle
has ``|z_i| <= 2 epsilon``) and a converged fleet stops surfacing.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..._validation import check_nonnegative, check_probability_open, describe
from ...errors import InvalidParameterError
from .._models import SampledModel, Schedule
from ._clamp import CLAMP_BREAK, CLAMP_MAX, CLAMP_MIN, CLAMP_NONE, Clamp
from ._kernels import DEADBAND_HYSTERESIS, schedule_many

__all__ = ["TriggerRule", "Guarantee", "GuaranteePart", "PART_KINDS", "Condition", "LoopData",
           "RuleData", "QuadraticCondition", "DEADBAND_HYSTERESIS"]

#: the kinds of part a guarantee may have, in the order the audits report them
PART_KINDS = ("monotone", "ball", "min_interval")


@dataclass(frozen=True)
class Condition:
    """One analytic condition of a rule's guarantee.

    ``holds`` is True/False when it can be decided from the data, None for an
    informational line; ``value`` and ``bound`` are the numbers compared (the
    worst vehicle), ``relation`` how (``value relation bound`` must hold).
    """

    name: str
    holds: bool | None
    value: float | None = None
    bound: float | None = None
    relation: str = "<"
    source: str = ""
    detail: str = ""
    vehicle: int | None = None

    def to_dict(self) -> dict:
        return {"name": self.name, "holds": self.holds, "value": self.value,
                "bound": self.bound, "relation": self.relation, "source": self.source,
                "detail": self.detail, "vehicle": self.vehicle}


@dataclass(frozen=True)
class GuaranteePart:
    """One claim of a rule's guarantee, audited on every run and certified on its own.

    Attributes
    ----------
    kind : {"monotone", "ball", "min_interval"}
        ``"monotone"``: the Lyapunov function (``V`` or ``W``) does not increase (with a
        dead band: as stated, e.g. outside a ball); audited at every event with the
        allowance :meth:`TriggerRule.monotone_slack`. ``"ball"``: while vehicle ``i`` is
        idle, ``|z_i(t)| <= radius_i`` (:meth:`TriggerRule.ball_radius`).
        ``"min_interval"``: every interval between two broadcasts of vehicle ``i`` that
        the rule chose is at least the bound of :meth:`TriggerRule.minimum_interval` (and
        :meth:`TriggerRule.minimum_travel`).
    statement : str
        The exact words of the claim.
    proven : bool
        Whether a proof backs this part (a part can be proven while another is not).
    source : str
    assumptions : tuple of str
    """

    kind: str
    statement: str
    proven: bool
    source: str = ""
    assumptions: tuple = ()

    def __post_init__(self):
        if self.kind not in PART_KINDS:
            raise InvalidParameterError(
                f"kind={describe(self.kind)} is invalid: expected one of {', '.join(PART_KINDS)}")
        object.__setattr__(self, "assumptions", tuple(self.assumptions))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "statement": self.statement, "proven": self.proven,
                "source": self.source, "assumptions": list(self.assumptions)}


@dataclass(frozen=True)
class Guarantee:
    """What a rule claims, proven where ``proven`` is True.

    Attributes
    ----------
    claim : str
        What the rule (or its source) claims: ``"V non-increasing"``,
        ``"W non-increasing"`` (dynamic rules: ``W = V + sum_i eta_i``), or the same
        followed by ``" outside the ball"`` with a dead band. ``proven`` says whether a
        proof backs it (the paper's rule claims it without one).
    lyapunov : str
        The function, e.g. ``"V = 1/2 sum_axes e^T M e"``.
    assumptions : tuple of str
    source : str
        Citation of the proof (or of its absence).
    ball : str or None
        With a dead band: the practical set the fleet is driven into.
    min_interval : str or None
        A proven minimum inter-event time, if any.
    proven : bool
        Whether the monotone claim is proven.
    parts : tuple of GuaranteePart
        Every claim, one part each (:class:`GuaranteePart`). Left empty, they are
        derived from the fields above (``claim`` the monotone part, ``ball`` and
        ``min_interval`` their parts, each with ``proven``, ``source`` and
        ``assumptions``).
    """

    claim: str
    lyapunov: str
    assumptions: tuple = ()
    source: str = ""
    ball: str | None = None
    min_interval: str | None = None
    proven: bool = False
    parts: tuple = ()

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts:
            parts = tuple(GuaranteePart(kind, text, bool(self.proven), self.source,
                                        tuple(self.assumptions))
                          for kind, text in (("monotone", f"{self.claim} ({self.lyapunov})"),
                                             ("ball", self.ball),
                                             ("min_interval", self.min_interval)) if text)
        kinds = [p.kind for p in parts]
        for p in parts:
            if not isinstance(p, GuaranteePart):
                raise InvalidParameterError(
                    f"parts holds {describe(p)}: expected optform.comm.GuaranteePart")
        if len(set(kinds)) != len(kinds):
            raise InvalidParameterError(f"parts={kinds}: expected each kind once")
        object.__setattr__(self, "parts", tuple(sorted(parts, key=lambda p: PART_KINDS.index(p.kind))))

    def part(self, kind: str) -> GuaranteePart | None:
        """The part of ``kind`` (None if the rule does not claim it)."""
        return next((p for p in self.parts if p.kind == kind), None)

    @property
    def kinds(self) -> tuple:
        """The kinds of the parts, in :data:`PART_KINDS` order."""
        return tuple(p.kind for p in self.parts)

    def to_dict(self) -> dict:
        return {"claim": self.claim, "lyapunov": self.lyapunov,
                "assumptions": list(self.assumptions), "source": self.source,
                "ball": self.ball, "min_interval": self.min_interval, "proven": self.proven,
                "parts": [p.to_dict() for p in self.parts]}


@dataclass(frozen=True, eq=False)
class QuadraticCondition:
    """The quadratic inequality a rule keeps for every vehicle between its events, per
    axis, when the assumptions of its guarantee hold (read by
    :func:`optform.analysis.trigger_lmi` for an S-procedure rate certificate).

    With ``z = M e`` and ``w`` the rule's sampling error, the closed loop is
    ``e' = -K (M e + F w)`` and vehicle ``i`` keeps
    ``q[i, 0] z_i^2 + 2 q[i, 1] z_i w_i + q[i, 2] w_i^2 <= 0``.

    Attributes
    ----------
    feedback : {"state", "correction"}
        ``"state"``: ``w = xhat - x`` (broadcast states), ``F = M``;
        ``"correction"``: ``w = zhat - z`` (held corrections), ``F = I``.
    q : (N, 3) ndarray
    source : str
    """

    feedback: str
    q: np.ndarray
    source: str = ""


@dataclass(frozen=True, eq=False)
class LoopData:
    """The closed-loop data a rule's constants and conditions depend on.

    Parameters
    ----------
    matrices : sequence of (N, N) sparse or dense arrays
        ``M`` per axis (``e' = -K M e``).
    gain : float
        ``K``.
    """

    matrices: tuple
    gain: float

    def __post_init__(self):
        object.__setattr__(self, "matrices", tuple(sp.csr_array(m) for m in self.matrices))

    @classmethod
    def from_state(cls, state) -> LoopData:
        """The closed loop of an engine state (built once per state, then cached on it)."""
        cached = state.__dict__.get("_loop_data")
        if cached is None:
            cached = state.__dict__["_loop_data"] = cls(tuple(state.matrices), state.gain)
        return cached

    @property
    def n(self) -> int:
        return self.matrices[0].shape[0]

    @cached_property
    def abs_max(self) -> sp.csr_array:
        """Elementwise ``max_axes |M_ij|``."""
        out = abs(self.matrices[0])
        for m in self.matrices[1:]:
            out = out.maximum(abs(m))
        return sp.csr_array(out)

    @cached_property
    def diag(self) -> np.ndarray:
        """``M_ii`` (largest over axes), ``(N,)``."""
        return np.asarray(self.abs_max.diagonal(), dtype=float)

    @cached_property
    def row_sum(self) -> np.ndarray:
        """``r_i = sum_j |M_ij|`` (largest over axes), ``(N,)``."""
        return np.asarray(self.abs_max.sum(axis=1), dtype=float).ravel()

    @cached_property
    def neighbours(self) -> np.ndarray:
        """``n_i``: off-diagonal nonzeros of ``M`` per row, ``(N,)``."""
        a = self.abs_max.tocoo()
        off = a.row != a.col
        return np.bincount(a.row[off], minlength=self.n).astype(float)

    @cached_property
    def symmetric(self) -> bool:
        """Whether every axis matrix is symmetric (needed by the Lyapunov proofs)."""
        for m in self.matrices:
            d = m - m.T
            if d.nnz and abs(d).max() > 1e-12 * max(abs(m).max(), 1e-300):
                return False
        return True

    def cross_sum(self, a: np.ndarray) -> np.ndarray:
        """``s_i = M_ii a_i + sum_{j != i} |M_ij| a_j`` (the ``z_i^2`` weight of the
        Young split with vehicle ``j``'s constant on the ``z_i e_j`` terms)."""
        return np.asarray(self.abs_max @ a, dtype=float).ravel()


@dataclass(frozen=True)
class RuleData:
    """Constants of a rule for one run: ``vp (N, P)`` per vehicle (column 0 is the
    dead band ``epsilon_i``), ``gp (G,)`` global (``gp[0]`` is reserved for the current
    ``V(t)``, which the loops write for rules with ``needs_lyapunov``), and the width
    ``extra`` of the rule's per-vehicle state in the engine."""

    vp: np.ndarray
    gp: np.ndarray
    extra: int = 0


def _as_per_vehicle(name: str, value, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise InvalidParameterError(
            f"{name} has {arr.size} values: expected one value or one per vehicle ({n})")
    return arr


@dataclass(frozen=True)
class TriggerRule(SampledModel):
    """Base of every self-triggered rule (see the module docstring).

    Parameters
    ----------
    sigma : float in (0, 1)
        Trigger margin.
    epsilon : float >= 0
        Dead band (m; the units of ``z``, positions times matrix weights).
    clamp : Clamp
        Interval bounds; each rule has its own default.
    extrapolate : bool, keyword-only
        Downloads extrapolated with the neighbours' velocities ([P] eq 24).
    """

    sigma: float = 0.5
    epsilon: float = 0.0
    clamp: Clamp = field(default_factory=Clamp)

    #: name in scenario files and on the command line (``rule = "dfj"``)
    rule_name = "rule"
    name = "self_triggered"
    #: information model: neighbours must listen (be reachable) at every event
    listening = False
    neighbours_upload = False
    neighbours_update = False
    reschedule_neighbours = False
    control_from_broadcast = False
    #: citation of the condition as implemented
    source = ""
    #: the kernel reads the current ``V(t)`` in ``gp[0]`` (written by the event loops)
    needs_lyapunov = False
    #: the function of the monotone part: ``"V"`` (``V' <= K sum_active slack_i`` is
    #: audited at every event) or ``"W"`` (a dynamic rule, ``W >= V`` and ``W(0) = V(0)``:
    #: only ``V(t) <= V(0) + K int sum_active slack_i`` is audited)
    monotone_function = "V"

    def __post_init__(self):
        object.__setattr__(self, "sigma", check_probability_open("sigma", self.sigma))
        object.__setattr__(self, "epsilon", check_nonnegative("epsilon", self.epsilon))
        if not isinstance(self.clamp, Clamp):
            raise InvalidParameterError(
                f"clamp={describe(self.clamp)} is invalid: expected an optform.comm.Clamp")

    # ------------------------------------------------------------------ to implement
    @property
    @abstractmethod
    def kernel(self):
        """The compiled per-vehicle next-time function (see :mod:`._kernels`)."""

    @abstractmethod
    def constants(self, loop: LoopData, state=None) -> RuleData:
        """Per-vehicle and global constants for this closed loop (``state`` gives the
        initial condition to rules whose constants depend on it)."""

    @abstractmethod
    def guarantee(self) -> Guarantee:
        """What the rule claims (independent of the data)."""

    def conditions(self, loop: LoopData) -> list[Condition]:
        """Analytic conditions of :meth:`guarantee` for this closed loop. The base
        lists those shared by every rule with a Lyapunov proof."""
        return self._common_conditions(loop)

    def quadratic_condition(self, loop: LoopData) -> QuadraticCondition | None:
        """The inequality the rule keeps between events (see :class:`QuadraticCondition`),
        or None when it keeps none that is quadratic and homogeneous (no proof, a dynamic
        rule, or a dead band ``epsilon > 0``)."""
        return None

    # ------------------------------------------------------------------ numbers of the parts
    def ball_radius(self, loop: LoopData) -> np.ndarray:
        """The ball part: the bound on ``|z_i(t)|`` (Euclidean over axes, true states) at
        every instant while vehicle ``i`` is idle, ``(N,)``; ``inf`` where none is
        claimed (the base: none)."""
        return np.full(loop.n, np.inf)

    def minimum_interval(self, loop: LoopData, v0: float) -> np.ndarray:
        """The minimum-interval part: a proven lower bound (s) on the time between two
        broadcasts of vehicle ``i`` whose time the rule chose, for every run with
        ``V(0) <= v0``, ``(N,)``; 0 where none (the base: none)."""
        return np.zeros(loop.n)

    def minimum_travel(self, loop: LoopData) -> np.ndarray:
        """With :meth:`minimum_interval`: an interval of vehicle ``i`` lasts at least
        ``travel_i / s_i``, ``s_i`` the largest ``|u_i - x_f'|`` it held during the
        interval (units of ``e``), ``(N,)``; 0 where none (the base: none)."""
        return np.zeros(loop.n)

    def monotone_slack(self, loop: LoopData) -> np.ndarray:
        """The monotone part claims ``V' <= K sum_{i active} slack_i``, ``(N,)``; zeros
        (the base): ``V' <= 0``."""
        return np.zeros(loop.n)

    def part_data(self, loop: LoopData, v0) -> dict:
        """What the event loops audit, per part of :meth:`guarantee`: ``kinds`` (the
        parts claimed), ``slack``, ``radius``, ``h_min``, ``travel`` (``(N,)`` each; no
        bound where the part is not claimed) and ``monotone_w``. ``v0`` is ``V(0)`` or a
        function that returns it (called only for a rule whose minimum interval needs it)."""
        kinds = self.guarantee().kinds
        n = loop.n
        if callable(v0) and "min_interval" in kinds and (
                type(self).minimum_interval is not TriggerRule.minimum_interval):
            v0 = v0()

        def arr(fn, *a):
            return np.broadcast_to(np.asarray(fn(loop, *a), dtype=float).reshape(-1),
                                   (n,)).copy()

        radius = arr(self.ball_radius) if "ball" in kinds else np.full(n, np.inf)
        if "min_interval" in kinds:
            h_min = arr(self.minimum_interval, 0.0 if callable(v0) else float(v0))
            h_min = np.where(np.isfinite(h_min) & (h_min > 0), h_min, 0.0)
            travel = arr(self.minimum_travel)
        else:
            h_min = travel = np.zeros(n)
        slack = arr(self.monotone_slack) if "monotone" in kinds else np.zeros(n)
        return {"kinds": kinds, "slack": slack, "radius": radius, "h_min": h_min,
                "travel": np.where(np.isfinite(travel), travel, 0.0),
                "monotone_w": self.monotone_function == "W"}

    # ------------------------------------------------------------------ shared
    def _common_conditions(self, loop: LoopData) -> list[Condition]:
        conds = [Condition("0 < sigma < 1", 0.0 < self.sigma < 1.0, self.sigma, 1.0, "<",
                           "trigger margin")]
        if self.guarantee().proven:
            conds.append(Condition(
                "M symmetric", loop.symmetric, None, None, "==",
                "the Lyapunov argument uses V = 1/2 e^T M e with M = M^T (undirected graph, "
                "displacement law or consensus)",
                "" if loop.symmetric else "M is not symmetric: the proof does not apply"))
            lo_pos = self.clamp.acts_below
            conds.append(Condition(
                "tau_min = 0", not lo_pos,
                None if isinstance(self.clamp.tau_min, str) else float(np.max(self.clamp.tau_min)),
                0.0, "==", "a positive tau_min holds a vehicle after its condition fails",
                "tau_min > 0 voids the claim while the clamp acts" if lo_pos else ""))
        return conds

    def _epsilon(self, n: int) -> np.ndarray:
        return _as_per_vehicle("epsilon", self.epsilon, n)

    def deadband(self, n: int) -> np.ndarray:
        """The dead band ``epsilon_i`` per vehicle, ``(N,)`` (read by the engine)."""
        return self._epsilon(n)

    def describe(self) -> dict:
        out = {"model": self.name, "rule": self.rule_name}
        for k in getattr(self, "__dataclass_fields__", {}):
            if k == "clamp":
                out.update(self.clamp.describe())
                continue
            val = getattr(self, k)
            out[k] = val.tolist() if isinstance(val, np.ndarray) else val
        return out

    def lyapunov_matrices(self, closed_loop: list, law_matrices: list) -> list:
        """The ``Q`` of the ``V = 1/2 e^T Q e`` the engine audits: the symmetric part of
        ``M`` (``1/2 e^T M e``; ``1/2 x^T L x`` in consensus), the function every rule
        here is stated with, so that a rule's measured increases are comparable."""
        return [sp.csr_array(0.5 * (sp.csr_array(m) + sp.csr_array(m).T)) for m in closed_loop]

    # ------------------------------------------------------------------ engine hooks
    def prepare(self, state) -> RuleData:
        """Constants for the engine's run (cached on ``state``)."""
        cache = state.__dict__.setdefault("_rule_cache", {})
        key = id(self)
        if key not in cache:
            loop = LoopData.from_state(state)
            data = self.constants(loop, state)
            lo, hi = self.clamp.resolve(state.n, loop.diag, state.gain)
            cache[key] = (data, lo, hi)
        return cache[key]

    def deployment_schedule(self, scenario) -> Schedule:
        """The next times every vehicle chooses at the deployment (``t = 0``, everyone has
        just surfaced), before any later event changes them."""
        from ...sim import EngineState

        sc = scenario.resolved() if hasattr(scenario, "resolved") else scenario
        mats = sc.law.matrices(sc.topology, sc.formation.points, sc.pinning)
        state = EngineState(sc, mats, None)
        everyone = np.arange(state.n, dtype=np.int64)
        state.apply_event(everyone, everyone, 0.0, from_broadcast=self.control_from_broadcast,
                          deadband=self.deadband(state.n))
        return self.schedule(state, everyone, 0.0)

    def schedule(self, state, vehicles, t):
        """Next surfacing times of ``vehicles`` after an event at ``t`` (the
        reference loop's entry point; the compiled loop calls :attr:`kernel` itself)."""
        vehicles = np.asarray(vehicles, dtype=np.int64)
        data, lo, hi = self.prepare(state)
        state.ensure_extra(data.extra)
        if self.needs_lyapunov:
            data.gp[0] = state.claimed_lyapunov(t)
        xi = np.empty(vehicles.size)
        ff = state.feedforward(t)
        center = np.asarray(state.path.center(t), dtype=float)
        schedule_many(self.kernel, vehicles, float(t), state.gain, state.indptr, state.indices,
                      state.data, state.t_rec, state.x_rec, state.u, state.t_hat, state.e_hat,
                      state.zhat, state.idle, state.next_t, state.extra, state.offsets,
                      center, ff, data.vp, data.gp, xi)
        nb = state.next_break(t) if self.clamp.at_path_breaks else np.inf
        return clamp_schedule(vehicles, t, xi, state.t_hat, lo, hi, nb)


def clamp_schedule(vehicles, t, xi, t_hat, lo, hi, next_break) -> Schedule:
    """Apply ``[tau_min, tau_max]`` (measured from each vehicle's last broadcast) and
    the next path break to the rule's times ``t + xi``."""
    breach = None
    if np.any(xi < 0):  # the kernel cannot honour its condition (optform.sim._accumulation)
        breach = (xi < 0).astype(float)
        xi = np.where(xi < 0, -1.0 - xi, xi)
    times = t + xi
    v = vehicles
    lo_t = t_hat[v] + lo[v]
    hi_t = t_hat[v] + hi[v]
    clamp = np.full(v.size, CLAMP_NONE, np.int8)
    low = times < lo_t
    clamp[low] = CLAMP_MIN
    high = times > hi_t
    clamp[high] = CLAMP_MAX
    times = np.minimum(np.maximum(times, lo_t), hi_t)
    brk = times > next_break
    clamp[brk] = CLAMP_BREAK
    times = np.where(brk, next_break, times)
    return Schedule(v, times, clamp, breach)
