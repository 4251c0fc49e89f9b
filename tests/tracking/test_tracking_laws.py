"""Tracking laws: analytic convergence of the hand-position law, Kanayama on a circle,
NMPC against the closed-form laws under tight limits."""

from __future__ import annotations

import numpy as np
import pytest

from optform.tracking import NMPC, HandPosition, Kanayama, ReferenceLimitWarning, Unicycle, track

WIDE = Unicycle(s_min=-100.0, s_max=100.0, omega_max=100.0)  # limits that never act


def _line(v=(1.0, 0.5), p0=(0.0, 0.0)):
    v, p0 = np.asarray(v, float), np.asarray(p0, float)
    return lambda t: ((p0 + t * v)[None], v[None].copy())


def _circle(radius, rate, phases=(0.0,), centre=(0.0, 0.0), with_acc=False):
    ph = np.asarray(phases, float)
    c = np.asarray(centre, float)

    def f(t):
        a = rate * t + ph
        p = c + radius * np.column_stack([np.cos(a), np.sin(a)])
        v = radius * rate * np.column_stack([-np.sin(a), np.cos(a)])
        if with_acc:
            return p, v, -radius * rate**2 * np.column_stack([np.cos(a), np.sin(a)])
        return p, v

    return f


@pytest.mark.parametrize(("look_ahead", "gain"), [(0.2, 1.5), (0.5, 0.7)])
def test_hand_position_exponential_on_a_line(look_ahead, gain):
    # Without saturation the look-ahead error obeys e' = -k e exactly (feedback
    # linearisation), so |e(t)| = |e(0)| exp(-k t); the simulation holds the control
    # over dt = 0.01, an O(k dt) perturbation of the rate.
    ctrl = HandPosition(look_ahead=look_ahead, gain=gain)
    res = track(_line(), [[0.0, -1.0, 2.0]], WIDE, ctrl, t_end=6.0, dt=0.01)
    assert not res.saturated.any()
    h = ctrl.look_ahead_points(res.states)[:, 0]
    e = np.linalg.norm(res.reference_positions[:, 0] - h, axis=1)
    rate = -np.polyfit(res.t, np.log(e), 1)[0]
    assert rate == pytest.approx(gain, rel=2e-3)
    np.testing.assert_allclose(e, e[0] * np.exp(-gain * res.t), rtol=1e-2)
    # the centre is l behind the look-ahead point: | |p - r| - l | <= |h - r| (triangle)
    assert np.all(np.abs(res.error[:, 0] - look_ahead) <= e + 1e-12)


def test_hand_position_zoh_error_is_first_order_in_dt():
    # the gap to the continuous-time solution exp(-k t) halves with dt (zero-order hold)
    ctrl = HandPosition(look_ahead=0.2, gain=1.5)
    gaps = []
    for dt in (0.02, 0.01):
        res = track(_line(), [[0.0, -1.0, 2.0]], WIDE, ctrl, t_end=6.0, dt=dt)
        e = np.linalg.norm(res.reference_positions[:, 0]
                           - ctrl.look_ahead_points(res.states)[:, 0], axis=1)
        gaps.append(np.max(np.abs(e / (e[0] * np.exp(-1.5 * res.t)) - 1)))
    assert 1.7 < gaps[0] / gaps[1] < 2.3


@pytest.mark.parametrize("with_acc", [False, True])
def test_kanayama_converges_on_a_circle(with_acc):
    radius, rate = 2.0, 0.5
    ref = _circle(radius, rate, with_acc=with_acc)
    model = Unicycle(s_min=0.0, s_max=3.0, omega_max=3.0)
    ctrl = Kanayama(kx=1.0, ky=1.0, kth=2.0)
    res = track(ref, [[2.8, -0.5, 2.0]], model, ctrl, t_end=30.0, dt=0.01)
    assert res.error[0, 0] > 0.5
    assert res.final_error()[0] < 1e-4
    # on the circle: s = R Omega and omega = Omega (eq 22 for a circle of radius R)
    np.testing.assert_allclose(res.controls[-1, 0], [radius * rate, rate], atol=1e-4)
    # Kanayama's V is non-increasing while no limit acts
    heading = np.arctan2(res.reference_velocities[..., 1], res.reference_velocities[..., 0])
    V = ctrl.lyapunov(res.states, res.reference_positions, heading)[:, 0]
    free = ~res.saturated[:-1, 0]
    assert free.mean() > 0.9
    assert np.all(np.diff(V)[free] <= 1e-6 * V[:-1][free] + 1e-12)
    # and its rate matches Kanayama's V' = -2 kx x_e^2 - 2 v_r kth sin^2(th_e) / ky
    x, r = res.states[:, 0], res.reference_positions[:, 0]
    d = r - x[:, :2]
    xe = np.cos(x[:, 2]) * d[:, 0] + np.sin(x[:, 2]) * d[:, 1]
    the = heading[:, 0] - x[:, 2]
    vdot = -2 * ctrl.kx * xe**2 - 2 * radius * rate * ctrl.kth * np.sin(the) ** 2 / ctrl.ky
    mid = 0.5 * (vdot[:-1] + vdot[1:])
    big = free & (np.abs(mid) > 1e-3)
    np.testing.assert_allclose((np.diff(V) / res.dt)[big], mid[big], rtol=0.05, atol=1e-4)


