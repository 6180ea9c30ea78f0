"""`tirefriction bench`: the performance figures, measured side by side in one run.

A slow or busy machine shifts every figure, so the live figures are ratios
to a ceiling measured in the same run, and the document names the machine:
its cores, its CPU model and a plain-Python speed figure.

Live (`run_live`, processes as in `tirefriction_ros.tools.bench_live`):

* **ceiling**: a bare rclpy relay (JointState in, JointState out) on the
  executor the pipeline uses, in its own process, fed by an outside
  publisher process;
* **pipeline**: the composed pipeline (``tirefriction_pipeline``), the three
  node executables as separate processes and, for comparison, the three
  nodes in one process linked through DDS, fed by the same publisher with
  held-out simulated wheel speeds (the paper campaign, seed 2003; the
  shipped thresholds were calibrated on seed 1).

For each, at every offered rate (a fixed count of messages per rate,
ascending, stopping after the first rate with loss once 1 kHz is done), the
publisher offers the simulated wheel speeds resampled to that rate, so the
physics holds at any rate: the stamps are the send times, and the
differentiator and the event timing read them. Figures: what arrives
downstream; the highest lossless rate (the relay: every message relayed; a
pipeline: every slip-curve point that the estimator makes offline from
exactly the messages sent, which is as many per message as at 100 Hz when
that is lossless); the CPU per input message at 100 Hz, from
``/proc/<pid>/stat`` (utime + stime over the trial, summed over the layout's
processes); the idle CPU; and the latency from the send time of the
wheel-speed message that completed a slip-curve point (or a decision) to its
arrival at the sink, p50, p99 and max, at 100 Hz and 1 kHz. The publisher
puts its wall-clock send time in the stamp, and the pipeline keeps source
stamps end to end. Which message completed each slip-curve point is known
offline from the same messages (`expected_points`): mostly sample
i + (window - 1) / 2 for a point stamped with sample i (the differentiator's
centring, 0.1 s at 100 Hz, is the algorithm's lag, not processing), later
where the validator held samples back to tell a jump from a glitch; a
decision stamped with an event's last sample is completed by the next point.

Offline (`run_offline`): the estimator (streaming, as the live nodes run
it, and vectorised, as `evaluate` runs it), bag reading and the simulator as
times real time, and the recursive fit against refitting the batch least
squares at every sample. `run_offline_processes`: ``tirefriction evaluate``
(default workers) on a folder of long simulated drives against processes
that only decode the same bags, with mcap_ros2 and with rosbags, each a
whole process. `run_scaling`: `estimate_recording` on recordings of 1, 10,
100 and 1000 brakings (a few simulated ones replayed), and the log-log
slope of time against events.

The shipped estimator corrects the tone rings (``observer.tone_ring_correction``),
and every bench bag and stream starts with the rings unknown, so it learns
them from nothing. With ``tone_ring`` (``--tone-ring``), the same run also
measures the estimator with the measurement refinements off
(`uncorrected_params`, ``*_uncorrected``: the paper's measurement) beside the
shipped one: `evaluate`, the scaling, and the composed pipeline live
(``composed_uncorrected``, alone and at the same time as the relay); and the
shipped one once more with the vehicle's rings known (``*_known_rings``:
learnt from another of its brakings, as the node's
``observer.tone_ring_state_file`` keeps them), where no recording and no
node learns its rings from nothing. So what the correction costs is a ratio
of one run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.bagio import read_recording, write_recording
from tirefriction_ros.core.baseline import save_state
from tirefriction_ros.core.paramfile import load_config, write_parameter_file
from tirefriction_ros.core.params import EstimatorConfig, ObserverParams
from tirefriction_ros.core.pipeline import estimate_recording, estimate_streaming
from tirefriction_ros.core.regression import RecursiveSlipSlope, fit_slip_slope
from tirefriction_ros.core.tonering import RingMemory
from tirefriction_ros.interfaces import NS_PER_S
from tirefriction_ros.nodes.names import NODE_GROUPS
from tirefriction_ros.sim.drive import join_events
from tirefriction_ros.sim.scenario import load_campaign, simulate_event

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping, Sequence

    from numpy.typing import NDArray

    from tirefriction_ros.core.recording import VehicleRecording
    from tirefriction_ros.sim.scenario import Campaign, SimulatedEvent

#: Events per recording of the scaling figure (and of ``--quick``).
SCALING_EVENTS = (1, 10, 100, 1000)
SCALING_QUICK = (1, 10)
#: Offered rates of the search, Hz.
RATES_HZ = (100.0, 300.0, 1000.0, 2000.0, 3000.0)
#: The composed pipeline (the shipped estimator).
_PIPELINE = [sys.executable, '-m', 'tirefriction_ros.nodes.pipeline']
#: The layouts measured, and how each one starts: a list of commands.
LAYOUTS: dict[str, list[list[str]]] = {
    'relay': [[sys.executable, '-m', 'tirefriction_ros.tools.bench_live', 'relay']],
    'composed': [_PIPELINE],
    'separate': [[sys.executable, '-m', f'tirefriction_ros.nodes.{name}'] for name in (
        'wheel_speed_node', 'slip_estimator_node', 'mu_max_classifier_node')],
    'composed_dds': [[sys.executable, '-m', 'tirefriction_ros.tools.bench_live',
                      'dds-composed']],
    # and `uncorrected_params`, the state file of the rings (`layout_setup`)
    'composed_uncorrected': [_PIPELINE],
    'composed_known_rings': [_PIPELINE],
}
#: The layouts of a full run; the two below run with ``tone_ring``.
DEFAULT_LAYOUTS = ('relay', 'composed', 'separate', 'composed_dds')
#: The composed pipeline with the measurement refinements off (`uncorrected_config`) ...
UNCORRECTED_LAYOUT = 'composed_uncorrected'
#: ... and the shipped one with the vehicle's rings known, from a ring state file.
KNOWN_RINGS_LAYOUT = 'composed_known_rings'
#: Every process under test: no rate limit in the validator (the publisher's stamps are
#: its send times, which may come closer than half of 100 Hz), quiet logs.
ROS_ARGS = ['--ros-args', '-p', 'ingestion.nominal_rate_hz:=10000.0', '--log-level', 'warn']
#: Silence after the last message of a trial, s, before it counts as complete.
QUIET_S = 1.0
#: Pause between trials, s: longer than every max_gap_s, so each trial starts afresh.
PAUSE_S = 0.5


def uncorrected_params() -> Path:
    """``config/uncorrected_params.yaml``: the shipped parameters, the refinements off."""
    from tirefriction_ros.resources import shipped_file

    return shipped_file('config/uncorrected_params.yaml',
                        'the parameter file uncorrected_params.yaml')


def uncorrected_config() -> EstimatorConfig:
    """The shipped configuration with the measurement refinements off (`uncorrected_params`)."""
    return load_config(uncorrected_params())


def learnt_rings(events: Sequence[SimulatedEvent]) -> RingMemory:
    """The tone rings the correction learns from ``events``, in order: the vehicle's, known."""
    config = EstimatorConfig()
    memory = RingMemory(config.observer.tone_ring_teeth, len(config.wheels.names))
    for event in events:
        estimate_recording(event.recording, config, ring_memory=memory)
    return memory


