from __future__ import annotations

import math
import shutil
from typing import TYPE_CHECKING

import numpy as np
import pytest
import yaml

from tirefriction_ros.bagio import (
    BagFormatError,
    RoadEstimateRecord,
    bag_topics,
    make_typestore,
    msg_defs_dir,
    read_estimates,
    read_recording,
    resolve_bag,
    write_estimates,
    write_recording,
)
from tirefriction_ros.core.recording import VehicleRecording

if TYPE_CHECKING:
    from pathlib import Path

WHEELS = ('front_left', 'front_right', 'rear_left', 'rear_right')
T0_NS = 1_700_000_000_123_456_789


def make_recording(
    rng: np.random.Generator, *, imu: bool = True, ref: bool = True, truth: float | None = 0.8
) -> VehicleRecording:
    n = 120
    # 10 ms steps with jitter, so stamps use the full nanosecond range
    wheel_stamps = T0_NS + np.cumsum(rng.integers(9_000_000, 11_000_000, n)).astype(np.int64)
    imu_stamps = T0_NS + np.cumsum(rng.integers(4_000_000, 6_000_000, 2 * n)).astype(np.int64)
    ref_stamps = T0_NS + np.cumsum(rng.integers(45_000_000, 55_000_000, n // 5)).astype(np.int64)
    return VehicleRecording(
        wheel_names=WHEELS,
        wheel_stamps_ns=wheel_stamps,
        omega_radps=rng.normal(60.0, 5.0, (n, len(WHEELS))),
        imu_stamps_ns=imu_stamps if imu else np.zeros(0, dtype=np.int64),
        imu_accel_mps2=rng.normal(-3.0, 1.0, 2 * n) if imu else np.zeros(0),
        ref_stamps_ns=ref_stamps if ref else np.zeros(0, dtype=np.int64),
        ref_speed_mps=rng.normal(20.0, 0.5, n // 5) if ref else np.zeros(0),
        truth_mu_max=truth,
    )


def assert_same(got: VehicleRecording, want: VehicleRecording) -> None:
    assert got.wheel_names == want.wheel_names
    for name in ('wheel_stamps_ns', 'imu_stamps_ns', 'ref_stamps_ns'):
        assert getattr(got, name).dtype == np.int64, name
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    for name in ('omega_radps', 'imu_accel_mps2', 'ref_speed_mps'):
        assert getattr(got, name).dtype == np.float64, name
        # CDR stores float64 bit for bit: exact equality, no tolerance
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    assert got.truth_mu_max == want.truth_mu_max


@pytest.mark.parametrize(
    ('imu', 'ref', 'truth'),
    [(True, True, 0.8), (False, False, None), (True, False, 0.3), (False, True, None)],
)
def test_round_trip(tmp_path: Path, imu: bool, ref: bool, truth: float | None) -> None:
    rec = make_recording(np.random.default_rng(1), imu=imu, ref=ref, truth=truth)
    write_recording(tmp_path / 'bag', rec)
    assert_same(read_recording(tmp_path / 'bag'), rec)
    topics = set(bag_topics(tmp_path / 'bag'))
    assert ('/vehicle/imu' in topics) == imu
    assert ('/vehicle/reference_speed' in topics) == ref
    assert ('/vehicle/truth/mu_max' in topics) == (truth is not None)


def test_reordered_wheel_names(tmp_path: Path) -> None:
    rec = make_recording(np.random.default_rng(2))
    write_recording(tmp_path / 'bag', rec)
    names = ('rear_right', 'front_left', 'rear_left')
    got = read_recording(tmp_path / 'bag', wheel_names=names)
    assert got.wheel_names == names
    np.testing.assert_array_equal(got.omega_radps, rec.columns(names))
    np.testing.assert_array_equal(got.omega_radps[:, 1], rec.omega_radps[:, 0])


def test_wheel_columns_mapped_by_name_per_message(tmp_path: Path) -> None:
    """Messages whose name order differs, or that lack a wheel, are handled per message."""
    rng = np.random.default_rng(3)
    store = make_typestore()
    from rosbags.rosbag2 import StoragePlugin, Writer

    joint_state = store.types['sensor_msgs/msg/JointState']
    header = store.types['std_msgs/msg/Header']
    time = store.types['builtin_interfaces/msg/Time']
    omega = rng.normal(50.0, 2.0, (3, 2))
    layouts = [(['a', 'b'], omega[0]), (['b', 'a'], omega[1, ::-1]), (['a'], omega[2, :1])]
    with Writer(tmp_path / 'bag', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/vehicle/wheel_speeds', joint_state.__msgtype__,
                                     typestore=store)
        for i, (names, velocity) in enumerate(layouts):
            msg = joint_state(
                header=header(stamp=time(sec=10 + i, nanosec=5), frame_id='base_link'),
                name=names, position=np.zeros(0), velocity=np.ascontiguousarray(velocity),
                effort=np.zeros(0),
            )
            writer.write(conn, (10 + i) * 10**9 + 5, store.serialize_cdr(msg, msg.__msgtype__))
    got = read_recording(tmp_path / 'bag')
    assert got.wheel_names == ('a', 'b')
    np.testing.assert_array_equal(got.wheel_stamps_ns, [10 * 10**9 + 5, 11 * 10**9 + 5])
    np.testing.assert_array_equal(got.omega_radps, omega[:2])
    only_a = read_recording(tmp_path / 'bag', wheel_names=['a'])
    np.testing.assert_array_equal(only_a.omega_radps[:, 0], omega[:, 0])
    with pytest.raises(BagFormatError, match="no /vehicle/wheel_speeds message with all of"):
        read_recording(tmp_path / 'bag', wheel_names=['c'])


def test_lone_mcap_file_reads_like_its_directory(tmp_path: Path) -> None:
    rec = make_recording(np.random.default_rng(4))
    write_recording(tmp_path / 'bag', rec)
    mcap_file = tmp_path / 'bag' / 'bag.mcap'
    assert resolve_bag(mcap_file) == mcap_file
    assert_same(read_recording(mcap_file), read_recording(tmp_path / 'bag'))
    backwards = WHEELS[::-1]
    assert_same(read_recording(mcap_file, backwards), read_recording(tmp_path / 'bag', backwards))
    moved = tmp_path / 'elsewhere.mcap'
    shutil.copy(mcap_file, moved)
    assert_same(read_recording(moved), rec)
    assert bag_topics(moved) == bag_topics(tmp_path / 'bag')


def test_messages_in_time_order_with_truth_every_100ms(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    rec = make_recording(np.random.default_rng(5))
    write_recording(tmp_path / 'bag', rec)
    with AnyReader([tmp_path / 'bag']) as reader:
        log = [(c.topic, t) for c, t, _ in reader.messages()]
    stamps = [t for _, t in log]
    assert stamps == sorted(stamps)
    truth = np.array([t for topic, t in log if topic == '/vehicle/truth/mu_max'])
    t0, t1 = rec.wheel_stamps_ns[0], rec.wheel_stamps_ns[-1]
    np.testing.assert_array_equal(truth, np.arange(t0, t1 + 1, 100_000_000))
    # every bag timestamp is its message's header stamp
    wheel_log = np.array([t for topic, t in log if topic == '/vehicle/wheel_speeds'])
    np.testing.assert_array_equal(wheel_log, rec.wheel_stamps_ns)


def test_labels_go_to_custom_data(tmp_path: Path) -> None:
    rec = make_recording(np.random.default_rng(6))
    write_recording(tmp_path / 'bag', rec, labels={'surface': 'wet', 'seed': 6})
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['custom_data'] == {'surface': '"wet"', 'seed': '6'}
    with pytest.raises(ValueError, match="label 'bad'"):
        write_recording(tmp_path / 'other', rec, labels={'bad': object()})


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    rec = make_recording(np.random.default_rng(7))
    write_recording(tmp_path / 'bag', rec)
    with pytest.raises(BagFormatError, match=r"'.*bag' exists already"):
        write_recording(tmp_path / 'bag', rec)
    with pytest.raises(BagFormatError, match='exists already'):
        write_estimates(tmp_path / 'bag', [])
    assert_same(read_recording(tmp_path / 'bag'), rec)


def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(BagFormatError, match=r"bag '.*nowhere' does not exist"):
        read_recording(tmp_path / 'nowhere')
    with pytest.raises(BagFormatError, match='does not exist'):
        bag_topics(tmp_path / 'nowhere.mcap')


def test_directory_without_metadata(tmp_path: Path) -> None:
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagFormatError, match=r'without metadata\.yaml'):
        read_recording(tmp_path / 'empty')


def test_bag_without_wheel_speeds(tmp_path: Path) -> None:
    write_estimates(tmp_path / 'bag', [])
    expected = (
        r"bag '.*bag' has no wheel report: no /vehicle/wheel_speeds and no topic of a mapped "
        r"type \(dbw_ford_msgs/msg/WheelPositionReport, dbw_ford_msgs/msg/WheelSpeedReport\); "
        r"its topics are /tirefriction/evaluation/road_estimate "
        r"\(tirefriction_ros/msg/RoadEstimate\); name the wheel topic with --wheel-topic"
    )
    with pytest.raises(BagFormatError, match=expected):
        read_recording(tmp_path / 'bag')


def test_bag_with_empty_wheel_speeds(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(tmp_path / 'bag', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/vehicle/wheel_speeds', 'sensor_msgs/msg/JointState',
                              typestore=make_typestore())
    with pytest.raises(BagFormatError, match='has no messages on /vehicle/wheel_speeds'):
        read_recording(tmp_path / 'bag')


def test_invalid_inputs(tmp_path: Path) -> None:
    empty = VehicleRecording(WHEELS, np.zeros(0, dtype=np.int64), np.zeros((0, 4)))
    with pytest.raises(ValueError, match='no wheel-speed samples'):
        write_recording(tmp_path / 'bag', empty)
    assert not (tmp_path / 'bag').exists()
    rec = make_recording(np.random.default_rng(8))
    write_recording(tmp_path / 'bag', rec)
    with pytest.raises(ValueError, match='wheel_names'):
        read_recording(tmp_path / 'bag', wheel_names=['front_left', 'front_left'])
    (tmp_path / 'notes.txt').write_text('not a bag')
    with pytest.raises(BagFormatError, match=r'neither a rosbag2 directory nor an \.mcap'):
        read_recording(tmp_path / 'notes.txt')


def make_estimates(rng: np.random.Generator) -> list[RoadEstimateRecord]:
    estimates = []
    for i in range(6):
        decided = i % 3 != 2
        estimates.append(RoadEstimateRecord(
            stamp_ns=T0_NS + i * 250_000_000 + int(rng.integers(0, 1000)),
            wheel=WHEELS[i % 4],
            t_start=1.0 + i,
            t_end=1.5 + i,
            mu_cut=0.4,
            k=float(rng.uniform(10.0, 40.0)),
            delta=float(rng.normal(0.0, 0.01)),
            demand=float(rng.uniform(0.4, 0.9)),
            surface='dry' if decided else '',
            mu_max=1.0 if decided else math.nan,
            confidence=float(rng.uniform(0.5, 1.0)) if decided else 0.0,
            truth_mu_max=math.nan if i == 0 else 0.95,
            kind='traction' if i == 4 else 'braking',
            k_std=float(rng.uniform(0.5, 3.0)) if decided else math.nan,
            fused_surface='' if i == 0 else ('lubricated' if i % 2 else 'dry'),
            fused_probability=0.0 if i == 0 else float(rng.uniform(0.5, 1.0)),
            pooled_with='wheel_rl' if i == 2 else '',
        ))
    return estimates


def same_estimate(a: RoadEstimateRecord, b: RoadEstimateRecord) -> bool:
    """Field-wise equality with NaN equal to NaN."""
    fields = a.__dataclass_fields__
    return all(
        getattr(a, f) == getattr(b, f)
        or (isinstance(getattr(a, f), float) and math.isnan(getattr(a, f))
            and math.isnan(getattr(b, f)))
        for f in fields
    )


def test_estimates_round_trip(tmp_path: Path) -> None:
    estimates = make_estimates(np.random.default_rng(9))
    write_estimates(tmp_path / 'est', estimates[::-1])  # written in time order regardless
    for path in (tmp_path / 'est', tmp_path / 'est' / 'est.mcap'):
        got = read_estimates(path)
        assert len(got) == len(estimates)
        for g, e in zip(got, estimates, strict=True):
            assert same_estimate(g, e), (g, e)
    assert bag_topics(tmp_path / 'est') == {
        '/tirefriction/evaluation/road_estimate': 'tirefriction_ros/msg/RoadEstimate'
    }


#: RoadEstimate before kind, k_std, fused_surface, fused_probability and pooled_with.
FORMER_ROAD_ESTIMATE = """std_msgs/Header header
string wheel
float64 t_start
float64 t_end
float64 mu_cut
float64 k
float64 delta
float64 demand
string surface
float64 mu_max
float64 confidence
float64 truth_mu_max
"""


def test_estimates_written_before_the_later_fields_read_with_their_defaults(
        tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    name = 'tirefriction_ros/msg/RoadEstimate'
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(FORMER_ROAD_ESTIMATE, name))
    stamp = store.types['builtin_interfaces/msg/Time'](sec=3, nanosec=5)
    header = store.types['std_msgs/msg/Header'](stamp=stamp, frame_id='base_link')
    message = store.types[name](
        header=header, wheel='wheel_fl', t_start=1.0, t_end=2.0, mu_cut=0.4, k=27.5,
        delta=0.001, demand=0.7, surface='dry', mu_max=1.0, confidence=0.9, truth_mu_max=0.95)
    with Writer(tmp_path / 'old', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/tirefriction/evaluation/road_estimate', name,
                                           typestore=store)
        writer.write(connection, 3_000_000_005, store.serialize_cdr(message, name))
    for path in (tmp_path / 'old', tmp_path / 'old' / 'old.mcap'):
        (got,) = read_estimates(path)
        assert (got.stamp_ns, got.wheel, got.k, got.surface) == (3_000_000_005, 'wheel_fl',
                                                                 27.5, 'dry')
        assert (got.kind, got.fused_surface, got.fused_probability, got.pooled_with) == (
            'braking', '', 0.0, '')
        assert math.isnan(got.k_std)


def test_estimates_empty_and_missing_topic(tmp_path: Path) -> None:
    write_estimates(tmp_path / 'est', [])
    assert read_estimates(tmp_path / 'est') == []
    write_recording(tmp_path / 'drive', make_recording(np.random.default_rng(10)))
    with pytest.raises(BagFormatError,
                       match='has no topic /tirefriction/evaluation/road_estimate'):
        read_estimates(tmp_path / 'drive')


def test_typestore_knows_project_messages() -> None:
    assert (msg_defs_dir() / 'tirefriction_ros' / 'msg' / 'RoadEstimate.msg').is_file()
    store = make_typestore()
    assert store is make_typestore()
    fields = [name for name, _ in store.fielddefs['tirefriction_ros/msg/RoadEstimate'][1]]
    assert fields == ['header', 'wheel', 't_start', 't_end', 'mu_cut', 'k', 'delta', 'demand',
                      'surface', 'mu_max', 'confidence', 'truth_mu_max', 'kind', 'k_std',
                      'fused_surface', 'fused_probability', 'pooled_with']
    assert list(RoadEstimateRecord.__dataclass_fields__) == ['stamp_ns', *fields[1:]]


def test_estimate_message_is_built_from_the_event_record(tmp_path: Path) -> None:
    from tirefriction_ros.core.classifier import Decision, undecided
    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.events import EndReason
    from tirefriction_ros.core.regression import KCutCurve

    def event(decision: Decision, k: float) -> EventEstimate:
        return EventEstimate('wheel_fl', T0_NS, T0_NS + 2_000_000_000, 0.4, k, 0.001, 0.6, 200,
                             EndReason.LOCK, decision, KCutCurve.from_fits([]))

    decided = event(Decision('dry', 1.0, 0.9), 31.5)
    blank = event(undecided('too few samples'), math.nan)
    records = [RoadEstimateRecord.from_estimate(decided, 1.0),
               RoadEstimateRecord.from_estimate(blank)]
    write_estimates(tmp_path / 'est', records)
    got = read_estimates(tmp_path / 'est')
    assert [same_estimate(g, r) for g, r in zip(got, records, strict=True)] == [True, True]
    assert got[0].stamp_ns == decided.t_end_ns
    assert (got[0].surface, got[0].k, got[0].t_start) == ('dry', 31.5, decided.t_start)
    assert got[1].surface == '' and math.isnan(got[1].k) and math.isnan(got[1].mu_max)
    assert math.isnan(got[1].truth_mu_max)


def test_brake_torque_round_trips_by_wheel_name(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    n = 50
    stamps = np.arange(1, n + 1, dtype=np.int64) * 10_000_000
    names = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
    rec = VehicleRecording(
        wheel_names=names, wheel_stamps_ns=stamps, omega_radps=rng.uniform(60, 70, (n, 4)),
        brake_stamps_ns=stamps, brake_nm=rng.uniform(0, 900, (n, 4)),
    )
    write_recording(tmp_path / 'bag', rec)
    back = read_recording(tmp_path / 'bag', ('wheel_rr', 'wheel_rl', 'wheel_fr', 'wheel_fl'))
    np.testing.assert_array_equal(back.brake_stamps_ns, stamps)
    np.testing.assert_array_equal(back.brake_nm, rec.brake_nm[:, ::-1])
