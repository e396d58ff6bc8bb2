"""Safety filter properties: limits, rate bound, hold, stale/lost ramp, first command -- on a simulated clock."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import JOINT_NAMES
from hand_retarget.config import load_config
from hand_retarget.errors import ConfigError
from hand_retarget.retarget import Retargeter
from hand_retarget.safety import SafetyFilter, State

CFG = load_config("allegro_like")
FIVE = load_config("five_finger")


class Clock:
    """A simulated clock (seconds)."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _check(cmd: np.ndarray, prev: np.ndarray, dt: float, flt: SafetyFilter) -> None:
    assert cmd.shape == flt.lower.shape
    assert np.all(np.isfinite(cmd))
    assert np.all(cmd >= flt.lower) and np.all(cmd <= flt.upper)
    bound = flt.v_max * min(max(dt, 0.0), flt.max_dt)
    assert np.all(np.abs(cmd - prev) <= bound + 1e-9), (np.abs(cmd - prev) - bound).max()


FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-1e6, 1e6), st.floats(-3.0, 3.0))
N = len(CFG.joints)
EVENT = st.tuples(
    st.one_of(st.floats(0.0, 0.3), st.floats(-0.5, 0.0), st.just(0.02)),      # clock step (may go back)
    st.sampled_from(["target", "target", "target", "none", "short", "tick", "lost", "found"]),
    st.lists(FLOATS, min_size=N, max_size=N),
    st.one_of(st.floats(-0.1, 0.0), st.floats(-2.0, 0.0), st.floats(0.0, 2.0), st.just(float("nan"))),  # stamp
)


@settings(max_examples=120, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(events=st.lists(EVENT, min_size=1, max_size=40), measured=st.booleans(),
       cutoff=st.sampled_from([0.0, 5.0]))
def test_filter_never_leaves_limits_or_rate_bound(events, measured, cutoff) -> None:
    clock = Clock()
    flt = SafetyFilter(CFG.lower, CFG.upper, CFG.v_max, CFG.safe_pose, clock, 0.25, 0.5, cutoff, 0.25, 0.1)
    start = CFG.safe_pose
    if measured:
        m = np.clip(CFG.safe_pose + 0.3, CFG.lower, CFG.upper)
        assert flt.set_measured(m)
        start = m
    prev, t_prev = start, None
    for step, kind, values, age in events:
        clock.t += step
        cmd = None
        if kind == "tick":
            cmd = flt.tick()
        elif kind == "lost":
            flt.set_tracking_ok(False)
        elif kind == "found":
            flt.set_tracking_ok(True)
        else:
            tgt = None if kind == "none" else np.asarray(values[: N - 1] if kind == "short" else values)
            cmd = flt.update(tgt, clock.t + age)
        if cmd is not None:
            dt = flt.first_dt if t_prev is None else clock.t - t_prev
            _check(cmd, prev, dt, flt)
            prev, t_prev = cmd, clock.t


PARTIAL = st.lists(st.sampled_from(JOINT_NAMES + ("bogus_joint",)), max_size=35)


@settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=st.lists(st.tuples(st.floats(0.0, 0.2), PARTIAL, st.lists(FLOATS, min_size=35, max_size=35),
                                 st.booleans()), min_size=1, max_size=15),
       mode=st.sampled_from(["joint_map", "vector"]))
def test_retargeter_random_partial_inputs_stay_safe(frames, mode) -> None:
    clock = Clock()
    cfg = FIVE
    rt = Retargeter(cfg, clock, mode, builtin_profile("user2"))
    prev, t_prev = cfg.safe_pose, None
    for step, names, values, full in frames:
        clock.t += step
        if full:
            names = list(JOINT_NAMES)
        cmd = rt.process(names, values[: len(names)], clock.t)
        if cmd is not None:
            dt = rt.filter.first_dt if t_prev is None else clock.t - t_prev
            _check(cmd, prev, dt, rt.filter)
            prev, t_prev = cmd, clock.t