def known_rings_params(folder: Path, memory: RingMemory) -> Path:
    """A parameter file and a ring state file of ``memory``, as a node writes it, in ``folder``.

    Returns the parameter file: the shipped parameters, and the state file
    (``observer.tone_ring_state_file``).
    """
    state = folder / 'tone_rings.json'
    save_state(state, memory.to_state())
    params = folder / 'known_rings_params.yaml'
    write_parameter_file(params, {node: {'observer.tone_ring_state_file': str(state)}
                                  for node, groups in NODE_GROUPS.items()
                                  if ObserverParams in groups})
    return params


def layout_config(name: str) -> EstimatorConfig:
    """The estimator configuration that layout ``name`` runs with."""
    return uncorrected_config() if name == UNCORRECTED_LAYOUT else EstimatorConfig()


@dataclasses.dataclass(frozen=True)
class LayoutSetup:
    """How a layout starts, and what its expected points are counted with."""

    #: One command per process.
    commands: list[list[str]]
    #: The estimator configuration it runs with.
    config: EstimatorConfig
    #: The tone rings it starts from (its state file's), if any.
    rings: RingMemory | None = None


def layout_setup(name: str, rings_state: Path | None = None) -> LayoutSetup:
    """`LAYOUTS` ``name``, its `layout_config`, and for `KNOWN_RINGS_LAYOUT` its rings.

    `UNCORRECTED_LAYOUT` runs with the parameter file `uncorrected_params`;
    `KNOWN_RINGS_LAYOUT` reads the ring state file ``rings_state`` (the
    node's ``observer.tone_ring_state_file``), and so do its expected points.
    """
    commands = LAYOUTS[name]
    if name == UNCORRECTED_LAYOUT:
        return LayoutSetup([[*command, '--ros-args', '--params-file', str(uncorrected_params())]
                            for command in commands], layout_config(name))
    if name != KNOWN_RINGS_LAYOUT:
        return LayoutSetup(commands, layout_config(name))
    if rings_state is None:
        msg = f'bench: {name} needs a ring state file'
        raise ValueError(msg)
    config = layout_config(name)
    rings = RingMemory.read(str(rings_state), config.observer.tone_ring_teeth,
                            len(config.wheels.names))
    return LayoutSetup([[*command, '--ros-args', '-p',
                          f'observer.tone_ring_state_file:={rings_state}']
                        for command in commands], config, rings)


# -- the machine ----------------------------------------------------------------------------

def python_speed(seconds: float = 0.3) -> float:
    """A plain-Python speed figure: iterations per second of a fixed integer-and-call loop.

    Like pystone, it measures the interpreter, not numpy; best of three.
    """

    def step(a: int, b: int) -> int:
        return (a * 31 + b) % 1_000_003

    best = 0.0
    for _ in range(3):
        n, acc = 0, 1
        start = time.perf_counter()
        while True:
            for i in range(1000):
                acc = step(acc, i)
                if acc & 1:
                    acc += 1
            n += 1000
            elapsed = time.perf_counter() - start
            if elapsed >= seconds / 3:
                break
        best = max(best, n / elapsed)
    return best


def cpu_model() -> str:
    """The CPU model from /proc/cpuinfo, or the platform's processor string."""
    with contextlib.suppress(OSError):
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    import platform

    return platform.processor() or 'unknown'


