"""Soak: the composed pipeline on hours of simulated driving, fed faster than real time.

What it runs. The three estimator nodes of ``tirefriction_pipeline``
(WheelSpeedNode -> SlipEstimatorNode -> MuMaxClassifierNode) on one
EventsExecutor in this process, as `tirefriction_ros.nodes.pipeline` composes
them, plus a probe node that publishes ``/vehicle/wheel_speeds`` and collects
``/tirefriction/road_estimate``.

The stream. The seeded paper campaign's brakings (dry and soapy), each
preceded by 25 s of cruising at its initial speed (the simulated
braking's first sample, with seeded noise) so that the drive is mostly
steady 100 Hz samples, with 1 s without samples after each braking, as the
vehicle simulator plays its timeline. Brakings are cycled, stamps always
rising, until ``--hours`` of stamps are reached.

Flow control. At most ``--window`` messages are in flight: the probe waits
for the wheel-speed node to take them (its input is best effort with a
queue of 50), and for the downstream stages to keep up, before publishing
more. The soak therefore measures leaks and consistency, not machine speed,
and no message may be lost.

What it reports. RSS (VmRSS of /proc/self/status) before feeding, after the
first simulated minute (warm-up: DDS buffers, caches) and at the end, and the
growth from warm-up to end; the counters of every stage (received =
accepted + dropped, by reason); and each event's live decision against the
offline evaluation (`estimate_recording`) of the same stream.

    python bench/soak.py [--hours 2] [--window 20] [--json OUT|-]
"""

from __future__ import annotations

import os

