from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.paramfile import load_config, read_parameter_file, write_parameter_file
from tirefriction_ros.core.params import (
    GROUPS,
    ClassifierParams,
    EstimatorConfig,
    EventParams,
    ObserverParams,
    VehicleParams,
    WheelParams,
)
from tirefriction_ros.nodes.names import NODE_GROUPS, node_parameters

ROOT = Path(__file__).resolve().parents[2]


def test_defaults_validate_and_round_trip_through_flat_names() -> None:
    config = EstimatorConfig()
    assert EstimatorConfig.from_flat(config.to_flat()) == config


@pytest.mark.parametrize(('group', 'kwargs', 'match'), [
    (VehicleParams, {'mass_kg': -1.0}, 'vehicle.mass_kg'),
    (VehicleParams, {'mass_kg': float('nan')}, 'finite'),
    (VehicleParams, {'mass_kg': 150.0, 'wheel_mass_kg': 40.0}, 'wheel_mass_kg'),
    (WheelParams, {'names': ('a', 'b', 'c')}, '4 distinct'),
    (WheelParams, {'braked': ('wheel_xx',)}, 'wheels.braked'),
    (WheelParams, {'braked': ('wheel_rl',)}, 'must not share'),
    (ObserverParams, {'derivative_window': 20}, 'odd'),
    (EventParams, {'mu_end': 0.2, 'mu_start': 0.1}, 'mu_end'),
    (ClassifierParams, {'k_mean': (1.0,)}, 'k_mean'),
    (ClassifierParams, {'k_threshold': (30.0, 20.0)}, 'k_threshold'),
    (ClassifierParams, {'mu_cut': 3.0}, 'mu_cut'),
])
def test_invalid_values_name_the_parameter(group: type, kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        group(**kwargs)


def test_from_flat_checks_types_and_names() -> None:
    with pytest.raises(ConfigError, match=r'classifier\.mu_cut must be of type float'):
        EstimatorConfig.from_flat({'classifier.mu_cut': 'high'})
    with pytest.raises(ConfigError, match=r"unknown parameters \['classifier\.mucut'\]"):
        EstimatorConfig.from_flat({'classifier.mucut': 0.3})
    with pytest.raises(ConfigError, match='must be of type bool'):
        EstimatorConfig.from_flat({'observer.use_imu': 1})
    # names of other nodes' settings are not the estimator's business
    assert EstimatorConfig.from_flat({'output': 'x.bag'}) == EstimatorConfig()


def test_parameter_file_round_trip(tmp_path: Path) -> None:
    config = EstimatorConfig(classifier=ClassifierParams(mu_cut=0.3, k_threshold=(25.5,)))
    path = tmp_path / 'p.yaml'
    write_parameter_file(path, node_parameters(config), header='calibrated\nfor a test')
    text = path.read_text()
    assert text.startswith('# calibrated\n# for a test\n')
    tree = yaml.safe_load(text)
    assert set(tree) == set(NODE_GROUPS)
    assert all(set(body) == {'ros__parameters'} for body in tree.values())
    assert load_config(path) == config


def test_nested_parameter_files_are_flattened(tmp_path: Path) -> None:
    path = tmp_path / 'nested.yaml'
    path.write_text('mu_max_classifier_node:\n  ros__parameters:\n'
                    '    classifier:\n      mu_cut: 0.35\n')
    assert load_config(path).classifier.mu_cut == 0.35


@pytest.mark.parametrize(('text', 'match'), [
    ('', 'must map node names'),
    ('node: {a: 1}', 'no ros__parameters'),
    (': : :', 'cannot be read'),
])
def test_bad_parameter_files(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=match):
        read_parameter_file(path)


def test_missing_parameter_file() -> None:
    with pytest.raises(ConfigError, match='does not exist'):
        read_parameter_file('/nonexistent/p.yaml')


def test_every_field_has_a_description_and_numbers_have_ranges() -> None:
    for group in GROUPS:
        for name, default, meta in group.specs():
            assert meta['description'], name
            if isinstance(default, (int, float)) and not isinstance(default, bool):
                assert meta['low'] is not None and meta['high'] is not None, name


def test_shipped_parameter_files_load() -> None:
    files = sorted((ROOT / 'config').glob('*params*.yaml'))
    for path in files:
        load_config(path)
    assert ROOT / 'config' / 'uncorrected_params.yaml' in files


def test_the_uncorrected_parameter_file_turns_off_the_refinements_and_their_calibration() -> None:
    shipped = load_config(None)
    off = load_config(ROOT / 'config' / 'uncorrected_params.yaml')
    assert shipped.observer.tone_ring_correction and shipped.observer.matched_slip
    assert shipped.classifier.trust_curvature
    changed = {name for name, value in off.to_flat().items()
               if shipped.to_flat()[name] != value}
    # the measurement, and the class statistics calibrated on what it measures
    assert changed == {
        'observer.tone_ring_correction', 'observer.matched_slip', 'classifier.trust_curvature',
        'classifier.k_mean', 'classifier.k_std', 'classifier.k_threshold',
        'classifier.shape_mean', 'classifier.shape_cov', 'classifier.shape_noise_cov',
        'traction.k_mean', 'traction.k_std', 'traction.k_threshold', 'traction.k_noise_std'}
    assert not (off.observer.tone_ring_correction or off.observer.matched_slip
                or off.classifier.trust_curvature)
