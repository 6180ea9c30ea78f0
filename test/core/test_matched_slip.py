"""The slip matched to mu's filter (``observer.matched_slip``) keeps the slip curve's bend."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from tirefriction_ros.core.estimator import fit_samples
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.regression import fit_slip_curvature
from tirefriction_ros.sim.scenario import load_campaign, simulate_event
from tirefriction_ros.sim.tires import make_tire

ROOT = Path(__file__).resolve().parents[2]
MU_CUT = 0.4


def tyre_bend(model: str, mu_max: float, stiffness: float) -> float:
    """b/a of the tyre's curve below MU_CUT, mu spread evenly as a crescendo braking spreads it."""
    tire = make_tire(model, mu_max, stiffness)
    s = np.linspace(0.0, -0.2, 200001)
    mu = tire.mu(s)
    inside = np.abs(mu) <= MU_CUT
    inside &= np.cumsum(~inside) == 0
    grid = -np.linspace(0.0, MU_CUT, 400)
    slip = np.interp(-grid, -mu[inside], -s[inside]) * -1.0
    fit = fit_slip_curvature(grid, slip, 0)
    return fit.curvature / fit.compliance


def test_matched_slip_reads_the_tyres_bend_on_ideal_sensors() -> None:
    """On exact rings, no road ripple and an exact timer, only the filters differ.

    The differentiator averages the deceleration, hence mu, over 0.4 s; the
    slip of the window's middle sample is not averaged, so as the brakes
    come on the pairs bend away from the tyre's curve. Averaged with the
    differentiator's weights, the slip bends with mu: on the paper car's
    first three brakings b/a measured 0.31, 0.18 and 0.30 unmatched, 0.51,
    0.36 and 0.49 matched, against the tyre's own 0.52, 0.36 and 0.52.
    """
    campaign = load_campaign(ROOT / 'config' / 'campaign_paper.yaml')
    campaign = dataclasses.replace(campaign, sensors=dataclasses.replace(
        campaign.sensors, spacing_error=0.0, load_ripple=0.0, timer_resolution_s=0.0))
    shipped = EstimatorConfig()
    # the rings are exact: nothing to correct
    plain = dataclasses.replace(shipped, observer=dataclasses.replace(
        shipped.observer, tone_ring_correction=False, matched_slip=False))
    matched = dataclasses.replace(
        plain, observer=dataclasses.replace(plain.observer, matched_slip=True))
    for spec in campaign.events()[:3]:
        recording = simulate_event(campaign, spec).recording
        truth = tyre_bend(campaign.tire_model, spec.mu_max, spec.stiffness)
        bends = []
        for config in (plain, matched):
            events, _ = estimate_recording(recording, config)
            event = max(events, key=lambda e: e.demand)
            behind = fit_samples(event.samples, event.curve.fit_at(MU_CUT).mu_cut)
            fit = fit_slip_curvature([x.mu for x in behind], [x.s for x in behind],
                                     config.observer.derivative_window)
            bends.append(fit.curvature / fit.compliance)
        unmatched, with_matching = bends
        assert abs(with_matching - truth) < 0.05, (spec.name, truth, bends)
        assert abs(unmatched - truth) > 2 * abs(with_matching - truth), (spec.name, truth, bends)
