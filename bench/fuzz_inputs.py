"""Fuzz the input boundaries: wheel-speed checks, foreign reports, mappings, bags, parameters.

Each target takes hypothesis-generated input and states what must hold:

- ``validator``: `WheelSpeedValidator.check` with arbitrary names, values and
  stamps never raises; an accepted sample has one finite speed per wheel in
  ``[0, max_speed_radps]`` and a stamp after the last accepted one (or a
  restart, more than ``ingestion.max_gap_s`` before it); every
  message is counted once (accepted + dropped = checked);
- ``converter``: `WheelConverter.convert` on messages with any value of the
  fields' types never raises, and tick speeds are finite;
- ``mappings``: `mappings_from_dict` on arbitrary YAML-like trees, and
  `load_wheel_mappings` on them written as a file, give mappings or a
  `ConfigError`, nothing else;
- ``bag``: `read_recording` on a small valid bag with random byte flips or a
  truncation gives a recording or a one-line `BagFormatError`, nothing else;
- ``params``: `EstimatorConfig.from_flat` with arbitrary values gives a
  config or a `ConfigError`.

The suite (``test/reliability/test_fuzz.py``) runs each target for a few
dozen examples. This script runs them in rounds of fresh random examples,
round-robin, for ``--minutes`` (default 10), and reports each target's
examples and every distinct failure (the shrunk input and the exception)::

    nice -n 10 python bench/fuzz_inputs.py [--minutes 10] [--targets validator,bag]
"""

from __future__ import annotations

import argparse
import contextlib
import random
import shutil
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tirefriction_ros.bagio.errors import BagFormatError
from tirefriction_ros.bagio.foreign import (
    WheelConverter,
    load_wheel_mappings,
    mappings_from_dict,
)
from tirefriction_ros.bagio.reader import read_recording
from tirefriction_ros.bagio.writer import write_recording
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.params import EstimatorConfig, IngestionParams, WheelParams
from tirefriction_ros.core.recording import VehicleRecording
from tirefriction_ros.core.validation import DropReason, WheelSpeedValidator

if TYPE_CHECKING:
    from collections.abc import Callable

WHEELS = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
SPEED = 'dbw_ford_msgs/msg/WheelSpeedReport'
TICKS = 'dbw_ford_msgs/msg/WheelPositionReport'
FIELDS = ('front_left', 'front_right', 'rear_left', 'rear_right')
#: Examples run per target, by name (the fuzz job reports them).
EXAMPLES: Counter[str] = Counter()

# --- strategies -----------------------------------------------------------------------------

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
near_float = st.one_of(st.floats(-400.0, 400.0), any_float)
name = st.one_of(st.sampled_from(WHEELS), st.text(max_size=12))
stamp = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.integers(0, 2**31 * 10**9),
    st.integers(1_700_000_000 * 10**9, 1_700_000_100 * 10**9),
)


@st.composite
def wheel_messages(draw: st.DrawFn) -> tuple[int, list[str], list[float], list[float]]:
    """One JointState's content: names with speeds and angles, any lengths."""
    names = draw(st.one_of(
        st.permutations(WHEELS).map(list),
        st.lists(name, max_size=7),
    ))
    n = len(names)
    lengths = st.one_of(st.just(n), st.integers(0, n + 2))
    velocity = draw(st.lists(near_float, max_size=9))
    velocity = (velocity * (n + 1))[:draw(lengths)] if velocity else []
    position = draw(st.lists(near_float, max_size=9))
    position = (position * (n + 1))[:draw(lengths)] if position else []
    return draw(stamp), names, velocity, position


def _ingestion(source: str, max_speed: float) -> IngestionParams:
    return IngestionParams(source=source, max_speed_radps=max_speed)


yaml_scalar = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**70), 2**70), any_float,
    st.text(max_size=10),
    st.sampled_from(['speed', 'ticks', 'header.stamp', 'header', 'front_left', *WHEELS]),
)
yaml_key = st.one_of(
    st.sampled_from(['mappings', 'kind', 'wheels', 'scale', 'ticks_per_rev', 'stamp',
                     SPEED, TICKS, *WHEELS]),
    st.text(max_size=8), st.integers(-3, 3),
)
yaml_tree = st.recursive(
    yaml_scalar,
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(yaml_key, children, max_size=5),
    ),
    max_leaves=25,
)


@st.composite
def mapping_documents(draw: st.DrawFn) -> Any:
    """Mapping documents, mostly near the valid one, some anything at all."""
    base: dict[str, Any] = {
        'kind': draw(st.sampled_from(['speed', 'ticks'])),
        'wheels': dict(zip(WHEELS, FIELDS, strict=True)),
    }
    for key in draw(st.lists(st.sampled_from(
            ['kind', 'wheels', 'scale', 'ticks_per_rev', 'stamp', 'extra']), max_size=3)):
        base[key] = draw(yaml_tree)
    if draw(st.booleans()):
        wheels = dict(base['wheels']) if isinstance(base['wheels'], dict) else {}
        wheels[draw(yaml_key)] = draw(yaml_tree)
        base['wheels'] = wheels
    near = {'mappings': {draw(st.sampled_from([SPEED, TICKS, 'x/msg/Y'])): base}}
    return draw(st.one_of(st.just(near), yaml_tree))


