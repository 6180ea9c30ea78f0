"""`tirefriction demo`: the live ROS 2 pipeline end to end, then the offline check.

Three processes run as on a vehicle computer: the synthetic vehicle playing
the paper campaign faster than real time (with /clock), the composed
estimator (`tirefriction_pipeline`), and the MCAP recorder. When the
campaign is done the recorded bag is evaluated offline, and the live
decisions (recorded from /tirefriction/road_estimate) are compared with the
offline ones, event for event.
"""

from __future__ import annotations

import bisect
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from tirefriction_ros.bagio import read_road_estimates
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.interfaces import (
    IMU_TOPIC,
    K_CUT_TOPIC,
    ROAD_ESTIMATE_TOPIC,
    TRUTH_MU_MAX_TOPIC,
    WHEEL_SPEEDS_TOPIC,
)
from tirefriction_ros.tools.evaluate import evaluate_bags, evaluation_document
from tirefriction_ros.tools.progress import Progress

if TYPE_CHECKING:
    from collections.abc import Sequence

    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.tools.evaluate import BagResult

MARKER = '.tirefriction-demo'
RECORDED = (WHEEL_SPEEDS_TOPIC, IMU_TOPIC, TRUTH_MU_MAX_TOPIC, ROAD_ESTIMATE_TOPIC, K_CUT_TOPIC)
#: The vehicle streams, made reliable and deep for the demo: at faster than real time on a
#: busy machine, best effort would drop samples, and the pipeline and the recorder would
#: then see different data.
LOSSLESS_TOPICS = (WHEEL_SPEEDS_TOPIC, IMU_TOPIC)
LOSSLESS_DEPTH = 1000
#: A line the classifier logs once per event it has decided (or left undecided).
DECISION_LOG = 'mu_max_classifier_node]: wheel_'
#: Longest wait for the pipeline to decide the last event after the vehicle is done, s.
DECISION_TIMEOUT_S = 120.0
#: Longest wait for a process to exit after SIGINT, s: the pipeline waits for its last
#: decisions to be acknowledged, and the recorder writes its backlog before it closes the bag.
STOP_TIMEOUT_S = 60.0


def executable(name: str) -> str:
    """Path of one of the package's executables: beside this Python, or on PATH."""
    beside = Path(sys.executable).with_name(name)
    found = str(beside) if beside.exists() else shutil.which(name)
    if found is None:
        msg = f'executable {name!r} not found beside {sys.executable} or on PATH'
        raise ConfigError(msg)
    return found


def prepare(out: Path) -> None:
    """Empty a previous demo's output, but never a folder the demo did not make."""
    if (out / MARKER).exists():
        shutil.rmtree(out)
    elif out.exists() and any(out.iterdir()):
        msg = f'{str(out)!r} exists and is not a demo output; choose another --out'
        raise ConfigError(msg)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).touch()


def child_environment() -> dict[str, str]:
    """The environment of the demo's ROS processes: this one's, kept on this machine."""
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # pid-derived domain: another ROS graph on this machine cannot interfere
    env.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    return env


def _ros_args(**params: Any) -> list[str]:
    args = ['--ros-args']
    for name, value in params.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ['-p', f'{name}:={text}']
    return args


def _lossless(endpoint: str) -> list[str]:
    """QoS overrides that make the vehicle streams reliable and deep at ``endpoint``."""
    args: list[str] = []
    for topic in LOSSLESS_TOPICS:
        args += ['-p', f'qos_overrides.{topic}.{endpoint}.reliability:=reliable',
                 '-p', f'qos_overrides.{topic}.{endpoint}.depth:={LOSSLESS_DEPTH}']
    return args


class _Follower:
    """Copy a process's output to its log file; count played events and decisions."""

    def __init__(self, stream: IO[str], log: Path, bar: Progress) -> None:
        self.decisions = 0
        self.thread = threading.Thread(target=self._run, args=(stream, log, bar), daemon=True)
        self.thread.start()

    def _run(self, stream: IO[str], log: Path, bar: Progress) -> None:
        with log.open('w') as sink:
            for line in stream:
                sink.write(line)
                sink.flush()
                if ': event event_' in line:
                    bar.advance(line.split(': event ')[1].split(':')[0])
                if DECISION_LOG in line:
                    self.decisions += 1