def machine() -> dict[str, Any]:
    """Cores, usable cores, CPU model, load and the plain-Python speed of this machine."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else None
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else math.nan
    return {
        'cpu_count': os.cpu_count(),
        'usable_cpus': usable,
        'cpu_model': cpu_model(),
        'load_average_1min': load,
        'python_loops_per_s': python_speed(),
        'python': sys.version.split()[0],
        'rmw': os.environ.get('RMW_IMPLEMENTATION', 'default'),
    }


# -- the held-out stream --------------------------------------------------------------------

def held_out_stream(campaign: Campaign, events: int) -> tuple[tuple[str, ...],
                                                              NDArray[np.float64]]:
    """Wheel speeds of ``events`` simulated brakings (dry, soapy, ...), trimmed to the braking.

    Each braking keeps 0.5 s before its event and 0.3 s after, so a short
    trial still holds a decision; the publisher cycles through the rows.
    """
    dry, soapy = campaign.surfaces[:2]
    specs = [s for s in campaign.events() if s.surface == dry.name][: (events + 1) // 2]
    specs += [s for s in campaign.events() if s.surface == soapy.name][: events // 2]
    config = EstimatorConfig()
    rows: list[NDArray[np.float64]] = []
    names: tuple[str, ...] = ()
    for spec in specs:
        rec = simulate_event(campaign, spec).recording
        names = tuple(rec.wheel_names)
        found, _ = estimate_recording(rec, config)
        stamps = rec.wheel_stamps_ns
        if found:
            lo = found[0].t_start_ns - NS_PER_S // 2
            hi = found[-1].t_end_ns + 3 * NS_PER_S // 10
            keep = (stamps >= lo) & (stamps <= hi)
        else:
            keep = np.ones(stamps.size, dtype=bool)
        rows.append(rec.omega_radps[keep])
    return names, np.concatenate(rows)


def rows_at(omega: NDArray[np.float64], source_hz: float, rate_hz: float,
            n: int) -> NDArray[np.float64]:
    """``n`` rows of the stream sampled at ``rate_hz``: linear interpolation in data time.

    The stream is cycled, so any count works. Offering the data at its own
    time base keeps the physics right at every rate (the differentiator and
    the event timing read the stamps, which are the send times).
    """
    grid = np.arange(omega.shape[0]) / source_hz
    t = (np.arange(n) / rate_hz) % (omega.shape[0] / source_hz)
    return np.column_stack([np.interp(t, grid, omega[:, j]) for j in range(omega.shape[1])])


def expected_points(names: tuple[str, ...], sent_ns: NDArray[np.int64],
                    rows: NDArray[np.float64], config: EstimatorConfig | None = None,
                    rings: RingMemory | None = None) -> tuple[int, NDArray[np.intp]]:
    """Slip-curve points the estimator makes offline from exactly the messages sent.

    ``config`` is the one the pipeline runs with; default the shipped one.
    ``rings``: the tone rings it starts from (a copy is used).

    Returns
    -------
    points : int
        How many.
    completed_by : ndarray of intp, shape (len(sent_ns),)
        For a point stamped ``sent_ns[i]``, the index of the message whose
        arrival completed it; -1 where no point has that stamp.
    """
    from tirefriction_ros.core.observer import SlipCurveObserver, WheelSample
    from tirefriction_ros.core.validation import WheelSpeedValidator

    config = config or EstimatorConfig()
    ingestion = dataclasses.replace(config.ingestion, nominal_rate_hz=10000.0)
    validator = WheelSpeedValidator(config.wheels, ingestion)
    observer = SlipCurveObserver(config, ring_memory=rings.copy() if rings else None)
    completed_by = np.full(sent_ns.size, -1, dtype=np.intp)
    points = 0
    for j, (stamp, row) in enumerate(zip(sent_ns.tolist(), rows, strict=True)):
        verdict = validator.check(stamp, names, row, ())
        if verdict.omega_radps is None:
            continue
        point = observer.push(WheelSample(stamp, verdict.omega_radps))
        if point is not None:
            points += 1
            i = int(np.searchsorted(sent_ns, point.stamp_ns))
            if i < sent_ns.size and sent_ns[i] == point.stamp_ns:
                completed_by[i] = j
    return points, completed_by


# -- processes ------------------------------------------------------------------------------

def proc_cpu_s(pid: int) -> float:
    """User plus system CPU time of a process so far, s (from /proc/<pid>/stat)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    # after the command name: state is field 3, utime and stime are fields 14 and 15
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Layout:
    """The processes of one layout under test."""

    def __init__(self, commands: list[list[str]]) -> None:
        self.procs = [subprocess.Popen([*c, *ROS_ARGS], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.PIPE, text=True) for c in commands]

    def cpu_s(self) -> float:
        """Summed CPU time of the layout's processes, s."""
        return sum(proc_cpu_s(p.pid) for p in self.procs)

    def alive(self) -> bool:
        """Whether every process still runs."""
        return all(p.poll() is None for p in self.procs)

    def stop(self) -> None:
        """SIGINT, then kill what does not end within 10 s."""
        import signal

        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


class Harness:
    """The outside publisher and the sink, as two spawned processes."""

    def __init__(self, names: tuple[str, ...]) -> None:
        from tirefriction_ros.tools import bench_live

        spawn = multiprocessing.get_context('spawn')
        self.pub_conn, pub_child = spawn.Pipe()
        self.sink_conn, sink_child = spawn.Pipe()
        self.publisher = spawn.Process(target=bench_live.publisher_main,
                                       args=(names, pub_child), daemon=True)
        self.sink = spawn.Process(target=bench_live.sink_main, args=(sink_child,), daemon=True)
        self.publisher.start()
        self.sink.start()

    def subscribers(self) -> int:
        """Subscriptions matched to the publisher."""
        self.pub_conn.send(('subscribers',))
        return int(self.pub_conn.recv())

    def publishers(self) -> dict[str, int]:
        """Publishers the sink sees, by topic."""
        self.sink_conn.send('publishers')
        return dict(self.sink_conn.recv())

    def send(self, rate_hz: float, rows: NDArray[np.float64]) -> NDArray[np.int64]:
        """Offer one message per row at ``rate_hz``; return their send stamps, ns."""
        self.pub_conn.send(('run', rate_hz, rows))
        return np.asarray(self.pub_conn.recv(), dtype=np.int64)

    def records(self) -> dict[str, NDArray[np.int64]]:
        """Everything the sink received: per output, rows of (stamp, arrival), ns."""
        self.sink_conn.send('records')
        return {k: np.asarray(v, dtype=np.int64).reshape(-1, 2)
                for k, v in self.sink_conn.recv().items()}

    def close(self) -> None:
        """Stop both processes."""
        for conn in (self.pub_conn, self.sink_conn):
            with contextlib.suppress(OSError, BrokenPipeError):
                conn.send(('stop',) if conn is self.pub_conn else 'stop')
        for proc in (self.publisher, self.sink):
            proc.join(timeout=10.0)
            if proc.is_alive():
                proc.kill()