def test_no_command_before_first_valid_input_and_first_from_safe_pose() -> None:
    clock = Clock()
    flt = SafetyFilter.from_config(CFG, clock)
    assert flt.update(None, clock.t) is None
    assert flt.update(np.full(N, np.nan), clock.t) is None
    assert flt.tick() is None
    assert flt.state is State.WAITING
    far = CFG.upper.copy()
    cmd = flt.update(far, clock.t)
    step = np.abs(cmd - CFG.safe_pose)
    assert np.all(step <= CFG.v_max * flt.first_dt + 1e-12)
    assert np.any(step > 0)


def test_first_command_starts_from_measured_state() -> None:
    clock = Clock()
    rt = Retargeter(CFG, clock, "joint_map")
    measured = np.clip(CFG.safe_pose + 0.4, CFG.lower, CFG.upper)
    assert not rt.set_measured(list(CFG.joints)[:-1], measured[:-1])       # incomplete: ignored
    assert rt.set_measured(list(reversed(CFG.joints)), measured[::-1])      # by name, not order
    q = np.zeros(len(JOINT_NAMES))
    target = rt.solver.solve(q)
    cmd = rt.process(JOINT_NAMES, q, clock.t)
    bound = CFG.v_max * rt.filter.first_dt
    np.testing.assert_allclose(cmd, measured + np.clip(target - measured, -bound, bound))
    assert not np.allclose(cmd, CFG.safe_pose + np.clip(target - CFG.safe_pose, -bound, bound))


def test_invalid_input_holds_last_command() -> None:
    clock = Clock()
    rt = Retargeter(CFG, clock, "joint_map")
    q = np.zeros(len(JOINT_NAMES))
    for _ in range(30):
        clock.t += 0.02
        last = rt.process(JOINT_NAMES, q, clock.t)
    bad = q.copy()
    bad[3] = np.nan
    clock.t += 0.02
    held = rt.process(JOINT_NAMES, bad, clock.t)
    np.testing.assert_array_equal(held, last)
    assert "non-finite" in rt.last_error
    clock.t += 0.02
    held = rt.process(JOINT_NAMES[:10], q[:10], clock.t)
    np.testing.assert_array_equal(held, last)
    assert "lacks" in rt.last_error
    assert rt.filter.state is State.HOLDING


def _run_until_stale(lost: bool) -> tuple[SafetyFilter, Clock, np.ndarray]:
    clock = Clock()
    flt = SafetyFilter.from_config(CFG, clock)
    target = np.clip(CFG.upper * 0.9, CFG.lower, CFG.upper)
    for _ in range(200):
        clock.t += 0.02
        cmd = flt.update(target, clock.t)
    np.testing.assert_allclose(cmd, target)
    if lost:
        flt.set_tracking_ok(False)
    return flt, clock, cmd


@pytest.mark.parametrize("lost", [False, True])
def test_stale_or_lost_holds_then_ramps_to_safe_pose(lost: bool) -> None:
    flt, clock, last = _run_until_stale(lost)
    s = CFG.safety
    t_stale = clock.t if lost else clock.t + s.input_timeout
    prev = last
    states = []
    # keep sending the old (now stale) frame if not lost; ticks otherwise
    old_stamp = clock.t
    while clock.t < t_stale + s.safe_pose_after + 20.0:
        clock.t += 0.02
        cmd = flt.update(last, old_stamp if not lost else clock.t) if len(states) % 2 else flt.tick()
        if cmd is None:
            assert clock.t - old_stamp <= s.input_timeout + 1e-9 and not lost
            continue
        states.append(flt.state)
        if clock.t < t_stale + s.safe_pose_after - 1e-9:
            np.testing.assert_array_equal(cmd, last)
        ramp_bound = s.ramp_speed * CFG.v_max * 0.02 + 1e-12
        assert np.all(np.abs(cmd - prev) <= ramp_bound)
        prev = cmd
    assert State.HOLDING in states and states[-1] is State.RAMPING
    np.testing.assert_allclose(prev, CFG.safe_pose, atol=1e-9)