param_value = st.one_of(
    yaml_scalar,
    st.lists(st.one_of(st.floats(-10, 100), any_float, st.text(max_size=5)), max_size=5),
    st.lists(st.sampled_from([*WHEELS, 'x', '']), max_size=5),
)

# --- targets --------------------------------------------------------------------------------


def check_validator(source: str, max_speed: float,
                    messages: list[tuple[int, list[str], list[float], list[float]]]) -> None:
    """Messages through one validator: no exception, sane verdicts, exact counters."""
    EXAMPLES['validator'] += 1
    v = WheelSpeedValidator(WheelParams(), _ingestion(source, max_speed))
    last: int | None = None
    for stamp_ns, names, velocity, position in messages:
        verdict = v.check(stamp_ns, names, velocity, position)
        if verdict.accepted:
            omega = verdict.omega_radps
            assert omega is not None
            assert omega.shape == (4,), omega.shape
            assert np.all(np.isfinite(omega)), omega
            assert np.all((omega >= 0.0) & (omega <= max_speed)), omega
            # stamps rise, unless a step back by more than max_gap_s restarted the stream
            if verdict.restarted:
                assert last is not None and stamp_ns < last - v.ingestion.max_gap_s * 1e9
            else:
                assert last is None or stamp_ns > last, (stamp_ns, last)
            last = stamp_ns
        elif verdict.restarted and verdict.reason is DropReason.PRIMING:
            last = None  # the new stream's reference angle, not an accepted sample
        else:
            assert verdict.reason is not None
    assert v.accepted + v.dropped == len(messages)


def _report(kind: str, values: list[Any], sec: int, nanosec: int) -> SimpleNamespace:
    fields = dict(zip(FIELDS, values, strict=True))
    header = SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id='')
    return SimpleNamespace(header=header, **fields)


def check_converter(stream: tuple[str, list[tuple[list[Any], int, int]]]) -> None:
    """A stream of foreign reports through one converter."""
    EXAMPLES['converter'] += 1
    kind, reports = stream
    mappings = load_wheel_mappings()
    mapping = mappings[SPEED if kind == 'speed' else TICKS]
    converter = WheelConverter(mapping)
    for values, sec, nanosec in reports:
        sample = converter.convert(_report(kind, values, sec, nanosec))
        assert sample.names == mapping.names
        if kind == 'ticks':
            assert np.all(np.isfinite(sample.velocity)), sample
            assert np.all(np.isfinite(sample.position)), sample
        else:
            assert sample.velocity.shape == (4,)


def check_mappings(tree: Any) -> None:
    """A mapping document: mappings or a ConfigError, from a dict and from a file."""
    EXAMPLES['mappings'] += 1
    with contextlib.suppress(ConfigError):
        mappings_from_dict(tree)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'mapping.yaml'
        try:
            path.write_text(yaml.safe_dump(tree, allow_unicode=True))
        except yaml.YAMLError:
            return
        with contextlib.suppress(ConfigError):
            load_wheel_mappings(path)


def check_params(values: dict[str, Any]) -> None:
    """Arbitrary parameter values: a config or a ConfigError."""
    EXAMPLES['params'] += 1
    flat = EstimatorConfig().to_flat()
    flat.update(values)
    with contextlib.suppress(ConfigError):
        EstimatorConfig.from_flat(flat)


def _small_recording() -> VehicleRecording:
    n = 60
    t = np.arange(n, dtype=np.int64) * 10_000_000 + 1_700_000_000_000_000_000
    omega = np.full((n, 4), 60.0) + np.linspace(0.0, 1.0, n)[:, None]
    return VehicleRecording(
        wheel_names=WHEELS, wheel_stamps_ns=t, omega_radps=omega,
        imu_stamps_ns=t[::2].copy(), imu_accel_mps2=np.linspace(-1.0, 0.0, t[::2].size),
        truth_mu_max=0.9,
    )


_TEMPLATE: dict[str, Path] = {}


def template_bag() -> Path:
    """A small valid bag, written once per process."""
    if 'bag' not in _TEMPLATE:
        root = Path(tempfile.mkdtemp(prefix='tirefriction-fuzz-'))
        write_recording(root / 'bag', _small_recording())
        _TEMPLATE['bag'] = root / 'bag'
    return _TEMPLATE['bag']


def check_bag(target: str, flips: list[tuple[float, int]], truncate: float | None) -> None:
    """A damaged copy of a valid bag: a recording or a BagFormatError, nothing else."""
    EXAMPLES['bag'] += 1
    template = template_bag()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        shutil.copytree(template, bag)
        (mcap,) = bag.glob('*.mcap')
        if target == 'lone':
            victim = Path(tmp) / 'lone.mcap'
            shutil.copy(mcap, victim)
            opened = victim
        else:
            victim = bag / 'metadata.yaml' if target == 'metadata' else mcap
            opened = bag
        data = bytearray(victim.read_bytes())
        for where, xor in flips:
            data[int(where * (len(data) - 1))] ^= xor
        if truncate is not None:
            del data[int(truncate * len(data)):]
        victim.write_bytes(bytes(data))
        try:
            read_recording(opened)
        except BagFormatError as err:
            assert '\n' not in str(err), str(err)  # one line for the user