def test_turn_rate_finite_difference_matches_accelerations():
    # the turn rate from heading differences equals Omega for a uniform circle, so the
    # runs with and without analytic accelerations agree
    model = Unicycle(s_max=3.0, omega_max=3.0)
    a = track(_circle(2.0, 0.5), [[2.5, 0.0, 1.0]], model, Kanayama(), t_end=10.0, dt=0.01)
    b = track(_circle(2.0, 0.5, with_acc=True), [[2.5, 0.0, 1.0]], model, Kanayama(),
              t_end=10.0, dt=0.01)
    np.testing.assert_allclose(a.states, b.states, atol=1e-6)


def test_speed_saturation_time_and_effort_analytic():
    # reference at 2 m/s, vehicle limited to 1 m/s on the same line: the speed limit acts on
    # every step, so time_saturated = t_end and speed effort = s_max^2 t_end; no turning
    ref = _line(v=(2.0, 0.0))
    with pytest.warns(ReferenceLimitWarning, match="margin 1 m/s"):
        res = track(ref, [[-1.0, 0.0, 0.0]], Unicycle(s_max=1.0, omega_max=1.0), Kanayama(),
                    t_end=5.0, dt=0.01)
    assert res.time_saturated[0] == pytest.approx(5.0)
    assert res.speed_effort[0] == pytest.approx(5.0)
    assert res.turn_effort[0] == pytest.approx(0.0, abs=1e-20)
    np.testing.assert_allclose(res.error[:, 0], 1.0 + res.t, atol=1e-9)  # gap grows at 1 m/s


def _tight_case():
    phases = 2 * np.pi * np.arange(3) / 3
    ref = _circle(2.0, 0.5, phases=phases)
    x0 = np.column_stack([np.full(3, -1.0), np.linspace(-1, 1, 3), np.zeros(3)])
    return ref, x0, Unicycle(s_min=0.0, s_max=1.2, omega_max=0.8)


def test_nmpc_against_closed_form_under_tight_limits():
    # reference speed 1.0 of s_max 1.2, turn rate 0.5 of omega_max 0.8; the vehicles start
    # inside the circle and must turn and catch up: every law saturates during the chase.
    ref, x0, model = _tight_case()
    runs = {
        "hand": track(ref, x0, model, HandPosition(0.2, 1.0), t_end=20.0, dt=0.01),
        "kanayama": track(ref, x0, model, Kanayama(), t_end=20.0, dt=0.01),
        "nmpc": track(ref, x0, model, NMPC(horizon=20, dt=0.1), t_end=20.0, dt=0.01),
    }
    for name, r in runs.items():
        assert r.limits_respected, name
        assert r.time_saturated.max() > 1.0, name  # the limits do act
    assert runs["nmpc"].stats["nmpc_failures"] == 0
    mse = {name: float(np.mean(r.error**2)) for name, r in runs.items()}
    # NMPC plans around the limits: smaller total mean-square error than both closed-form laws
    assert mse["nmpc"] < 0.8 * min(mse["hand"], mse["kanayama"])
    # and it converges (the hand-position law keeps its look-ahead offset 0.2 by design)
    assert runs["nmpc"].final_error().max() < 0.01
    assert runs["kanayama"].final_error().max() < 0.05
    np.testing.assert_allclose(runs["hand"].final_error(), 0.2, atol=0.02)


def test_nmpc_plan_respects_limits_exactly():
    ref, x0, model = _tight_case()
    res = track(ref, x0, model, NMPC(horizon=8, dt=0.05), t_end=3.0, dt=0.01)
    lim = model.limits(3)
    u = res.controls
    assert np.all(u[..., 0] >= lim[0]) and np.all(u[..., 0] <= lim[1])
    assert np.all(np.abs(u[..., 1]) <= lim[2])
    # the raw ipopt solution is within its bound tolerance of the box
    raw = res.raw_controls
    assert np.all(raw[..., 0] >= lim[0] - 1e-6) and np.all(raw[..., 0] <= lim[1] + 1e-6)
    # the control is held between re-solves (every 5 simulation steps)
    assert res.stats["nmpc_resolve_every_steps"] == 5
    np.testing.assert_array_equal(res.controls[1:5], np.repeat(res.controls[:1], 4, axis=0))