def test_recovers_from_stale_without_jump() -> None:
    flt, clock, last = _run_until_stale(lost=True)
    for _ in range(100):
        clock.t += 0.02
        flt.tick()
    flt.set_tracking_ok(True)
    clock.t += 0.02
    before = flt.last.copy()
    cmd = flt.update(last, clock.t)
    assert flt.state is State.TRACKING
    assert np.all(np.abs(cmd - before) <= CFG.v_max * 0.02 + 1e-12)


def test_future_stamp_is_invalid_and_cannot_defeat_the_stale_check() -> None:
    flt, clock, last = _run_until_stale(lost=False)
    clock.t += 0.02
    cmd = flt.update(np.clip(last * 0.5, CFG.lower, CFG.upper), clock.t + 60.0)
    np.testing.assert_array_equal(cmd, last)
    clock.t += CFG.safety.input_timeout + CFG.safety.safe_pose_after + 0.1
    flt.tick()
    assert flt.state is State.RAMPING


def test_clock_going_back_does_not_move() -> None:
    flt, clock, last = _run_until_stale(lost=False)
    clock.t -= 5.0
    cmd = flt.update(np.clip(last * 0.0, CFG.lower, CFG.upper), clock.t)
    np.testing.assert_array_equal(cmd, last)


def test_lowpass_smooths_a_step() -> None:
    clock = Clock()
    cfg = CFG.replace(safety={"lowpass_cutoff_hz": 1.0, "v_max_scale": 1.0})
    flt = SafetyFilter.from_config(cfg, clock)
    raw = SafetyFilter.from_config(CFG, clock)
    tgt = np.clip(cfg.safe_pose + 0.5, cfg.lower, cfg.upper)
    clock.t += 0.02
    a, b = flt.update(tgt, clock.t), raw.update(tgt, clock.t)
    assert np.linalg.norm(a - cfg.safe_pose) < np.linalg.norm(b - cfg.safe_pose)


def test_filter_rejects_bad_parameters() -> None:
    with pytest.raises(ConfigError, match="v_max"):
        SafetyFilter(CFG.lower, CFG.upper, np.zeros(N), CFG.safe_pose, Clock())
    with pytest.raises(ConfigError, match="input_timeout"):
        SafetyFilter(CFG.lower, CFG.upper, CFG.v_max, CFG.safe_pose, Clock(), input_timeout=0.0)
    with pytest.raises(ConfigError, match=r"safety\.v_max_scale"):
        CFG.replace(safety={"v_max_scale": 2.0})


ADVERSARIAL = ("fresh",) * 6 + ("stall", "future", "epoch0", "nan", "absurd")


