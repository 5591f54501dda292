"""The controller layer (the hysteresis preset): engagement, side rule, saturation, fail-safes."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import (PAPER_PARAMS, ControlInputs, ControllerConfig, Engagement, Mode,
                                 ParameterError, SideRule, controller_step, initial_state, u_ca)

P = PAPER_PARAMS


def H(**kw):  # noqa: N802 - reads as the preset name
    """The nodes' controller before the threat controller (its tests, unchanged)."""
    return ControllerConfig.preset('hysteresis', **kw)


def inputs(**kw):
    base = dict(t=1.0, new_measurement=True, stamp=1.0, loom=-0.5, los=0.0, los_rate=0.0,
                heading=0.2, speed=0.4, accel=0.0, odometry_age=0.0, u_tr=0.3, v_tr=0.35)
    base.update(kw)
    return ControlInputs(**base)


def step(config, state=None, **kw):
    return controller_step(config, P, state if state is not None else initial_state(),
                           inputs(**kw))


def test_not_engaged_command_is_exactly_the_tracking_command():
    cfg = H()
    for kw in ({'new_measurement': False}, {'loom': 0.0}, {'loom': -0.1}):
        _, out = step(cfg, **kw)
        assert not out.engaged and out.mode == Mode.TRACKING
        assert float(out.omega) == 0.3 and float(out.v) == 0.35 and float(out.u_ca) == 0.0


def test_engaged_adds_raw_law_and_saturates():
    cfg = H(turn_rate_limit=100.0, side_fade=0.0)
    _, out = step(cfg, loom=-0.5, heading=0.2)
    expected = u_ca(P, loom=-0.5, los=0.0, los_rate=0.0, heading=0.2, speed=0.4, accel=0.0)
    assert out.engaged and out.mode == Mode.AVOIDING
    assert float(out.u_ca) == pytest.approx(expected)
    assert float(out.omega) == pytest.approx(0.3 + expected)
    assert not out.saturated
    _, sat = step(H(turn_rate_limit=4.0), loom=-0.5, heading=0.2)
    assert float(sat.omega) == 4.0 and bool(sat.saturated)


def test_hysteresis_band():
    cfg = H(engagement=Engagement.HYSTERESIS, engage_ttc=3.0, release_ttc=6.0,
                           release_hold=0.0)
    state = initial_state()
    seq = [(-1 / 4.0, False), (-1 / 2.9, True), (-1 / 5.0, True), (-1 / 5.9, True),
           (-1 / 6.1, False), (-1 / 4.0, False), (-1 / 2.0, True), (0.0, False)]
    for k, (loom, engaged) in enumerate(seq):
        state, out = step(cfg, state, t=k * 0.02, stamp=k * 0.02, loom=loom)
        assert bool(out.engaged) is engaged, (k, loom)


def test_release_is_debounced_by_release_hold():
    cfg = H(engage_ttc=3.0, release_ttc=6.0, release_hold=0.5)
    state, out = step(cfg, t=0.0, stamp=0.0, loom=-1 / 2.0)
    assert out.engaged
    # release condition holds from t = 0.1; a dip back into the band resets the clock
    for t, loom, engaged in [(0.1, -1 / 7.0, True), (0.4, -1 / 7.0, True), (0.5, -1 / 5.0, True),
                             (0.6, -1 / 7.0, True), (1.0, -1 / 7.0, True),
                             (1.1, -1 / 7.0, False)]:
        state, out = step(cfg, state, t=t, stamp=t, loom=loom)
        assert bool(out.engaged) is engaged, (t, loom)


@pytest.mark.parametrize('rule, loom, engaged', [
    (Engagement.ALWAYS, 0.0, True), (Engagement.APPROACHING, -1e-6, True),
    (Engagement.APPROACHING, 0.0, False), (Engagement.CONFLICT, -1.002, True),
    (Engagement.CONFLICT, -0.99, False),
])
def test_single_threshold_rules(rule, loom, engaged):
    _, out = step(H(engagement=rule), loom=loom)
    assert bool(out.engaged) is engaged


def head_on_chatter(side_rule):
    """Heading oscillating by +/-1e-3 rad around the LOS: does u_ca flip sign each step?"""
    cfg = H(side_rule=side_rule, turn_rate_limit=1e9)
    state = initial_state()
    signs = []
    for k in range(20):
        heading = 1e-3 if k % 2 == 0 else -1e-3
        state, out = step(cfg, state, t=k * 0.02, stamp=k * 0.02, loom=-0.5, heading=heading,
                          u_tr=0.0)
        signs.append(np.sign(float(out.u_ca)))
    return signs


def test_raw_side_chatters_head_on_and_hold_does_not():
    raw = head_on_chatter(SideRule.RAW)
    assert all(a != b for a, b in zip(raw, raw[1:]))       # flips every step
    held = head_on_chatter(SideRule.HOLD)
    assert len(set(held)) == 1                              # one side for the encounter