# an isolated DDS domain on localhost, set before rclpy loads
os.environ.setdefault('ROS_DOMAIN_ID', str(101 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

import argparse
import json
import math
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.interfaces import NS_PER_S, ROAD_ESTIMATE_TOPIC, WHEEL_SPEEDS_TOPIC
from tirefriction_ros.nodes.common import PIPELINE_QOS, ns_to_stamp
from tirefriction_ros.nodes.pipeline import make_nodes
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Callable

    from rclpy.context import Context

    from tirefriction_ros.core.estimator import EventEstimate

CAMPAIGN = Path(__file__).resolve().parents[1] / 'config' / 'campaign_paper.yaml'
#: Epoch-sized stamps, as a vehicle's clock gives.
T0_NS = 1_700_000_000_000_000_000
#: Pause without samples after each braking, s (the vehicle simulator's default gap_s).
PAUSE_S = 1.0
#: Relative noise of the cruising wheel speeds.
CRUISE_NOISE = 2e-4


def rss_kib() -> int:
    """Resident set size of this process, KiB (VmRSS of /proc/self/status)."""
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    return 0


def cpu_model() -> str:
    """The CPU model name from /proc/cpuinfo."""
    for line in Path('/proc/cpuinfo').read_text().splitlines():
        if line.startswith('model name'):
            return line.split(':', 1)[1].strip()
    return platform.processor() or 'unknown'


def soak_stream(hours: float, cruise_s: float = 25.0, brakings: int = 8,
                seed: int = 2003) -> VehicleRecording:
    """A drive of ``hours`` of 100 Hz wheel-speed stamps: cruising and brakings, cycled.

    Parameters
    ----------
    hours : float
        Length of the drive in stamps, h.
    cruise_s : float, optional
        Cruising before each braking, s. Default 25.
    brakings : int, optional
        Distinct seeded brakings of the paper campaign to cycle. Default 8.
    seed : int, optional
        Seed of the cruise noise. Default 2003.

    Returns
    -------
    VehicleRecording
        Wheel speeds only (no IMU), stamps rising from `T0_NS`.
    """
    campaign = load_campaign(CAMPAIGN)
    specs = campaign.events()
    # alternate the surfaces: dry events come first in the campaign, soapy last
    picked = [specs[i // 2] if i % 2 == 0 else specs[-1 - i // 2] for i in range(brakings)]
    rng = np.random.default_rng(seed)
    pieces = []
    for spec in picked:
        rec = simulate_event(campaign, spec).recording
        period_ns = int(np.median(np.diff(rec.wheel_stamps_ns)))
        n_cruise = int(cruise_s * NS_PER_S // period_ns)
        # steady speed at the braking's first sample, with a little sensor noise
        noise = rng.normal(0.0, CRUISE_NOISE, (n_cruise, rec.omega_radps.shape[1]))
        cruise = rec.omega_radps[0] * (1.0 + noise)
        omega = np.concatenate([cruise, rec.omega_radps])
        pieces.append((period_ns, omega))
    end_ns = T0_NS + int(hours * 3600 * NS_PER_S)
    stamps, rows = [], []
    t_ns = T0_NS
    i = 0
    while t_ns < end_ns:
        period_ns, omega = pieces[i % len(pieces)]
        n = min(omega.shape[0], max(1, (end_ns - t_ns) // period_ns))
        stamps.append(t_ns + period_ns * np.arange(n, dtype=np.int64))
        rows.append(omega[:n])
        t_ns = int(stamps[-1][-1]) + int(PAUSE_S * NS_PER_S)
        i += 1
    return VehicleRecording(
        wheel_names=campaign.wheels.names,
        wheel_stamps_ns=np.concatenate(stamps),
        omega_radps=np.concatenate(rows),
    )


@dataclass
class SoakReport:
    """What one soak run measured."""

    hours: float
    messages: int
    published: int = 0
    rss_kib: dict[str, int] = field(default_factory=dict)
    stages: dict[str, dict[str, Any]] = field(default_factory=dict)
    live_events: int = 0
    offline_events: int = 0
    equal_decisions: int = 0
    mismatches: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    feed_wall_s: float = 0.0

    @property
    def lost(self) -> int:
        """Messages published but not received by the first stage."""
        return self.published - int(self.stages.get('wheel_speed_node', {}).get('received', 0))

    @property
    def rss_growth_pct(self) -> float:
        """RSS growth from the end of warm-up to the end, %."""
        warm, end = self.rss_kib.get('warm', 0), self.rss_kib.get('end', 0)
        return 100.0 * (end - warm) / warm if warm else math.nan

    def counters_consistent(self) -> list[str]:
        """Each stage's counters that do not add up; empty when all do."""
        bad = []
        for name, s in self.stages.items():
            total = s['accepted'] + sum(s['dropped'].values())
            if s['received'] != total:
                bad.append(f'{name}: received {s["received"]} != accepted + dropped {total}')
        w = self.stages['wheel_speed_node']
        sl = self.stages['slip_estimator_node']
        c = self.stages['mu_max_classifier_node']
        if sl['received'] != w['accepted']:
            bad.append(f'slip estimator received {sl["received"]}, wheel node passed '
                       f'{w["accepted"]}')
        if c['received'] != sl['points']:
            bad.append(f'classifier received {c["received"]}, slip estimator made '
                       f'{sl["points"]} points')
        return bad

    def to_dict(self) -> dict[str, Any]:
        """Plain values for JSON."""
        return {
            'hours': self.hours, 'messages': self.messages, 'published': self.published,
            'lost': self.lost, 'rss_kib': self.rss_kib, 'rss_growth_pct': self.rss_growth_pct,
            'stages': self.stages, 'live_events': self.live_events,
            'offline_events': self.offline_events, 'equal_decisions': self.equal_decisions,
            'mismatches': self.mismatches[:20], 'inconsistent': self.counters_consistent(),
            'wall_s': self.wall_s, 'feed_wall_s': self.feed_wall_s,
            'nproc': os.cpu_count(), 'cpu': cpu_model(),
        }


def _stamp_text_ns(text: str) -> int:
    sec, frac = text.split('.')
    return int(sec) * NS_PER_S + int(frac.ljust(9, '0'))


def same_decision(live: dict[str, str], event: EventEstimate) -> str | None:
    """Why a live road estimate differs from an offline event; None when they agree."""
    d = event.decision
    checks = {
        'wheel': live['wheel'] == event.wheel,
        't_start': _stamp_text_ns(live['t_start']) == event.t_start_ns,
        't_end': _stamp_text_ns(live['t_end']) == event.t_end_ns,
        'surface': live['surface'] == (d.surface or ''),
        'reason': live['reason'] == d.reason,
        'n_samples': int(live['n_samples']) == event.n_samples,
    }
    for key, value in (('k', event.k), ('confidence', d.confidence)):
        text = live[key]
        got = float(text) if text else math.nan
        checks[key] = (math.isnan(got) and math.isnan(value)) or math.isclose(
            got, value, rel_tol=1e-9, abs_tol=0.0)
    wrong = [k for k, ok in checks.items() if not ok]
    return None if not wrong else f'{event.wheel} at {event.t_start:.2f} s: {wrong}'


class _Probe:
    def __init__(self, context: Context) -> None:
        self.node = Node('soak_probe', context=context)
        self.wheels = self.node.create_publisher(JointState, WHEEL_SPEEDS_TOPIC, PIPELINE_QOS)
        self.estimates: list[dict[str, str]] = []
        self.node.create_subscription(
            DiagnosticArray, ROAD_ESTIMATE_TOPIC, self._on_estimate, PIPELINE_QOS)

    def _on_estimate(self, msg: DiagnosticArray) -> None:
        self.estimates.extend({kv.key: kv.value for kv in s.values} for s in msg.status)


def _spin_until(executor: EventsExecutor, condition: Callable[[], bool],
                timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def _stage_counters(wheel: Any, slip: Any, classifier: Any) -> dict[str, dict[str, Any]]:
    v = wheel.validator
    return {
        'wheel_speed_node': {
            'received': wheel.received.total, 'accepted': v.accepted,
            'dropped': {k: n for k, n in sorted(v.counts.items()) if n},
            'restarts': wheel.restarts, 'defects': wheel.defects,
        },
        'slip_estimator_node': {
            'received': slip.wheel_rate.total + slip.rejected,
            'accepted': slip.wheel_rate.total,
            'dropped': {'malformed': slip.rejected} if slip.rejected else {},
            'points': slip.point_rate.total,
            'restarts': slip.restarts, 'defects': slip.defects,
        },
        'mu_max_classifier_node': {
            'received': classifier.sample_rate.total,
            'accepted': classifier.sample_rate.total - classifier.malformed,
            'dropped': {'malformed': classifier.malformed} if classifier.malformed else {},
            'decisions': classifier.decisions, 'undecided': classifier.undecided,
            'restarts': classifier.restarts, 'defects': classifier.defects,
        },
    }


def run_soak(
    recording: VehicleRecording,
    context: Context,
    *,
    window: int = 20,
    timeout_s: float = 60.0,
    progress: Callable[[int, int], None] | None = None,
) -> SoakReport:
    """Feed ``recording`` through the composed pipeline and compare with offline.

    Parameters
    ----------
    recording : VehicleRecording
        The wheel-speed stream.
    context : Context
        An initialised rclpy context.
    window : int, optional
        Messages in flight at most. Default 20 (the input queue holds 50).
    timeout_s : float, optional
        Longest wait for the pipeline to take the next message, s. Default 60.
    progress : callable, optional
        Called with (published, total) every simulated minute.

    Returns
    -------
    SoakReport
        The figures; ``lost`` counts messages that the first stage never got.
    """
    start = time.monotonic()
    n = int(recording.wheel_stamps_ns.size)
    hours = recording.duration_s / 3600.0
    report = SoakReport(hours=hours, messages=n)
    names = list(recording.wheel_names)
    stamps = recording.wheel_stamps_ns
    omega = recording.omega_radps
    nodes = make_nodes(context=context)
    wheel, slip, classifier = nodes
    probe = _Probe(context)
    executor = EventsExecutor(context=context)
    for node in (*nodes, probe.node):
        executor.add_node(node)
    try:
        if not _spin_until(executor, lambda: (
                probe.wheels.get_subscription_count() >= 1
                and classifier.road_pub.get_subscription_count() >= 1), 30.0):
            msg = 'discovery timed out'
            raise RuntimeError(msg)
        report.rss_kib['before'] = rss_kib()
        warm_at = min(n, 6000)  # one simulated minute
        feed_start = time.monotonic()
        msg = JointState(name=names)

        def caught_up() -> bool:
            return (wheel.validator.accepted + wheel.validator.dropped
                    - slip.wheel_rate.total - slip.rejected < 4 * window
                    and slip.point_rate.total - classifier.sample_rate.total < 4 * window)

        def ready() -> bool:
            return report.published - wheel.received.total < window and caught_up()

        for i in range(n):
            if not ready():
                # a message that never arrives is counted as lost at the end
                _spin_until(executor, ready, timeout_s)
            msg.velocity = omega[i].tolist()
            ns_to_stamp(int(stamps[i]), msg.header.stamp)
            probe.wheels.publish(msg)
            report.published += 1
            if i + 1 == warm_at:
                _spin_until(executor, lambda: wheel.received.total >= report.published, 10.0)
                report.rss_kib['warm'] = rss_kib()
            if progress is not None and (i + 1) % 6000 == 0:
                progress(i + 1, n)
        _spin_until(executor, lambda: (
            wheel.received.total >= report.published
            and slip.wheel_rate.total + slip.rejected >= wheel.validator.accepted
            and classifier.sample_rate.total >= slip.point_rate.total), timeout_s)
        classifier.finish()
        report.feed_wall_s = time.monotonic() - feed_start
        report.rss_kib['end'] = rss_kib()
        report.rss_kib.setdefault('warm', report.rss_kib['end'])
        _spin_until(executor, lambda: len(probe.estimates) >= classifier.decisions, 10.0)
        report.stages = _stage_counters(wheel, slip, classifier)
        live = list(probe.estimates)
    finally:
        executor.shutdown()
        for node in (probe.node, *reversed(nodes)):
            node.destroy_node()
    offline, _ = estimate_recording(recording, EstimatorConfig())
    report.live_events = len(live)
    report.offline_events = len(offline)
    for values, event in zip(live, offline, strict=False):
        why = same_decision(values, event)
        if why is None:
            report.equal_decisions += 1
        else:
            report.mismatches.append(why)
    report.wall_s = time.monotonic() - start
    return report


def format_report(r: SoakReport) -> str:
    """The report as text lines."""
    lines = [
        f'soak: {r.hours:.3f} h of stamps, {r.messages} wheel-speed messages at 100 Hz',
        f'fed in {r.feed_wall_s:.0f} s wall ({r.hours * 3600 / max(r.feed_wall_s, 1e-9):.1f}x '
        f'real time), {r.wall_s:.0f} s in all, on {os.cpu_count()} x {cpu_model()}',
        f'published {r.published}, lost {r.lost}',
        f'RSS KiB: before feeding {r.rss_kib.get("before")}, after warm-up '
        f'{r.rss_kib.get("warm")}, end {r.rss_kib.get("end")}: growth {r.rss_growth_pct:+.2f} %',
    ]
    for name, s in r.stages.items():
        extra = {k: v for k, v in s.items() if k not in ('received', 'accepted', 'dropped')}
        lines.append(f'  {name}: received {s["received"]} = accepted {s["accepted"]} + '
                     f'dropped {s["dropped"] or 0} {extra}')
    bad = r.counters_consistent()
    lines.append('counters consistent' if not bad else f'counters INCONSISTENT: {bad}')
    lines.append(f'events: live {r.live_events}, offline {r.offline_events}, '
                 f'equal decisions {r.equal_decisions}')
    lines.extend(f'  mismatch: {m}' for m in r.mismatches[:10])
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the soak; exit status 1 if anything was lost or differs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--hours', type=float, default=2.0, help='hours of stamps (2)')
    parser.add_argument('--window', type=int, default=20, help='messages in flight (20)')
    parser.add_argument('--json', help='write the report as JSON to a file, or - for stdout')
    args = parser.parse_args(argv)
    recording = soak_stream(args.hours)
    context = rclpy.context.Context()
    rclpy.init(context=context)
    t0 = time.monotonic()

    def progress(done: int, total: int) -> None:
        if done % 60000 == 0:
            print(f'  {done}/{total} messages, {time.monotonic() - t0:.0f} s, '
                  f'RSS {rss_kib()} KiB', file=sys.stderr, flush=True)

    try:
        report = run_soak(recording, context, window=args.window, progress=progress)
    finally:
        rclpy.try_shutdown(context=context)
    print(format_report(report))
    if args.json:
        text = json.dumps(report.to_dict(), indent=2)
        if args.json == '-':
            print(text)
        else:
            Path(args.json).write_text(text + '\n')
    ok = (report.lost == 0 and not report.counters_consistent()
          and report.equal_decisions == report.offline_events == report.live_events)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