def _adversarial_run(seed: int, n: int = 1500, kinds: Sequence[str] = ADVERSARIAL
                     ) -> tuple[list[tuple[str, int, int | None, bool]], Retargeter, Clock]:
    """Drive a Retargeter as the node does: a 30 Hz tracker stream delivered in order with 10-60 ms latency, the
    watchdog ticking at rate_hz, stalls, and lying inputs mixed in (stamps +100 s or epoch 0, NaN, absurd angles).

    Returns ``(kind, command stamp ns, input stamp ns or None, input was rejected)`` per command.
    """
    rng = np.random.default_rng(seed)
    clock = Clock(1_700_000_000.0)
    rt = Retargeter(CFG, clock, "joint_map")
    q = np.zeros(len(JOINT_NAMES))
    capture = clock.t
    period = 1.0 / CFG.safety.rate_hz
    out = []
    for _ in range(n):
        kind = str(rng.choice(list(kinds)))
        capture += 1.0 / 30.0 + (0.4 if kind == "stall" else 0.0)
        arrival = capture + float(rng.uniform(0.01, 0.06))
        while clock.t + period < arrival:          # watchdog ticks until the input arrives
            clock.t += period
            if rt.tick() is not None:
                out.append(("tick", rt.stamp_ns, None, False))
        clock.t = max(clock.t, arrival)
        stamp = {"future": capture + 100.0, "epoch0": 0.0}.get(kind, capture)
        stamp_ns = int(round(stamp * 1e9))
        vals = q + rng.uniform(-0.1, 0.5, q.size)
        if kind == "nan":
            vals[4] = np.nan
        if kind == "absurd":
            vals[int(rng.integers(q.size))] = float(rng.choice([1e308, -1e308, 1e6, -50.0]))
        before = rt.filter.counts["valid"]
        cmd = rt.process(JOINT_NAMES, vals, stamp, stamp_ns)
        if cmd is not None:
            out.append((kind, rt.stamp_ns, stamp_ns, rt.filter.counts["valid"] == before))
    return out, rt, clock


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_command_stamps_come_from_the_clock_and_strictly_increase(seed: int) -> None:
    cmds, rt, _ = _adversarial_run(seed)
    stamps = [s for _, s, _, _ in cmds]
    assert len(stamps) > 500
    regressions = sum(1 for a, b in itertools.pairwise(stamps) if b <= a)
    assert regressions == 0
    tol = int(CFG.safety.input_timeout * 1e9)
    for kind, st_ns, in_ns, rejected in cmds:
        if rejected and in_ns is not None:
            assert st_ns != in_ns, (kind, st_ns, in_ns)                        # a rejected stamp is never echoed
        assert kind not in ("future", "epoch0") or abs(st_ns - in_ns) > tol
    assert rt.stamper.resets == 0


def test_an_ordered_stream_gets_its_own_stamps_back() -> None:
    """Without rejected inputs or stalls every command answers its frame with the frame's stamp (the evaluator
    matches commands to frames by stamp)."""
    cmds, rt, _ = _adversarial_run(7, 600, kinds=("fresh",))
    assert all(s == i for _, s, i, _ in cmds) and rt.stamper.bumped == 0


def test_stamps_follow_the_clock_for_hold_and_watchdog_commands() -> None:
    clock = Clock(1_700_000_000.0)
    rt = Retargeter(CFG, clock, "joint_map")
    q = np.zeros(len(JOINT_NAMES))
    clock.t += 0.02
    rt.process(JOINT_NAMES, q, clock.t - 0.01)
    assert rt.stamp_ns == int(round((clock.t - 0.01) * 1e9))
    answered = rt.stamp_ns
    tol = int(round(CFG.safety.input_timeout * 1e9))
    for k, bad in enumerate((clock.t + 100.0, 0.0)):      # holds: just after the last answer (still the newest)
        clock.t += 0.02
        assert rt.process(JOINT_NAMES, q, bad) is not None
        assert rt.stamp_ns == answered + k + 1
    clock.t += 1.0                                        # then the oldest stamp a fresh input may still carry
    assert rt.tick() is not None and rt.stamp_ns == int(round(clock.t * 1e9)) - tol
    clock.t += 0.02
    assert rt.reject(None) is not None and rt.stamp_ns == int(round(clock.t * 1e9)) - tol
    clock.t -= 60.0            # a bag loop under use_sim_time: a new time base, not stamps stuck in the future
    rt.tick()
    assert rt.stamp_ns == int(round(clock.t * 1e9)) - tol and rt.stamper.resets == 1