def test_hold_fades_alpha0_near_facing_away():
    cfg = H(side_rule=SideRule.HOLD, side_fade=0.3, turn_rate_limit=1e9)
    _, away = step(cfg, heading=math.pi, los=0.0, los_rate=0.05, u_tr=0.0)
    assert float(away.u_ca) == pytest.approx(0.05)          # alpha_0 = 0: u_ca = x3
    _, mid = step(cfg, heading=math.pi - 0.15, los=0.0, los_rate=0.0, u_tr=0.0)
    full = u_ca(P, loom=-0.5, los=0.0, los_rate=0.0, heading=math.pi - 0.15, speed=0.4,
                accel=0.0)
    assert float(mid.u_ca) == pytest.approx(0.5 * full)


def test_hold_side_follows_raw_through_facing_away():
    cfg = H(side_rule=SideRule.HOLD)
    state, _ = step(cfg, heading=0.5)                       # engage on side +1
    assert float(state.side) == 1.0
    state, _ = step(cfg, state, heading=-0.01)              # crossed psi = lambda: kept
    assert float(state.side) == 1.0
    state, _ = step(cfg, state, heading=-3.1)               # crossed |psi - lambda| = pi
    assert float(state.side) == -1.0


def test_stale_perception_while_engaged_stops_and_resumes():
    cfg = H(perception_timeout=0.3)
    state, out = step(cfg, t=1.0, stamp=1.0)
    assert out.engaged
    state, out = step(cfg, state, t=1.25, new_measurement=False)
    assert out.mode == Mode.AVOIDING
    state, out = step(cfg, state, t=1.35, new_measurement=False)
    assert out.mode == Mode.STOP_STALE_PERCEPTION
    assert float(out.v) == 0.0 and float(out.omega) == 0.0
    state, out = step(cfg, state, t=1.40, stamp=1.40)
    assert out.mode == Mode.AVOIDING and float(out.v) > 0


def test_stale_perception_when_not_engaged_is_plain_tracking():
    cfg = H()
    state, _ = step(cfg, t=0.0, stamp=0.0, loom=-0.01)
    _, out = step(cfg, state, t=5.0, new_measurement=False)
    assert out.mode == Mode.TRACKING and float(out.v) == 0.35


def test_stale_odometry_and_estop_stop():
    cfg = H(odometry_timeout=0.3)
    _, out = step(cfg, odometry_age=0.31)
    assert out.mode == Mode.STOP_STALE_ODOMETRY and float(out.v) == 0.0
    _, out = step(cfg, estop=True)
    assert out.mode == Mode.STOP_ESTOP and float(out.v) == 0.0 and float(out.omega) == 0.0


def test_disabled_is_tracking_only():
    _, out = step(H(), enabled=False, loom=-2.0)
    assert out.mode == Mode.TRACKING_AVOIDANCE_DISABLED
    assert not out.engaged and float(out.omega) == 0.3


@pytest.mark.parametrize('loom', [-0.5, 0.0], ids=['engaged', 'tracking'])
@pytest.mark.parametrize('field', ['heading', 'speed', 'u_tr', 'v_tr', 'los_rate'])
def test_non_finite_inputs_never_reach_the_command(field, loom):
    _, out = step(H(), loom=loom, **{field: float('nan')})
    assert np.isfinite(out.v) and np.isfinite(out.omega)
    # a non-finite value that the command depends on stops the robot
    if out.mode == Mode.STOP_INVALID_INPUT:
        assert float(out.v) == 0.0 and float(out.omega) == 0.0
    depends = {'u_tr', 'v_tr'} if loom == 0.0 else {'heading', 'speed', 'u_tr', 'los_rate'}
    assert bool(out.mode == Mode.STOP_INVALID_INPUT) == (field in depends)


def test_vectorised_equals_scalar():
    cfg = H()
    rng = np.random.default_rng(1)
    n = 64
    vals = dict(loom=rng.uniform(-1, 0, n), los=rng.uniform(-3, 3, n),
                los_rate=rng.uniform(-1, 1, n), heading=rng.uniform(-3, 3, n))
    state_v, out_v = controller_step(cfg, P, initial_state((n,)), inputs(**vals))
    for i in range(n):
        _, out = step(cfg, **{k: float(v[i]) for k, v in vals.items()})
        assert float(out.omega) == out_v.omega[i] and bool(out.engaged) == out_v.engaged[i]


@pytest.mark.parametrize('kw, field', [
    ({'engage_ttc': 6.0, 'release_ttc': 5.0}, 'release_ttc'),
    ({'turn_rate_limit': 0.0}, 'turn_rate_limit'), ({'side_fade': 2.0}, 'side_fade'),
    ({'engagement': 'sometimes'}, 'controller'), ({'perception_timeout': -1.0},
                                                  'perception_timeout'),
])
def test_config_validation(kw, field):
    with pytest.raises(ParameterError) as info:
        ControllerConfig(**kw)
    assert info.value.field == field
