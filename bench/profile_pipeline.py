"""Profile the composed pipeline per message, in process, over a held-out stream.

The stream is the one `tirefriction bench` offers (the paper campaign, seed
2003), serialised as the outside publisher sends it. Each message is handed
to the wheel-speed node's guarded callback as the executor would: the bytes
to a raw subscription, else deserialised. The slip curve has a subscriber in
the same context, so it is published, as under the bench's sink. Timers and DDS
delivery do not run: what remains is the Python work per message.

    python bench/profile_pipeline.py [--messages 4000] [--profile OUT.pstats] [--top 30]
                                     [-p observer.tone_ring_correction:=false]

It also reports the garbage collector's pauses in the last run: with the
start-up heap frozen (`tirefriction_ros.nodes.common.settle_heap`, as the
nodes do) or, with ``--no-freeze``, without.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import pstats
import time

import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from tirefriction_ros.interfaces import NS_PER_S, SLIP_CURVE_TOPIC
from tirefriction_ros.nodes.common import PIPELINE_QOS, settle_heap
from tirefriction_ros.nodes.pipeline import make_nodes
from tirefriction_ros.sim.scenario import load_campaign
from tirefriction_ros.tools.bench import _paper_campaign, held_out_stream, rows_at


def frames(messages: int, rate_hz: float) -> list[bytes]:
    """Serialised wheel-speed messages stamped at ``rate_hz`` from an epoch-like start."""
    campaign = load_campaign(_paper_campaign())
    names, omega = held_out_stream(campaign, 2)
    rows = rows_at(omega, campaign.sensors.sample_rate_hz, rate_hz, messages)
    start = 1_700_000_000 * NS_PER_S
    out = []
    for i, row in enumerate(rows):
        msg = JointState(name=list(names), velocity=row.tolist())
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
            start + int(i * NS_PER_S / rate_hz), NS_PER_S)
        out.append(serialize_message(msg))
    return out


def main() -> None:
    """Run the stream through the nodes; print us per message and the profile."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=4000)
    parser.add_argument('--rate', type=float, default=100.0)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--profile', help='write the cProfile stats here')
    parser.add_argument('--top', type=int, default=35)
    parser.add_argument('--no-freeze', action='store_true',
                        help='leave the start-up heap to the collector (no settle_heap)')
    parser.add_argument('--period', type=float, default=0.0,
                        help='sleep between messages, s, as at a real rate (cold caches); '
                             'the figure is then CPU time per message')
    parser.add_argument('-p', '--param', action='append', default=[], metavar='NAME:=VALUE',
                        help='a parameter of the nodes, as after --ros-args -p (repeatable)')
    args = parser.parse_args()
    data = frames(args.messages, args.rate)
    params = [a for p in args.param for a in ('-p', p)]
    rclpy.init(args=['--ros-args', '-p', 'ingestion.nominal_rate_hz:=10000.0', *params,
                     '--log-level', 'warn'])
    try:
        best = float('inf')
        for repeat in range(args.repeats + 1):
            nodes = make_nodes()
            sink = rclpy.create_node('profile_sink')
            sink.create_subscription(JointState, SLIP_CURVE_TOPIC, lambda _data: None,
                                     PIPELINE_QOS, raw=True)
            deadline = time.monotonic() + 10.0
            while nodes[1].curve_pub.get_subscription_count() < 1:
                if time.monotonic() > deadline:
                    raise SystemExit('no discovery of the profile sink')
                time.sleep(0.01)
            if not args.no_freeze:
                settle_heap()
            pauses: list[tuple[int, float]] = []
            started = [0.0]

            def on_gc(phase: str, info: dict[str, int], pauses: list[tuple[int, float]] = pauses,
                      started: list[float] = started) -> None:
                if phase == 'start':
                    started[0] = time.perf_counter()
                else:
                    pauses.append((info['generation'], time.perf_counter() - started[0]))

            gc.callbacks.append(on_gc)
            callback = nodes[0].subscription.callback
            raw = nodes[0].subscription.raw
            profile = cProfile.Profile() if repeat == args.repeats and args.profile else None
            start = time.perf_counter()
            if profile is not None:
                profile.enable()
            cpu = 0.0
            for frame in data:
                if args.period:
                    time.sleep(args.period)
                    c0 = time.thread_time()
                # the executor hands a raw subscription the bytes, else a message object
                callback(frame if raw else deserialize_message(frame, JointState))
                if args.period:
                    cpu += time.thread_time() - c0
            if profile is not None:
                profile.disable()
            elapsed = cpu if args.period else time.perf_counter() - start
            gc.callbacks.remove(on_gc)
            points = nodes[1].point_rate.total
            decisions = nodes[2].decisions
            if profile is None:
                best = min(best, elapsed)
            else:
                profile.dump_stats(args.profile)
                pstats.Stats(profile).sort_stats('tottime').print_stats(args.top)
            sink.destroy_node()
            for node in reversed(nodes):
                node.destroy_node()
        print(f'{len(data)} messages, {points} points, {decisions} decisions: '
              f'{1e6 * best / len(data):.1f} us per message (best of {args.repeats})')
        if not pauses:
            print('no garbage collection in the last run')
        for generation in (0, 1, 2):
            ms = [1e3 * t for g, t in pauses if g == generation]
            if ms:
                print(f'garbage collections of generation {generation} in the last run: '
                      f'{len(ms)}, longest {max(ms):.2f} ms, total {sum(ms):.1f} ms')
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