# --- hypothesis wrappers (the suite applies its own small settings) -------------------------

validator_args = (
    st.sampled_from(['velocity', 'position']),
    st.floats(1.0, 1e4),
    st.lists(wheel_messages(), max_size=12),
)


@st.composite
def foreign_reports(draw: st.DrawFn) -> tuple[str, list[tuple[list[Any], int, int]]]:
    """A kind and a stream of reports with any value of the fields' types."""
    kind = draw(st.sampled_from(['speed', 'ticks']))
    # speed fields are float32 in the message (any float64 here), ticks are int16
    value = any_float if kind == 'speed' else st.integers(-(2**15), 2**15 - 1)
    reports = draw(st.lists(st.tuples(
        st.lists(value, min_size=4, max_size=4),
        st.integers(-(2**31), 2**31 - 1),
        st.integers(0, 2**32 - 1),
    ), max_size=8))
    return kind, reports


converter_args = (foreign_reports(),)
bag_args = (
    st.sampled_from(['mcap', 'lone', 'metadata']),
    st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=6),
    st.one_of(st.none(), st.floats(0.0, 1.0)),
)
params_args = (st.dictionaries(
    st.sampled_from(sorted(EstimatorConfig().to_flat())), param_value, max_size=4),)

TARGETS: dict[str, tuple[Callable[..., None], tuple[Any, ...]]] = {
    'validator': (check_validator, validator_args),
    'converter': (check_converter, converter_args),
    'mappings': (check_mappings, (mapping_documents(),)),
    'bag': (check_bag, bag_args),
    'params': (check_params, params_args),
}


def hypothesis_test(target: str, **options: Any) -> Callable[[], None]:
    """The target as a hypothesis test with ``options`` as its settings."""
    function, args = TARGETS[target]
    options.setdefault('deadline', None)
    options.setdefault('suppress_health_check', list(HealthCheck))
    return settings(**options)(given(*args)(function))


def _signature(err: BaseException) -> str:
    frames = traceback.extract_tb(err.__traceback__)
    where = next((f for f in reversed(frames) if 'tirefriction_ros' in f.filename), None)
    place = f'{Path(where.filename).name}:{where.lineno}' if where else '?'
    return f'{type(err).__name__} at {place}'


def run(minutes: float, targets: list[str], seed: int) -> dict[str, Any]:
    """Fuzz ``targets`` round-robin for ``minutes``; return examples and findings."""
    deadline = time.monotonic() + 60.0 * minutes
    rng = random.Random(seed)
    findings: dict[str, dict[str, str]] = {}
    rounds = 0
    while time.monotonic() < deadline:
        for target in targets:
            if time.monotonic() >= deadline:
                break
            test = hypothesis_test(target, max_examples=200, database=None,
                                   derandomize=False, print_blob=False)
            test = _seeded(test, rng.getrandbits(64))
            try:
                test()
            except Exception as err:  # a finding: record the shrunk case, go on
                key = f'{target}: {_signature(err)}'
                if key not in findings:
                    text = ''.join(traceback.format_exception_only(err)).strip()
                    findings[key] = {'target': target, 'error': text[-800:],
                                     'notes': '\n'.join(getattr(err, '__notes__', []))[-800:]}
                    print(f'FOUND {key}\n{text[-400:]}', file=sys.stderr, flush=True)
        rounds += 1
    return {'minutes': minutes, 'rounds': rounds, 'examples': dict(EXAMPLES),
            'findings': findings}


def _seeded(test: Callable[[], None], seed: int) -> Callable[[], None]:
    from hypothesis import seed as hypothesis_seed
    return hypothesis_seed(seed)(test)


def main(argv: list[str] | None = None) -> int:
    """Run the fuzz job and print its report; exit 1 if something was found."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0, help='how long (10)')
    parser.add_argument('--targets', default=','.join(TARGETS),
                        help=f'comma-separated, of {sorted(TARGETS)}')
    parser.add_argument('--seed', type=int, default=0, help='seed of the rounds (0)')
    args = parser.parse_args(argv)
    targets = [t for t in args.targets.split(',') if t]
    unknown = sorted(set(targets) - set(TARGETS))
    if unknown:
        parser.error(f'unknown targets {unknown}')
    t0 = time.monotonic()
    result = run(args.minutes, targets, args.seed)
    wall = time.monotonic() - t0
    print(f'fuzz: {wall / 60:.1f} min, {result["rounds"]} rounds, examples '
          + ', '.join(f'{k} {v}' for k, v in sorted(result['examples'].items())))
    if not result['findings']:
        print('findings: none')
    for key, finding in result['findings'].items():
        print(f'FINDING {key}\n  {finding["error"]}\n  {finding["notes"]}')
    return 1 if result['findings'] else 0


if __name__ == '__main__':
    sys.exit(main())
