from __future__ import annotations

import numpy as np

from tirefriction_ros.core.events import BrakingEventDetector, EndReason, SlipSample
from tirefriction_ros.core.params import EventParams

PARAMS = EventParams(mu_start=0.1, mu_end=0.03, release_hold_s=0.2, pre_roll_s=0.3,
                     slip_lock=0.15, max_gap_s=0.1)


def stream(mu: np.ndarray, s: np.ndarray, dt_ns: int = 10_000_000,
           t0_ns: int = 0) -> list[SlipSample]:
    return [SlipSample(t0_ns + i * dt_ns, float(m), float(x))
            for i, (m, x) in enumerate(zip(mu, s, strict=True))]


def run(samples: list[SlipSample]) -> list[tuple[str, int, int]]:
    """Replay and return (kind, index, n) for starts and (reason, index, end index) for ends."""
    det = BrakingEventDetector(PARAMS)
    out = []
    for i, sample in enumerate(samples):
        u = det.push(sample)
        if u.ended is not None:
            out.append((u.ended.value, i, u.end_stamp_ns // 10_000_000))
        if u.started:
            out.append(('start', i, len(u.started)))
    u = det.finish()
    if u.ended is not None:
        out.append((u.ended.value, len(samples), u.end_stamp_ns // 10_000_000))
    return out


def test_start_with_pre_roll_and_end_at_lock() -> None:
    mu = np.concatenate([np.zeros(100), -np.linspace(0.0, 1.0, 101)])
    s = np.concatenate([np.zeros(100), -np.linspace(0.0, 0.3, 101)])
    events = run(stream(mu, s))
    # |mu| > 0.1 first at index 111; the 0.3 s pre-roll holds 30 + 1 samples
    assert events[0] == ('start', 111, 31)
    # |s| > 0.15 first at index 151: the event's last sample is 150
    assert events[1] == ('lock', 151, 150)
    assert len(events) == 2  # a locked wheel does not start a new event


def test_release_needs_the_hold_time() -> None:
    mu = np.concatenate([np.zeros(50), -0.3 * np.ones(50), np.zeros(5), -0.3 * np.ones(10),
                         np.zeros(40)])
    events = run(stream(mu, mu / 30.0))
    starts = [e for e in events if e[0] == 'start']
    releases = [e for e in events if e[0] == 'release']
    # the 5-sample dip is shorter than 0.2 s: one event only
    assert len(starts) == 1 and len(releases) == 1
    # released 0.2 s (20 samples) after mu last went quiet at index 115
    assert releases[0][1] == 135


def test_a_gap_ends_the_event() -> None:
    mu = -0.3 * np.ones(40)
    samples = stream(mu, mu / 30.0)
    late = [SlipSample(x.stamp_ns + 500_000_000, x.mu, x.s) for x in samples[20:]]
    events = run([*samples[:20], *late])
    assert [e[0] for e in events] == ['start', 'gap']


def test_new_event_after_lock_only_once_released() -> None:
    ramp = -np.linspace(0.0, 0.6, 60)
    mu = np.concatenate([ramp, -0.6 * np.ones(20), np.zeros(30), ramp])
    s = np.concatenate([ramp / 3.0, -0.2 * np.ones(10), -0.1 * np.ones(10), np.zeros(30),
                        ramp / 3.0])
    kinds = [e[0] for e in run(stream(mu, s))]
    # hovering at s = -0.1 after the lock is not a new event; the second ramp is
    assert kinds == ['start', 'lock', 'start', 'lock']


def test_end_of_stream_closes_a_running_event() -> None:
    mu = -0.3 * np.ones(30)
    assert [e[0] for e in run(stream(mu, mu / 30.0))] == ['start', EndReason.STREAM_END.value]