def _wait(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            msg = f'bench: {what} timed out after {timeout_s:.0f} s'
            raise RuntimeError(msg)
        time.sleep(0.05)


def _settle(harness: Harness, key: str, expected: int, since_ns: int) -> int:
    """Wait until ``expected`` outputs stamped from ``since_ns`` arrived, or QUIET_S of none."""
    last, quiet_from = -1, time.monotonic()
    while True:
        rows = harness.records()[key]
        count = int(np.count_nonzero(rows[:, 0] >= since_ns)) if rows.size else 0
        now = time.monotonic()
        if count != last:
            last, quiet_from = count, now
        if count >= expected or now - quiet_from > QUIET_S:
            return count
        time.sleep(0.1)


# -- figures --------------------------------------------------------------------------------

def percentiles_ms(latency_ns: NDArray[np.int64]) -> dict[str, Any]:
    """p50, p99 and max of latencies, ms, with their count; None without any."""
    if latency_ns.size == 0:
        return {'count': 0, 'p50_ms': None, 'p99_ms': None, 'max_ms': None}
    ms = latency_ns / 1e6
    return {'count': int(ms.size), 'p50_ms': float(np.percentile(ms, 50)),
            'p99_ms': float(np.percentile(ms, 99)), 'max_ms': float(ms.max())}


def completion_latency(rows: NDArray[np.int64], sent: NDArray[np.int64],
                       completed_by: NDArray[np.intp]) -> NDArray[np.int64]:
    """Arrival minus the send time of the input that completed each output.

    ``completed_by[i]`` is the index in ``sent`` of the input that completed
    an output stamped ``sent[i]`` (`expected_points`; the relay's outputs
    complete themselves), -1 for none. Outputs whose stamp is no sent stamp,
    or that no input is known to complete, are left out.
    """
    if rows.size == 0 or sent.size == 0:
        return np.zeros(0, dtype=np.int64)
    index = np.searchsorted(sent, rows[:, 0])
    ok = index < sent.size
    ok[ok] = sent[index[ok]] == rows[ok, 0]
    done = np.full(index.size, -1, dtype=np.intp)
    done[ok] = completed_by[index[ok]]
    ok &= done >= 0
    return rows[ok, 1] - sent[done[ok]]


def decision_latency(decisions: NDArray[np.int64], points: NDArray[np.int64],
                     sent: NDArray[np.int64], completed_by: NDArray[np.intp],
                     ) -> NDArray[np.int64]:
    """Latency of each decision from the input that completed the point which ended it.

    A decision is stamped with its event's last sample; the event ended on
    the next slip-curve point, which input ``completed_by`` names completed.
    """
    if decisions.size == 0 or points.size == 0:
        return np.zeros(0, dtype=np.int64)
    stamps = np.sort(points[:, 0])
    after = np.searchsorted(stamps, decisions[:, 0], side='right')
    ok = after < stamps.size
    trigger = np.column_stack([stamps[after[ok]], decisions[ok, 1]])
    return completion_latency(trigger, sent, completed_by)


def _in_trial(rows: NDArray[np.int64], sent: NDArray[np.int64]) -> NDArray[np.int64]:
    if rows.size == 0:
        return rows
    keep = (rows[:, 0] >= sent[0]) & (rows[:, 0] <= sent[-1])
    return rows[keep]


def measure_layout(name: str, harness: Harness,
                   stream: tuple[tuple[str, ...], NDArray[np.float64], float],
                   rates_hz: Sequence[float], n: int, idle_s: float,
                   setup: LayoutSetup | None = None) -> dict[str, Any]:
    """Start one layout, run the rate search against it, stop it; return its figures.

    ``setup`` defaults to `layout_setup` of ``name``.
    """
    setup = setup or layout_setup(name)
    key = 'relay' if name == 'relay' else 'slip_curve'
    topic = '/bench/relay' if name == 'relay' else '/tirefriction/slip_curve'
    layout = Layout(setup.commands)
    trials: dict[str, dict[str, Any]] = {}
    all_sent: list[NDArray[np.int64]] = []
    sents: dict[str, NDArray[np.int64]] = {}
    completions: dict[str, NDArray[np.intp]] = {}
    try:
        _wait(lambda: harness.subscribers() >= 1 and harness.publishers()[topic] >= 1
              and layout.alive(), 60.0, f'discovery of {name}')
        # a warm-up run, until the whole chain delivers
        _wait(lambda: _warm_up(harness, key, stream[1]), 60.0, f'warm-up of {name}')
        per_message_100: float | None = None
        for rate in sorted(rates_hz):
            rows = rows_at(stream[1], stream[2], rate, n)
            time.sleep(PAUSE_S)
            cpu0, wall0 = layout.cpu_s(), time.monotonic()
            sent = harness.send(rate, rows)
            # the estimator's own count from the same messages, made offline, and which
            # message completed each point; a relayed message completes itself
            expected, completed_by = ((n, np.arange(n, dtype=np.intp)) if name == 'relay'
                                      else expected_points(stream[0], sent, rows,
                                                           setup.config, setup.rings))
            delivered = _settle(harness, key, expected, int(sent[0]))
            cpu_s, wall_s = layout.cpu_s() - cpu0, time.monotonic() - wall0
            all_sent.append(sent)
            sents[f'{rate:g}'] = sent
            completions[f'{rate:g}'] = completed_by
            per_message = delivered / n
            if per_message_100 is None:
                per_message_100 = per_message
            trials[f'{rate:g}'] = {
                'rate_hz': rate,
                'achieved_hz': (n - 1) / max((sent[-1] - sent[0]) / NS_PER_S, 1e-9),
                'sent': n,
                'expected': expected,
                'delivered': delivered,
                'lossless': delivered == expected and delivered > 0,
                'delivered_per_message': per_message,
                'per_message_ratio_to_lowest_rate': (
                    per_message / per_message_100 if per_message_100 else math.nan),
                'cpu_us_per_message': 1e6 * cpu_s / n,
                'cpu_share_of_a_core': cpu_s / wall_s,
            }
            lossless = trials[f'{rate:g}']['lossless']
            if not lossless and rate >= 1000.0:
                break
        time.sleep(PAUSE_S)
        cpu0, wall0 = layout.cpu_s(), time.monotonic()
        time.sleep(idle_s)
        idle = (layout.cpu_s() - cpu0) / (time.monotonic() - wall0)
        records = harness.records()
        if not layout.alive():
            msg = f'bench: a process of {name} died: {_stderr(layout)}'
            raise RuntimeError(msg)
    finally:
        layout.stop()
    # the trials follow each other: their messages in order, each trial's indices shifted
    sent_all = np.concatenate(all_sent)
    offsets = np.cumsum([0, *(s.size for s in all_sent)])[:-1]
    completed_all = np.concatenate([np.where(c >= 0, c + o, -1) for c, o in zip(
        completions.values(), offsets, strict=True)])
    for label, trial in trials.items():
        sent = sents[label]
        outputs = _in_trial(records[key], sent)
        latency: dict[str, Any] = {
            key: percentiles_ms(completion_latency(outputs, sent, completions[label]))}
        if name != 'relay':
            decisions = _in_trial(records['decision'], sent)
            latency['decision'] = percentiles_ms(decision_latency(
                decisions, records['slip_curve'], sent_all, completed_all))
        trial['latency'] = latency
    lossless_rates = [t['rate_hz'] for t in trials.values() if t['lossless']]
    # the highest rate below which every rate was lossless
    # the rate actually offered counts: a starved publisher offers less than it was asked
    highest = 0.0
    for t in trials.values():
        if not t['lossless']:
            break
        highest = min(t['rate_hz'], t['achieved_hz'])
    at_100 = trials.get('100', {})
    return {
        'processes': len(setup.commands),
        'trials': trials,
        'highest_lossless_hz': highest,
        'lossless_rates_hz': lossless_rates,
        'cpu_us_per_message_100hz': at_100.get('cpu_us_per_message', math.nan),
        'idle_cpu_share_of_a_core': idle,
    }


def measure_paired(names: Sequence[str], harness: Harness,
                   stream: tuple[tuple[str, ...], NDArray[np.float64], float],
                   rates_hz: Sequence[float], n: int,
                   setups: Mapping[str, LayoutSetup] | None = None) -> dict[str, Any]:
    """Run the relay and the pipeline layouts ``names`` at once on the same messages.

    All take every message of the one publisher, in the same seconds of the
    same machine, so a busy spell slows them alike: their CPU per message
    and their latencies compare fairly even when the machine is shared.
    Each pipeline layout must publish its own slip curve, so ``names`` holds
    one pipeline unless the others publish elsewhere (a comparison of two
    builds of one layout does not: their points would mix). ``setups`` holds
    each layout's `LayoutSetup` (default: `layout_setup`).
    """
    chosen = {name: (setups or {}).get(name) or layout_setup(name) for name in names}
    layouts = {'relay': Layout(LAYOUTS['relay'])}
    layouts.update({name: Layout(setup.commands) for name, setup in chosen.items()})
    rates: dict[str, dict[str, Any]] = {}
    try:
        _wait(lambda: harness.subscribers() >= len(layouts) and all(
            count >= 1 for count in harness.publishers().values())
              and all(x.alive() for x in layouts.values()), 60.0,
              f'discovery of relay and {", ".join(names)}')
        _wait(lambda: _warm_up(harness, 'slip_curve', stream[1]), 60.0, 'warm-up')
        for rate in sorted(rates_hz):
            rows = rows_at(stream[1], stream[2], rate, n)
            time.sleep(PAUSE_S)
            cpu0 = {name: x.cpu_s() for name, x in layouts.items()}
            sent = harness.send(rate, rows)
            first = chosen[names[0]]
            expected, completed_by = expected_points(stream[0], sent, rows, first.config,
                                                     first.rings)
            _settle(harness, 'slip_curve', expected * len(names), int(sent[0]))
            _settle(harness, 'relay', n, int(sent[0]))
            cpu = {name: x.cpu_s() - cpu0[name] for name, x in layouts.items()}
            records = harness.records()
            both: dict[str, Any] = {}
            for name in layouts:
                key, completing, expect = (
                    ('relay', np.arange(n, dtype=np.intp), n) if name == 'relay'
                    else ('slip_curve', completed_by, expected))
                outputs = _in_trial(records[key], sent)
                both[name] = {
                    'expected': expect,
                    'delivered': int(outputs.shape[0]),
                    'cpu_us_per_message': 1e6 * cpu[name] / n,
                    'latency': percentiles_ms(completion_latency(outputs, sent, completing)),
                }
                if name != 'relay':
                    ceiling = both['relay']
                    both[name]['cpu_ratio_to_relay'] = (
                        both[name]['cpu_us_per_message'] / ceiling['cpu_us_per_message'])
                    p99, relay_p99 = both[name]['latency']['p99_ms'], ceiling['latency']['p99_ms']
                    both[name]['p99_minus_relay_ms'] = (
                        p99 - relay_p99 if p99 is not None and relay_p99 is not None else None)
            rates[f'{rate:g}'] = both
        dead = [name for name, x in layouts.items() if not x.alive()]
        if dead:
            msg = f'bench: a process of {dead} died: ' + ' '.join(
                _stderr(layouts[name]) for name in dead)
            raise RuntimeError(msg)
    finally:
        for x in layouts.values():
            x.stop()
    return {'layouts': list(layouts), 'rates': rates}


def _warm_up(harness: Harness, key: str, omega: NDArray[np.float64]) -> bool:
    # twice the differentiator window: the first slip-curve point needs one whole window
    sent = harness.send(100.0, omega[:2 * EstimatorConfig().observer.derivative_window])
    time.sleep(0.5)
    rows = harness.records()[key]
    return bool(rows.size and np.any(rows[:, 0] >= sent[0]))


def _stderr(layout: Layout) -> str:
    out = []
    for p in layout.procs:
        if p.poll() is not None and p.stderr is not None:
            out.append(p.stderr.read().strip().splitlines()[-1:] or [''])
    return '; '.join(line for lines in out for line in lines)


def run_live(campaign: Campaign, *, messages: int, rates_hz: Sequence[float],
             layouts: Sequence[str], events: int, idle_s: float,
             paired: Sequence[str] = (),
             paired_rates_hz: Sequence[float] = (100.0, 1000.0),
             rings: RingMemory | None = None) -> dict[str, Any]:
    """Measure every layout against the relay with one publisher and one sink.

    Then each layout of ``paired`` runs at the same time as the relay
    (`measure_paired`), at ``paired_rates_hz``. `KNOWN_RINGS_LAYOUT` starts
    from a ring state file of ``rings``, written afresh for each run.
    """
    os.environ.setdefault('ROS_DOMAIN_ID', str(101 + os.getpid() % 100))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    names, omega = held_out_stream(campaign, events)
    harness = Harness(names)
    results: dict[str, Any] = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:

            def setup(name: str) -> LayoutSetup:
                if name != KNOWN_RINGS_LAYOUT or rings is None:
                    return layout_setup(name)
                # the node writes what it learns back: each run starts from the same rings
                state = Path(tmp) / 'tone_rings.json'
                save_state(state, rings.to_state())
                return layout_setup(name, state)

            for name in layouts:
                results[name] = measure_layout(
                    name, harness, (names, omega, campaign.sensors.sample_rate_hz), rates_hz,
                    messages, idle_s, setup(name))
            side_by_side = {name: measure_paired(
                [name], harness, (names, omega, campaign.sensors.sample_rate_hz),
                paired_rates_hz, messages, {name: setup(name)}) for name in paired}
    finally:
        harness.close()
    relay = results.get('relay')
    if relay is not None:
        for name, result in results.items():
            if name == 'relay':
                continue
            result['highest_lossless_ratio_to_relay'] = (
                result['highest_lossless_hz'] / relay['highest_lossless_hz']
                if relay['highest_lossless_hz'] > 0 else math.nan)
            result['cpu_ratio_to_relay_100hz'] = (
                result['cpu_us_per_message_100hz'] / relay['cpu_us_per_message_100hz'])
    return {
        'messages_per_rate': messages,
        'rates_hz': list(rates_hz),
        'stream_rows': int(omega.shape[0]),
        'layouts': results,
        'side_by_side': side_by_side,
    }


# -- offline --------------------------------------------------------------------------------

def _best_of(repeats: int, work: Callable[[], Any]) -> float:
    """Shortest wall time of ``repeats`` runs, s: the least disturbed by other load."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def run_offline(campaign: Campaign, repeats: int) -> dict[str, Any]:
    """The estimator, bag reading and the simulator against real time; RLS against refits."""
    spec = campaign.events()[0]
    config = EstimatorConfig()
    sim_s = _best_of(repeats, lambda: simulate_event(campaign, spec))
    recording: VehicleRecording = simulate_event(campaign, spec).recording
    samples = recording.wheel_stamps_ns.size
    data_s = recording.duration_s
    # the streaming pipeline of the live nodes, and the vectorised one of `evaluate`
    estimate_s = _best_of(repeats, lambda: estimate_streaming(recording, config))
    vectorised_s = _best_of(repeats, lambda: estimate_recording(recording, config))
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        write_recording(bag, recording)
        read_s = _best_of(repeats, lambda: read_recording(bag, config.wheels.names))
    rng = np.random.default_rng(0)
    mu = -np.linspace(0, 0.4, 100) + rng.normal(0, 0.01, 100)
    s = mu / 30.0 + rng.normal(0, 0.001, 100)

    def recursive() -> None:
        rls = RecursiveSlipSlope()
        for m, y in zip(mu, s, strict=True):
            rls.update(m, y)
            rls.estimate()

    def batch() -> None:
        for i in range(2, mu.size + 1):
            fit_slip_slope(mu[:i], s[:i])

    rls_s = _best_of(repeats, recursive)
    batch_s = _best_of(repeats, batch)
    return {
        'samples': samples,
        'recorded_s': data_s,
        'estimator_real_time_factor': data_s / estimate_s,
        'estimator_samples_per_s': samples / estimate_s,
        'vectorised_estimator_samples_per_s': samples / vectorised_s,
        'vectorised_vs_streaming': estimate_s / vectorised_s,
        'bag_read_real_time_factor': data_s / read_s,
        'simulator_real_time_factor': data_s / sim_s,
        'rls_vs_batch_refit_speedup': batch_s / rls_s,
        'repeats': repeats,
    }


#: A whole process that only decodes every message of a folder of bags with mcap_ros2.
DECODE_MCAP_ROS2 = """
import sys
from pathlib import Path
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
n = 0
for path in sorted(Path(sys.argv[1]).rglob('*.mcap')):
    with path.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _ in reader.iter_decoded_messages():
            n += 1
print(n)
"""
#: The same with rosbags.
DECODE_ROSBAGS = """
import sys
from pathlib import Path
from rosbags.highlevel import AnyReader
n = 0
for bag in sorted({p.parent for p in Path(sys.argv[1]).rglob('metadata.yaml')}):
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            n += 1
print(n)
"""


def distinct_events(campaign: Campaign, count: int) -> list[SimulatedEvent]:
    """``count`` simulated brakings of the campaign, alternating its first two surfaces."""
    surfaces = [surface.name for surface in campaign.surfaces[:2]]
    by_surface = [[s for s in campaign.events() if s.surface == name] for name in surfaces]
    specs = [by_surface[i % len(by_surface)][i // len(by_surface)] for i in range(count)]
    return [simulate_event(campaign, spec) for spec in specs]


def drive_of(events: Sequence[SimulatedEvent], count: int) -> VehicleRecording:
    """One recording of ``count`` brakings: ``events`` over and over, 1 s apart."""
    return join_events([events[i % len(events)] for i in range(count)]).recording


def _bag_messages(bag: Path) -> int:
    from mcap.reader import make_reader

    total = 0
    for path in bag.glob('*.mcap'):
        with path.open('rb') as stream:
            summary = make_reader(stream).get_summary()
        if summary is not None and summary.statistics is not None:
            total += summary.statistics.message_count
    return total


def run_offline_processes(events: Sequence[SimulatedEvent], bags: int, events_per_bag: int,
                          repeats: int, *, tone_ring: bool = False,
                          rings: RingMemory | None = None) -> dict[str, Any]:
    """``tirefriction evaluate`` on a folder of bags against bare decoding, as whole processes.

    The folder holds ``bags`` copies of one drive of ``events_per_bag``
    brakings (``events`` replayed in turn), so that reading and estimating,
    not start-up, take the time. Each command is a fresh process (start-up
    and imports included), and evaluate runs with its default workers (every
    core); the commands take turns, ``repeats`` rounds, and the fastest run
    of each counts. A ratio above 1 means
    evaluate is the faster. With ``tone_ring``, evaluate also runs with
    `uncorrected_params`, which turns the measurement refinements off, and
    with ``rings`` once more, each bag starting from those rings as a node's
    state file keeps them (`known_rings_params`).
    """
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / 'bags'
        folder.mkdir()
        first = folder / 'drive_000'
        write_recording(first, drive_of(events, events_per_bag))
        for i in range(1, bags):
            shutil.copytree(first, folder / f'drive_{i:03d}')
            (folder / f'drive_{i:03d}' / 'drive_000.mcap').rename(
                folder / f'drive_{i:03d}' / f'drive_{i:03d}.mcap')
            metadata = folder / f'drive_{i:03d}' / 'metadata.yaml'
            metadata.write_text(metadata.read_text().replace('drive_000', f'drive_{i:03d}'))
        messages = _bag_messages(first) * bags
        commands = {
            'evaluate': [sys.executable, '-m', 'tirefriction_ros.cli', 'evaluate', str(folder),
                         '--quiet', '--json', str(Path(tmp) / 'evaluate.json')],
            'decode_mcap_ros2': [sys.executable, '-c', DECODE_MCAP_ROS2, str(folder)],
            'decode_rosbags': [sys.executable, '-c', DECODE_ROSBAGS, str(folder)],
        }
        if tone_ring:
            commands['evaluate_uncorrected'] = [
                *commands['evaluate'][:-1], str(Path(tmp) / 'evaluate_uncorrected.json'),
                '--params', str(uncorrected_params())]
            if rings is not None:
                commands['evaluate_known_rings'] = [
                    *commands['evaluate'][:-1], str(Path(tmp) / 'evaluate_known.json'),
                    '--params', str(known_rings_params(Path(tmp), rings))]
        # each round runs every command once, so that a busy spell of the machine slows
        # them alike; the fastest round of each counts
        runs: dict[str, list[float]] = {name: [] for name in commands}
        for _ in range(repeats):
            for name, command in commands.items():
                start = time.perf_counter()
                subprocess.run(command, check=True, capture_output=True, timeout=1800)
                runs[name].append(time.perf_counter() - start)
        seconds = {name: min(times) for name, times in runs.items()}
    from tirefriction_ros.tools.evaluate import default_workers

    return {
        'bags': bags,
        'events_per_bag': events_per_bag,
        'messages': messages,
        'evaluate_workers': default_workers(),
        **{f'{name}_s': value for name, value in seconds.items()},
        'evaluate_vs_mcap_ros2': seconds['decode_mcap_ros2'] / seconds['evaluate'],
        'evaluate_vs_rosbags': seconds['decode_rosbags'] / seconds['evaluate'],
        **({f'{name}_vs_mcap_ros2': seconds['decode_mcap_ros2'] / seconds[name]
            for name in ('evaluate_uncorrected', 'evaluate_known_rings') if name in seconds}),
    }


def loglog_slope(x: Sequence[float], y: Sequence[float]) -> float:
    """The least-squares slope of log(y) against log(x): the exponent of y ~ x**p.

    Examples
    --------
    >>> round(loglog_slope([1, 10, 100], [2.0, 20.0, 200.0]), 9)
    1.0
    """
    slope, _ = np.polyfit(np.log(np.asarray(x, dtype=float)),
                          np.log(np.asarray(y, dtype=float)), 1)
    return float(slope)


def run_scaling(events: Sequence[SimulatedEvent], counts: Sequence[int],
                repeats: int, config: EstimatorConfig | None = None,
                rings: RingMemory | None = None) -> dict[str, Any]:
    """`estimate_recording` time against the number of events in one recording.

    Each recording replays ``events`` in turn, 1 s apart (`drive_of`), so a
    thousand brakings cost a few simulations. Recordings of up to 10 events
    take the fastest of ``repeats`` runs, longer ones one run. The exponent is
    the log-log slope of time against events: 1 is linear. ``config``:
    default the shipped one. ``rings``: each recording starts from a copy of
    these tone rings (known, as a node's state file keeps them), not afresh.
    """
    config = config or EstimatorConfig()
    seconds, found, samples = [], [], []
    for count in counts:
        recording = drive_of(events, count)
        estimates: list[Any] = []

        def work(recording: VehicleRecording = recording, out: list[Any] = estimates) -> None:
            memory = None if rings is None else rings.copy()
            out[:] = estimate_recording(recording, config, ring_memory=memory)[0]

        seconds.append(_best_of(repeats if count <= 10 else 1, work))
        found.append(len(estimates))
        samples.append(int(recording.wheel_stamps_ns.size))
    return {
        'events': list(counts),
        'events_found': found,
        'samples': samples,
        'seconds': seconds,
        'seconds_per_event': [t / n for t, n in zip(seconds, counts, strict=True)],
        'exponent': loglog_slope(counts, seconds) if len(counts) > 1 else math.nan,
    }


# -- the whole bench ------------------------------------------------------------------------

def _paper_campaign() -> Path:
    """The shipped paper campaign, from the source tree or the installed share directory."""
    from tirefriction_ros.resources import campaign_path

    return campaign_path('paper')


def run_bench(repeats: int = 3, campaign_path: Path | None = None, *, quick: bool = False,
              live: bool = True, messages: int | None = None,
              rates_hz: Sequence[float] | None = None,
              layouts: Sequence[str] | None = None,
              tone_ring: bool = False) -> dict[str, Any]:
    """Measure everything; return the figures as a JSON-ready mapping.

    Parameters
    ----------
    repeats : int, optional
        Runs of each offline figure; the fastest counts. Default 3.
    campaign_path : Path, optional
        Campaign of the simulated data. Default: the paper campaign.
    quick : bool, optional
        A short run for tests: one braking, 100 Hz and 1 kHz only, 200
        messages (too few for a whole braking, so no decision), no
        DDS-composed comparison, one offline repeat.
    live : bool, optional
        Measure the live layouts. Default True.
    messages : int, optional
        Messages per rate. Default 4000, a whole braking at 1 kHz (200 with
        ``quick``).
    rates_hz : sequence of float, optional
        Offered rates. Default `RATES_HZ` (100 and 1000 with ``quick``).
    layouts : sequence of str, optional
        Keys of `LAYOUTS`. Default `DEFAULT_LAYOUTS` (no ``composed_dds``
        with ``quick``), and with ``tone_ring`` `UNCORRECTED_LAYOUT` and (not
        with ``quick``) `KNOWN_RINGS_LAYOUT`. Each
        composed pipeline among them also runs at the same time as the
        relay, at 100 Hz and 1 kHz (`measure_paired`).
    tone_ring : bool, optional
        Also measure with the measurement refinements off: `evaluate`
        (``evaluate_uncorrected`` in ``offline_processes``), the scaling
        (``scaling_uncorrected``) and `UNCORRECTED_LAYOUT` live; and the
        shipped estimator once more with the vehicle's rings known
        (``*_known_rings``). Default False.
    """
    campaign = load_campaign(campaign_path or _paper_campaign())
    if quick:
        repeats = 1
    document: dict[str, Any] = {'machine': machine(), 'quick': quick}
    document['offline'] = run_offline(campaign, repeats)
    events = distinct_events(campaign, 1 if quick else 4)
    # the vehicle's rings as a node would have learnt them, from a braking of its own
    rings = (learnt_rings([simulate_event(campaign, campaign.events()[-1])])
             if tone_ring or KNOWN_RINGS_LAYOUT in (layouts or ()) else None)
    document['offline_processes'] = run_offline_processes(
        events, bags=2 if quick else 8, events_per_bag=2 if quick else 12,
        repeats=1 if quick else 3, tone_ring=tone_ring, rings=rings)
    counts = SCALING_QUICK if quick else SCALING_EVENTS
    document['scaling'] = run_scaling(events, counts, repeats)
    if tone_ring:
        document['scaling_uncorrected'] = run_scaling(events, counts, repeats,
                                                      uncorrected_config())
        document['scaling_known_rings'] = run_scaling(events, counts, repeats, rings=rings)
    if live:
        chosen = tuple(layouts or (('relay', 'composed', 'separate') if quick
                                   else DEFAULT_LAYOUTS))
        if tone_ring:
            # the rings known only in a full run: a quick one holds too few samples to place them
            extra = (UNCORRECTED_LAYOUT,) if quick else (UNCORRECTED_LAYOUT, KNOWN_RINGS_LAYOUT)
            chosen = (*chosen, *(name for name in extra if name not in chosen))
        document['live'] = run_live(
            campaign,
            messages=messages or (200 if quick else 4000),
            rates_hz=tuple(rates_hz or ((100.0, 1000.0) if quick else RATES_HZ)),
            layouts=chosen,
            events=1 if quick else 2,
            idle_s=1.0 if quick else 3.0,
            # each composed pipeline once more, at the same time as the relay
            paired=tuple(name for name in chosen if name in (
                'composed', UNCORRECTED_LAYOUT, KNOWN_RINGS_LAYOUT)),
            rings=rings,
        )
    return document


def _num(value: Any, spec: str) -> str:
    return '-' if value is None or (isinstance(value, float) and not math.isfinite(value)) \
        else format(value, spec)


def format_bench(document: dict[str, Any]) -> str:
    """The figures as text tables."""
    m = document['machine']
    off = document['offline']
    lines = [
        f"machine: {m['cpu_model']}, {m['cpu_count']} cores ({m['usable_cpus']} usable), "
        f"load {m['load_average_1min']:.1f}, Python {m['python']}: "
        f"{m['python_loops_per_s'] / 1e6:.2f} M loops/s",
        f"offline: one braking of {off['samples']} samples, {off['recorded_s']:.2f} s; "
        f"estimator {off['estimator_real_time_factor']:.0f}x real time "
        f"({off['estimator_samples_per_s']:.0f} samples/s streaming, "
        f"{off['vectorised_estimator_samples_per_s']:.0f} samples/s vectorised: "
        f"{off['vectorised_vs_streaming']:.0f}x), bag read "
        f"{off['bag_read_real_time_factor']:.0f}x, simulator "
        f"{off['simulator_real_time_factor']:.1f}x, RLS vs batch refit "
        f"{off['rls_vs_batch_refit_speedup']:.1f}x",
    ]
    proc = document.get('offline_processes')
    if proc:
        lines.append(
            f"offline, whole processes, {proc['bags']} bags of {proc['events_per_bag']} "
            f"brakings ({proc['messages']} messages): evaluate ({proc['evaluate_workers']} "
            f"workers) {proc['evaluate_s']:.2f} s, decode only with mcap_ros2 "
            f"{proc['decode_mcap_ros2_s']:.2f} s ({proc['evaluate_vs_mcap_ros2']:.2f}x), "
            f"with rosbags {proc['decode_rosbags_s']:.2f} s "
            f"({proc['evaluate_vs_rosbags']:.2f}x)")
        if 'evaluate_uncorrected_s' in proc:
            lines.append(
                f"  the refinements off (uncorrected): evaluate "
                f"{proc['evaluate_uncorrected_s']:.2f} s "
                f"({proc['evaluate_uncorrected_vs_mcap_ros2']:.2f}x mcap_ros2)")
        if 'evaluate_known_rings_s' in proc:
            lines.append(
                f"  shipped, the rings known (a node's state file): evaluate "
                f"{proc['evaluate_known_rings_s']:.2f} s "
                f"({proc['evaluate_known_rings_vs_mcap_ros2']:.2f}x mcap_ros2)")
    for key, label in (('scaling', ''), ('scaling_uncorrected', ', the refinements off'),
                       ('scaling_known_rings', ', shipped, the rings known')):
        scaling = document.get(key)
        if scaling:
            pairs = ', '.join(f'{n}: {t:.3g} s' for n, t in zip(
                scaling['events'], scaling['seconds'], strict=True))
            lines.append(f"scaling{label}, estimate_recording against events per recording: "
                         f"{pairs}; exponent {_num(scaling['exponent'], '.2f')}")
    live = document.get('live')
    if live:
        lines.append(f"live: {live['messages_per_rate']} messages per rate")
        header = (f"{'layout':<26}{'procs':>6}{'lossless Hz':>12}{'x relay':>8}"
                  f"{'CPU us/msg':>11}{'x relay':>8}{'idle %':>7}"
                  f"{'slip p50/p99/max ms (100 Hz | 1 kHz)':>42}"
                  f"{'decision p99 ms':>16}")
        lines.append(header)
        for name, r in live['layouts'].items():
            key = 'relay' if name == 'relay' else 'slip_curve'
            cells = []
            for rate in ('100', '1000'):
                t = r['trials'].get(rate)
                lat = t['latency'][key] if t else {}
                cells.append('/'.join(_num(lat.get(k), '.2f') for k in (
                    'p50_ms', 'p99_ms', 'max_ms')))
            decision = '-'
            t = r['trials'].get('1000') or r['trials'].get('100')
            if t and 'decision' in t['latency']:
                decision = ' | '.join(
                    _num(r['trials'][rate]['latency']['decision']['p99_ms'], '.2f')
                    for rate in ('100', '1000') if rate in r['trials'])
            lines.append(
                f"{name:<26}{r['processes']:>6}{r['highest_lossless_hz']:>12.0f}"
                f"{_num(r.get('highest_lossless_ratio_to_relay'), '.2f'):>8}"
                f"{r['cpu_us_per_message_100hz']:>11.0f}"
                f"{_num(r.get('cpu_ratio_to_relay_100hz'), '.2f'):>8}"
                f"{100 * r['idle_cpu_share_of_a_core']:>7.1f}"
                f"{' | '.join(cells):>42}{decision:>16}")
        for name, pair in live.get('side_by_side', {}).items():
            lines.append(f'{name} and the relay at the same time, on the same messages:')
            lines.append(f"{'rate Hz':>8}{'CPU us/msg relay':>18}{' ' + name:>12}{'x relay':>8}"
                         f"{'slip p50/p99/max ms':>22}{'relay p50/p99/max ms':>22}")
            for rate, both in pair['rates'].items():
                cells = ['/'.join(_num(both[k]['latency'].get(q), '.2f') for q in (
                    'p50_ms', 'p99_ms', 'max_ms')) for k in (name, 'relay')]
                lines.append(
                    f"{rate:>8}{both['relay']['cpu_us_per_message']:>18.0f}"
                    f"{both[name]['cpu_us_per_message']:>12.0f}"
                    f"{both[name]['cpu_ratio_to_relay']:>8.2f}{cells[0]:>22}{cells[1]:>22}")
        for name, r in live['layouts'].items():
            per_rate = ', '.join(
                f"{t['rate_hz']:g} Hz ({t['achieved_hz']:.0f}): {t['delivered']}/{t['sent']}"
                for t in r['trials'].values())
            lines.append(f'  {name}: {per_rate}')
    return '\n'.join(lines)
