"""Paths of the formation centre and their derivatives (docs/corrections.md, D8).

Each path is a frozen object with ``center(t)`` and ``velocity(t)``; both accept a
scalar or an array of times ``(T,)`` and return ``(d,)`` or ``(T, d)``. A formation
``x_f(t) = center(t) + offsets`` is tracked with zero error by the displacement
law with feed-forward ``x_f'(t) = velocity(t)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._registry import Registry
from .._validation import as_float_array, check_positive, check_real, describe
from ..errors import InvalidParameterError, ShapeMismatchError

__all__ = ["Path", "Stationary", "Circle", "Ellipse", "Sawtooth", "Sine", "MovingTarget",
           "Waypoints", "path_from_dict", "PATHS"]

#: paths of the formation centre by name (``[formation.path] kind = "..."``)
PATHS = Registry("path", key="kind")


def _point(name: str, value, dim: int | None = 2) -> tuple:
    """A point as a tuple of finite floats (``dim`` of them, or 1 to 3 when None)."""
    arr = as_float_array(name, value, ndim=1)
    if (dim is not None and arr.size != dim) or not 1 <= arr.size <= 3:
        raise ShapeMismatchError(
            f"{name}={describe(value)} has {arr.size} coordinates: expected "
            + (f"{dim}" if dim is not None else "1, 2 or 3"))
    return tuple(float(v) for v in arr)


def _times(t):
    t = np.asarray(t, dtype=float)
    return t, t.ndim == 0


@dataclass(frozen=True)
class Path:
    """Base class: override :meth:`center` and :meth:`velocity`; a path that scenario
    files may name declares ``name`` and joins :data:`PATHS`."""

    name = "path"
    dim = 2
    piecewise_linear = False

    def turn_times(self, t_end: float) -> np.ndarray:
        """Times in ``[0, t_end]`` where the velocity jumps (none for smooth paths)."""
        return np.zeros(0)

    def center(self, t):  # pragma: no cover - overridden
        raise TypeError(f"{type(self).__name__} does not define center(t)")

    def velocity(self, t):  # pragma: no cover - overridden
        raise TypeError(f"{type(self).__name__} does not define velocity(t)")


@dataclass(frozen=True)
class Stationary(Path):
    """A fixed centre ``point`` (default the origin of ``dim`` axes)."""

    point: tuple = (0.0,)
    name = "stationary"
    piecewise_linear = True

    def __post_init__(self):
        object.__setattr__(self, "point", _point("point", self.point, None))

    @property
    def dim(self):
        return len(self.point)

    def center(self, t):
        t, scalar = _times(t)
        p = np.asarray(self.point)
        return p.copy() if scalar else np.broadcast_to(p, (t.size, p.size)).copy()

    def velocity(self, t):
        return np.zeros_like(self.center(t))


@dataclass(frozen=True)
class Ellipse(Path):
    """Ellipse with semi-axes ``a``, ``b`` about ``center0``, angular rate ``omega``
    (rad/s): ``c(t) = center0 + (a cos(omega t + phase), b sin(omega t + phase))``.
    An orbit around a target ([P] Fig 8)."""

    a: float = 1.0
    b: float = 0.5
    omega: float = 0.2
    phase: float = 0.0
    center0: tuple = (0.0, 0.0)
    name = "ellipse"

    def __post_init__(self):
        object.__setattr__(self, "a", check_positive("a", self.a))
        object.__setattr__(self, "b", check_positive("b", self.b))
        self._check_motion()

    def _check_motion(self):
        object.__setattr__(self, "omega", check_real("omega", self.omega))
        object.__setattr__(self, "phase", check_real("phase", self.phase))
        object.__setattr__(self, "center0", _point("center0", self.center0))

    def center(self, t):
        t, scalar = _times(t)
        th = self.omega * t + self.phase
        out = np.stack([self.center0[0] + self.a * np.cos(th),
                        self.center0[1] + self.b * np.sin(th)], axis=-1)
        return out

    def velocity(self, t):
        t, scalar = _times(t)
        th = self.omega * t + self.phase
        return np.stack([-self.a * self.omega * np.sin(th),
                         self.b * self.omega * np.cos(th)], axis=-1)


@dataclass(frozen=True)
class Circle(Ellipse):
    """Circle of ``radius`` about ``center0`` at angular rate ``omega``."""

    radius: float = 1.0
    a: float = field(default=1.0, init=False)  # both semi-axes are the radius
    b: float = field(default=1.0, init=False)
    name = "circle"

    def __post_init__(self):
        object.__setattr__(self, "radius", check_positive("radius", self.radius))
        object.__setattr__(self, "a", self.radius)
        object.__setattr__(self, "b", self.radius)
        self._check_motion()


@dataclass(frozen=True)
class Sawtooth(Path):
    """Zig-zag: constant speed ``speed`` along x, y a triangle wave of ``amplitude``
    with legs of duration ``leg`` (s); the velocity turns at ``k * leg``
    ([P] Fig 16). Piecewise linear, so sampled references stay exact."""

    speed: float = 0.5
    amplitude: float = 2.0
    leg: float = 10.0
    start: tuple = (0.0, 0.0)
    name = "sawtooth"
    piecewise_linear = True

    def __post_init__(self):
        object.__setattr__(self, "speed", check_positive("speed", self.speed))
        object.__setattr__(self, "amplitude", check_positive("amplitude", self.amplitude))
        object.__setattr__(self, "leg", check_positive("leg", self.leg))
        object.__setattr__(self, "start", _point("start", self.start))

    def turn_times(self, t_end):
        return self.leg * np.arange(1, int(np.floor(t_end / self.leg)) + 1)

    def center(self, t):
        t, scalar = _times(t)
        phase = np.mod(t, 2 * self.leg) / self.leg  # in [0, 2)
        tri = np.where(phase < 1, phase, 2 - phase) * self.amplitude
        return np.stack([self.start[0] + self.speed * t, self.start[1] + tri], axis=-1)

    def velocity(self, t):
        t, scalar = _times(t)
        phase = np.mod(t, 2 * self.leg) / self.leg
        vy = np.where(phase < 1, 1.0, -1.0) * self.amplitude / self.leg
        return np.stack([np.full_like(t, self.speed), vy], axis=-1)


@dataclass(frozen=True)
class Sine(Path):
    """``c(t) = (speed t, amplitude sin(2 pi speed t / wavelength))``."""

    speed: float = 0.5
    amplitude: float = 1.0
    wavelength: float = 10.0
    name = "sine"

    def __post_init__(self):
        object.__setattr__(self, "speed", check_positive("speed", self.speed))
        object.__setattr__(self, "amplitude", check_real("amplitude", self.amplitude))
        object.__setattr__(self, "wavelength", check_positive("wavelength", self.wavelength))

    def center(self, t):
        t, _ = _times(t)
        k = 2 * np.pi * self.speed / self.wavelength
        return np.stack([self.speed * t, self.amplitude * np.sin(k * t)], axis=-1)

    def velocity(self, t):
        t, _ = _times(t)
        k = 2 * np.pi * self.speed / self.wavelength
        return np.stack([np.full_like(t, self.speed), self.amplitude * k * np.cos(k * t)],
                        axis=-1)


@dataclass(frozen=True)
class MovingTarget(Path):
    """A target given by a function ``f(t) -> (d,)`` (velocity by central
    differences unless ``velocity_fn`` is given) or by samples ``(times, points)``
    (piecewise-linear interpolation, exact piecewise-constant velocity)."""

    function: object = None
    velocity_fn: object = None
    times: np.ndarray | None = field(default=None, repr=False)
    points: np.ndarray | None = field(default=None, repr=False)
    step: float = 1e-5
    name = "moving_target"

    def __post_init__(self):
        object.__setattr__(self, "step", check_positive("step", self.step))
        if (self.function is None) == (self.points is None):
            raise InvalidParameterError(
                "MovingTarget needs exactly one of function= or (times=, points=)")
        if self.points is not None:
            ts = as_float_array("times", self.times, ndim=1)
            pts = as_float_array("points", self.points, ndim=2)
            if pts.shape[0] != ts.size or ts.size < 2 or np.any(np.diff(ts) <= 0):
                raise ShapeMismatchError(
                    f"times (length {ts.size}) must be increasing with one row of points "
                    f"per time (points has shape {pts.shape}), at least 2 samples")
            object.__setattr__(self, "times", ts)
            object.__setattr__(self, "points", pts)
        else:
            if not callable(self.function):
                raise InvalidParameterError(
                    f"function={describe(self.function)} is invalid: expected a callable f(t)")
            probe = np.asarray(self.function(0.0), dtype=float)
            if probe.ndim != 1 or probe.size not in (1, 2, 3):
                raise ShapeMismatchError(
                    f"function(0.0) returned shape {probe.shape}: expected (d,) with d in 1..3")

    @property
    def dim(self):
        if self.points is not None:
            return self.points.shape[1]
        return np.asarray(self.function(0.0)).size

    @property
    def piecewise_linear(self):
        return self.points is not None

    def turn_times(self, t_end):
        if self.points is None:
            return np.zeros(0)
        return self.times[(self.times > 0) & (self.times <= t_end)]

    def _eval(self, fn, t):
        t, scalar = _times(t)
        vals = np.array([np.asarray(fn(float(s)), dtype=float) for s in np.atleast_1d(t)])
        if vals.ndim != 2 or vals.shape[1] != self.dim:
            raise ShapeMismatchError(
                f"path function returned shape {vals.shape[1:]}: expected ({self.dim},)")
        return vals[0] if scalar else vals

    def center(self, t):
        if self.points is not None:
            t, scalar = _times(t)
            out = np.stack([np.interp(t, self.times, self.points[:, k])
                            for k in range(self.points.shape[1])], axis=-1)
            return out
        return self._eval(self.function, t)

    def velocity(self, t):
        if self.points is not None:
            t, scalar = _times(t)
            seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0,
                          self.times.size - 2)
            slope = np.diff(self.points, axis=0) / np.diff(self.times)[:, None]
            v = slope[seg]
            outside = (t < self.times[0]) | (t >= self.times[-1])
            v = np.where(np.asarray(outside)[..., None], 0.0, v)
            return v
        if self.velocity_fn is not None:
            return self._eval(self.velocity_fn, t)
        h = self.step
        t, scalar = _times(t)
        return (self._eval(self.function, t + h) - self._eval(self.function, t - h)) / (2 * h)


@dataclass(frozen=True)
class Waypoints(Path):
    """Stop and go: the centre leaves ``points[0]`` at ``t = 0``, moves in a straight line
    to each next point at ``speed`` (m/s) and holds still there for ``dwell`` seconds
    before it leaves for the next one; after the last point it holds still for ever
    (a survey that stops on station). Piecewise linear: the velocity jumps at every
    arrival and every departure, which are its :meth:`turn_times`; it is zero while the
    formation holds still, so a rule with a dead band can stop surfacing there while a
    schedule keeps surfacing.

    Parameters
    ----------
    points : (K, d) array_like, K >= 2
        Waypoints (m), consecutive ones distinct, ``d`` in 1..3.
    speed : float > 0
        Speed on every leg (m/s).
    dwell : float >= 0
        Time held at each waypoint after the first (s).

    Examples
    --------
    >>> p = Waypoints(points=[[0.0, 0.0], [3.0, 4.0], [3.0, 0.0]], speed=1.0, dwell=2.0)
    >>> p.turn_times(20.0).tolist()  # arrive 5, leave 7, arrive 11
    [5.0, 7.0, 11.0]
    >>> p.center(6.0).tolist(), p.velocity(6.0).tolist(), p.velocity(8.0).tolist()
    ([3.0, 4.0], [0.0, 0.0], [0.0, -1.0])
    """

    points: tuple = ((0.0, 0.0), (10.0, 0.0))
    speed: float = 0.5
    dwell: float = 10.0
    name = "waypoints"
    piecewise_linear = True

    def __post_init__(self):
        pts = as_float_array("points", self.points, ndim=2)
        if pts.shape[0] < 2 or not 1 <= pts.shape[1] <= 3:
            raise ShapeMismatchError(
                f"points has shape {pts.shape}: expected (K, d) with K >= 2 waypoints of "
                "d = 1, 2 or 3 coordinates")
        legs = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if np.any(legs == 0):
            k = int(np.argmax(legs == 0))
            raise InvalidParameterError(
                f"points[{k}] and points[{k + 1}] are the same point: expected distinct "
                "consecutive waypoints (a longer stop is a larger dwell)")
        object.__setattr__(self, "points", tuple(tuple(float(v) for v in p) for p in pts))
        object.__setattr__(self, "speed", check_positive("speed", self.speed))
        dwell = check_real("dwell", self.dwell)
        if dwell < 0:
            raise InvalidParameterError(f"dwell={describe(self.dwell)} is invalid: expected "
                                        "seconds >= 0")
        object.__setattr__(self, "dwell", dwell)

    @property
    def dim(self):
        return len(self.points[0])

    def _knots(self) -> tuple[np.ndarray, np.ndarray]:
        """Times of every arrival and departure and the positions there: ``(2K-2,)`` and
        ``(2K-2, d)`` (the first departure at 0, the last arrival last)."""
        pts = np.asarray(self.points)
        legs = np.linalg.norm(np.diff(pts, axis=0), axis=1) / self.speed
        times, where = [0.0], [pts[0]]
        t = 0.0
        for k, dt in enumerate(legs):
            t += dt
            times.append(t)
            where.append(pts[k + 1])
            if k + 1 < len(legs):
                t += self.dwell
                times.append(t)
                where.append(pts[k + 1])
        return np.asarray(times), np.asarray(where)

    def turn_times(self, t_end):
        times, _ = self._knots()
        t = np.unique(times[1:])  # a zero dwell: arrival and departure are one break
        return t[t <= t_end]

    def center(self, t):
        t, _ = _times(t)
        times, where = self._knots()
        return np.stack([np.interp(t, times, where[:, k]) for k in range(where.shape[1])],
                        axis=-1)

    def velocity(self, t):
        t, scalar = _times(t)
        times, where = self._knots()
        slope = np.diff(where, axis=0) / np.maximum(np.diff(times), 1e-300)[:, None]
        seg = np.searchsorted(times, t, side="right") - 1  # right-continuous at a break
        inside = (seg >= 0) & (seg < times.size - 1)
        v = slope[np.clip(seg, 0, times.size - 2)]
        return np.where(np.asarray(inside)[..., None], v, 0.0)


for _path in (Stationary, Circle, Ellipse, Sawtooth, Sine, MovingTarget, Waypoints):
    PATHS.register(_path)


def path_from_dict(spec, where: str = "formation.path") -> Path:
    """Build a path from a scenario table ``{kind = "...", ...}`` (:data:`PATHS`; the
    default kind is ``"stationary"``).

    A ``moving_target`` from a table gives its samples (``times``, ``points``).

    Raises
    ------
    ScenarioError
        Not a table, an unknown key, a value of the wrong type or refused (named).
    UnknownNameError
        An unknown kind.
    """
    return PATHS.from_dict(spec, where=where, default="stationary")
