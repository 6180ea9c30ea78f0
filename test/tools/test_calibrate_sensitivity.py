"""`tirefriction calibrate`: how the decisions move with the vehicle parameters; the radius."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from campaigns import simulated_bags

from tirefriction_ros.cli import main
from tirefriction_ros.core.paramfile import load_config
from tirefriction_ros.core.params import EstimatorConfig, VehicleParams
from tirefriction_ros.core.radius import RadiusEstimate
from tirefriction_ros.tools.calibrate import (
    SENSITIVITY_PARAMETERS,
    Decisions,
    ParameterSensitivity,
    format_radius,
    format_sensitivity,
    rolling_radius,
)
from tirefriction_ros.tools.evaluate import evaluate_bags

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def labelled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulated_bags(tmp_path_factory.mktemp('sensitivity'), '--jobs', '1', seed=21,
                          counts=(5, 4))


def rows_of(report: str) -> dict[str, list[str]]:
    """The sensitivity table's cells by parameter."""
    rows = {}
    for line in report.splitlines():
        cells = line.split()
        if cells and cells[0].startswith('vehicle.'):
            rows[cells[0]] = cells[1:]
    return rows


def test_calibrate_reports_each_parameter_both_ways_and_keeps_the_report(
        labelled: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'p.yaml'
    assert main(['calibrate', str(labelled), '--out', str(out), '--sensitivity',
                 '--quiet']) == 0
    printed = capsys.readouterr().out
    rows = rows_of(printed)
    assert set(rows) == {f'vehicle.{name}' for name in SENSITIVITY_PARAMETERS}
    for name, cells in rows.items():
        # value, k_cut -/+, decisions changed -/+, wrong kept -/+, wrong recalibrated -/+
        assert len(cells) == 13 and cells[2] == cells[5] == cells[8] == cells[11] == '/', name
        assert all(re.fullmatch(r'\d+', c) for c in (cells[4], cells[6])), name
        assert int(cells[4]) <= 9 and int(cells[6]) <= 9, name
    # the slip scales with the rolling radius: a radius 10% short lowers k_cut, and by far
    # more than the mass does, which cancels from mu = F / N
    radius = rows['vehicle.wheel_radius_m']
    low, high = (float(c.rstrip('%')) for c in (radius[1], radius[3]))
    assert low < -5.0 and high > 5.0
    mass = rows['vehicle.mass_kg']
    assert max(abs(float(c.rstrip('%'))) for c in (mass[1], mass[3])) < 2.0
    # the parameter file keeps the report in its header
    assert 'sensitivity: the 9 brakings above' in out.read_text()
    # and the rolling radius the IMU gives, here the shipped car's own
    (line,) = (x for x in printed.splitlines() if 'rolling radius from the IMU' in x)
    found = float(re.search(r'IMU: ([\d.]+) m', line).group(1))
    assert found == pytest.approx(0.31, rel=0.02) and 'check' not in line


def test_sensitivity_needs_truth(labelled: Path, tmp_path: Path) -> None:
    assert main(['calibrate', str(labelled), '--out', str(tmp_path / 'p.yaml'), '--unlabelled',
                 '--sensitivity', '--quiet']) == 1


def test_decisions_error_counts_the_decided_only() -> None:
    d = Decisions(np.array([20.0, 30.0, math.nan, 31.0]), ['dry', 'dry', None, 'soapy'],
                  ['soapy', 'dry', 'dry', 'soapy'])
    assert d.error == pytest.approx(1 / 3)
    assert math.isnan(Decisions(np.array([math.nan]), [None], ['dry']).error)


def test_format_sensitivity_puts_the_two_changes_side_by_side() -> None:
    nominal = Decisions(np.array([20.0, 30.0]), ['soapy', 'dry'], ['soapy', 'dry'])
    rows = [ParameterSensitivity('vehicle.wheel_radius_m', 0.31, 1.1, 0.12, 1, 0.5, 0.0),
            ParameterSensitivity('vehicle.wheel_radius_m', 0.31, 0.9, -0.125, 2, 0.5, math.nan)]
    text = format_sensitivity(nominal, rows)
    assert '(-10% / +10%); as configured 0.0% wrong of 2 decided' in text
    line = next(x for x in text.splitlines() if 'vehicle.wheel_radius_m' in x)
    assert line.split() == ['vehicle.wheel_radius_m', '0.31', '-12.5%', '/', '+12.0%',
                            '2', '/', '1', '50.0%', '/', '50.0%', '-', '/', '0.0%']


def test_format_radius_asks_for_a_check_beyond_three_percent() -> None:
    vehicle = VehicleParams(wheel_radius_m=0.31)
    near = format_radius(RadiusEstimate(0.3106, 0.0004, 28), vehicle)
    assert near == ('  rolling radius from the IMU: 0.3106 m +- 0.0004 (28 bags), configured '
                    '0.31 m (+0.2%)')
    far = format_radius(RadiusEstimate(0.2917, math.nan, 1), vehicle)
    assert '0.2917 m (1 bags), configured 0.31 m (-5.9%); check vehicle.wheel_radius_m' in far
    assert 'not estimated' in format_radius(RadiusEstimate(math.nan, math.nan, 0), vehicle)


def test_rolling_radius_is_read_with_each_bag_that_is_evaluated(labelled: Path) -> None:
    bags = sorted(p for p in labelled.iterdir() if p.is_dir())
    estimate = rolling_radius(evaluate_bags(bags, EstimatorConfig(), quiet=True))
    assert estimate.recordings == len(bags) == 9
    assert estimate.radius_m == pytest.approx(0.31, rel=0.02)
    # every wheel braking: no free-rolling wheel to read the radius from
    all_wheel = EstimatorConfig().replace(wheels=dataclasses.replace(
        EstimatorConfig().wheels, braked=EstimatorConfig().wheels.names, reference=()))
    assert rolling_radius(evaluate_bags(bags, all_wheel, quiet=True)).recordings == 0


def test_fit_radius_calibrates_with_the_radius_the_imu_shows(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the compact car rolls on 0.29 m; the shipped parameters say 0.31 m
    compact = ROOT / 'config' / 'campaign_compact.yaml'
    bags = simulated_bags(tmp_path, '--jobs', '1', seed=4, counts=(3, 3), base=compact)
    written = {}
    for fit in (False, True):
        out = tmp_path / f'p_{fit}.yaml'
        options = ['--fit-radius'] if fit else []
        assert main(['calibrate', str(bags), '--out', str(out), '--quiet', *options]) == 0
        config = load_config(out)
        written[fit] = (config.vehicle.wheel_radius_m, sum(config.classifier.k_mean))
    printed = capsys.readouterr().out
    assert written[False][0] == 0.31 and 'check vehicle.wheel_radius_m' in printed
    assert written[True][0] == pytest.approx(0.29, rel=0.02) and 'calibrated with it' in printed
    # the slopes, and so the classes' means, scale with the radius (the threshold of six
    # brakings falls between two of them, and moves further)
    assert written[True][1] / written[False][1] == pytest.approx(
        written[True][0] / written[False][0], rel=0.03)
    # without a free-rolling wheel there is no radius to fit
    all_wheel = ROOT / 'config' / 'all_wheel_params.yaml'
    assert main(['calibrate', str(bags), '--out', str(tmp_path / 'x.yaml'), '--quiet',
                 '--params', str(all_wheel), '--fit-radius']) == 1
    assert '--fit-radius: no bag shows the rolling radius' in capsys.readouterr().err