@pytest.mark.parametrize("value", [1e308, -1e308, 1e6, 7.0, -3.0])
@pytest.mark.parametrize("mode", ["joint_map", "vector"])
def test_absurd_finite_angles_are_refused(value: float, mode: str) -> None:
    clock = Clock()
    rt = Retargeter(FIVE, clock, mode, builtin_profile("user2"))
    q = np.zeros(len(JOINT_NAMES))
    clock.t += 0.02
    last = rt.process(JOINT_NAMES, q, clock.t)
    assert last is not None
    bad = q.copy()
    bad[JOINT_NAMES.index(rt.required[0])] = value
    assert rt.human_vector(JOINT_NAMES, bad) is None
    assert "outside the hand model's limits" in rt.last_error
    clock.t += 0.02
    held = rt.process(JOINT_NAMES, bad, clock.t)
    np.testing.assert_array_equal(held, last)
    assert rt.filter.counts["invalid"] == 1
    edge = q.copy()
    edge[JOINT_NAMES.index("index_pip")] = 1.92 + 0.3        # beyond the limit but inside the margin: accepted
    assert rt.human_vector(JOINT_NAMES, edge) is not None


def test_unreadable_positions_hold_instead_of_raising() -> None:
    clock = Clock()
    rt = Retargeter(CFG, clock, "joint_map")
    clock.t += 0.02
    last = rt.process(JOINT_NAMES, np.zeros(len(JOINT_NAMES)), clock.t)
    clock.t += 0.02
    held = rt.process(JOINT_NAMES, ["x"] * len(JOINT_NAMES), clock.t)
    np.testing.assert_array_equal(held, last)
    assert "input rejected" in rt.last_error


def test_every_fresh_input_after_a_stall_is_answered_with_its_own_stamp() -> None:
    """The tracker stalls: a run of frames arrives late together (stale: held), then the stream resumes at its usual
    80 ms latency.  Each fresh frame is commanded with its own stamp; the holds before them are stamped no later
    than a fresh frame can be, so no answer is renumbered (a hold stamped with the plain clock used to push the next
    latency / period answers off their frames: the real-rate graph commanded 69 of 145 tracked frames)."""
    clock = Clock(1_700_000_000.0)
    rt = Retargeter(CFG, clock, "joint_map")
    q = np.zeros(len(JOINT_NAMES))
    period = 1.0 / CFG.safety.rate_hz
    t0 = clock.t
    fresh: list[int] = []
    answered: list[int] = []
    for k in range(150):
        capture = t0 + k / 30.0
        arrival = capture + 0.08
        if 40 <= k < 52:                                  # stalled: delivered together with frame 52
            arrival = t0 + 52 / 30.0 + 0.08
        while clock.t + period < arrival:                 # the watchdog ticks meanwhile
            clock.t += period
            rt.tick()
        clock.t = max(clock.t, arrival)
        stamp_ns = int(round(capture * 1e9))
        before = rt.filter.counts["valid"]
        if rt.process(JOINT_NAMES, q + 0.01 * np.sin(k / 10.0), capture, stamp_ns) is not None and \
                rt.filter.counts["valid"] > before:
            answered.append(rt.stamp_ns)
        if clock.t - capture <= CFG.safety.input_timeout:
            fresh.append(stamp_ns)
    assert rt.filter.counts["stale"] >= 4                 # the stall did make frames stale
    assert answered == fresh and len(fresh) >= 140
    assert rt.stamper.bumped == 0


def test_an_older_frame_after_a_newer_one_is_dropped_and_counted() -> None:
    clock = Clock(1_700_000_000.0)
    rt = Retargeter(CFG, clock, "joint_map")
    q = np.zeros(len(JOINT_NAMES))
    clock.t += 0.1
    assert rt.process(JOINT_NAMES, q, clock.t - 0.02) is not None
    newest = rt.stamp_ns
    clock.t += 0.01
    assert rt.process(JOINT_NAMES, q + 0.1, clock.t - 0.05) is None          # out of order: never commanded
    assert rt.filter.counts["stale_dropped"] == 1 and rt.stamp_ns == newest
    clock.t += 0.02
    assert rt.process(JOINT_NAMES, q, clock.t - 0.02) is not None
    assert rt.stamp_ns == int(round((clock.t - 0.02) * 1e9))