class Processes:
    """The demo's ROS processes, stopped with SIGINT in reverse order of start."""

    def __init__(self, logs: Path) -> None:
        self.logs = logs
        self.running: list[tuple[str, subprocess.Popen[str]]] = []

    def start(self, name: str, argv: Sequence[str], env: dict[str, str]) -> subprocess.Popen[str]:
        """Start one process with its output to ``logs/<name>.log``."""
        proc = subprocess.Popen(list(argv), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, env=env)
        self.running.append((name, proc))
        return proc

    def stop(self) -> None:
        """SIGINT each process, last started first; kill what does not exit in time."""
        for _, proc in reversed(self.running):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def pipeline_argv(params_file: Path | None) -> list[str]:
    """The composed pipeline's command line: sim time, lossless inputs, the parameter file."""
    return [
        executable('tirefriction_pipeline'), *_ros_args(use_sim_time=True),
        *(['--params-file', str(params_file)] if params_file is not None else []),
        *_lossless('subscription'),
    ]


def run_live(out: Path, events: int, rate: float, params_file: Path | None = None) -> Path:
    """Play the campaign through the live pipeline; return the recorded bag.

    ``params_file``, a ROS 2 parameter file, configures the pipeline's nodes.
    """
    logs = out / 'logs'
    logs.mkdir()
    bag = out / 'recording'
    env = child_environment()
    procs = Processes(logs)
    bar = Progress('live pipeline', events)
    try:
        procs.start('bag_recorder_node', [
            executable('bag_recorder_node'),
            *_ros_args(output=bag, use_sim_time=True),
            '-p', f"topics:=[{','.join(RECORDED)}]",
        ], env)
        pipeline = procs.start('tirefriction_pipeline', pipeline_argv(params_file), env)
        vehicle = procs.start('vehicle_sim_node', [
            executable('vehicle_sim_node'),
            *_ros_args(rate=rate, publish_clock=True, exit_when_done=True,
                       wait_for_subscribers=2),
            *_lossless('publisher'),
        ], env)
        followers = {p.pid: _Follower(p.stdout, logs / f'{n}.log', bar)
                     for n, p in procs.running if p.stdout is not None}
        while vehicle.poll() is None:
            for name, proc in ((n, p) for n, p in procs.running if p is not vehicle):
                if proc.poll() is not None:
                    msg = f'{name} exited with {proc.returncode}; see {logs / (name + ".log")}'
                    raise ConfigError(msg)
            time.sleep(0.2)
        if vehicle.returncode != 0:
            msg = f'vehicle_sim_node exited with {vehicle.returncode}; see {logs}'
            raise ConfigError(msg)
        # a busy machine may leave the pipeline behind the vehicle: wait for its last decision
        deadline = time.monotonic() + DECISION_TIMEOUT_S
        while followers[pipeline.pid].decisions < events and time.monotonic() < deadline:
            if pipeline.poll() is not None:
                break
            time.sleep(0.2)
    finally:
        # the last decisions reach the recorder all the same: the pipeline, stopped first,
        # waits until they are acknowledged, and the recorder writes its backlog at its stop
        procs.stop()
    return bag


def compare(live: Sequence[dict[str, str]], result: BagResult) -> tuple[int, int]:
    """Count the offline events whose live decision is the same: (agreeing, total).

    Each offline event is matched with the live decision that ends at the
    same time, so a decision missing from the recording costs one event, not
    the ones after it.
    """
    ends = sorted((float(values['t_end']), i) for i, values in enumerate(live))
    agree = 0
    for event in result.estimates:
        at = bisect.bisect_left(ends, (event.t_end - 1e-6, -1))
        if at == len(ends) or abs(ends[at][0] - event.t_end) >= 1e-6:
            continue
        values = live[ends[at][1]]
        same_surface = values['surface'] == (event.decision.surface or '')
        k_live = float(values['k']) if values['k'] else float('nan')
        same_k = abs(k_live - event.k) <= 1e-9 * abs(event.k) or (k_live != k_live
                                                                   and event.k != event.k)
        agree += same_surface and same_k
    return agree, max(len(live), len(result.estimates))


def demo(out: Path, config: EstimatorConfig, events: int, rate: float,
         params_file: Path | None = None) -> tuple[dict[str, Any], BagResult]:
    """The live run, then the offline evaluation of its bag.

    ``config`` must be what ``params_file`` gives the live nodes (the defaults
    without one). Returns the evaluation document, with the
    live-versus-offline comparison in its summary, and the offline result.
    """
    bag = run_live(out, events, rate, params_file)
    (result,) = evaluate_bags([bag], config, quiet=True)
    live = read_road_estimates(bag)
    agree, total = compare(live, result)
    document = evaluation_document([result], config)
    document['summary']['live_decisions'] = len(live)
    document['summary']['live_equals_offline'] = agree
    document['summary']['compared'] = total
    return document, result
