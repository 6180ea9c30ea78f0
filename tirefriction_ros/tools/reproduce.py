"""`tirefriction reproduce`: the paper's numbers beside ours, from the simulator.

Three anchors of Mueller, Uchanski and Hedrick (2003):

* the secant effect of the brush model (Sec. 3.1, Fig. 6);
* the paper's campaign through the estimator: k_0.4 ranges (Fig. 10) and the
  misclassification with a perfectly calibrated threshold at mu_cut 0.2 and
  0.4 (Fig. 5, Sec. 5);
* the nonlinear fit of Eq. (5), which underestimates mu_max at low demand
  (Sec. 2.2, Fig. 4).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.optimize import brentq

from tirefriction_ros.core.classifier import best_threshold
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.regression import fit_kiencke_dai
from tirefriction_ros.sim.tires import BrushTire, secant_slope
from tirefriction_ros.tools.paper import PAPER
from tirefriction_ros.tools.progress import Progress
from tirefriction_ros.tools.simulate import simulated_events

if TYPE_CHECKING:
    from pathlib import Path

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.sim.scenario import Campaign

MU_CUTS = (0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
NONLINEAR_DEMANDS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)


def secant_effect() -> dict[str, float]:
    """Brush-model slopes at mu_max 0.6 and 1.0 with one stiffness, fitted over abs(mu) < 0.4.

    The stiffness is the one that makes the mu_max = 1.0 slope equal the
    paper's 24.3; the mu_max = 0.6 slope is then a prediction.
    """
    target = PAPER['secant']['k_mu_max_1.0']
    stiffness = brentq(lambda c: secant_slope(BrushTire(1.0, c), 0.4) - target, 10.0, 60.0)
    k_wet = secant_slope(BrushTire(0.6, stiffness), 0.4)
    k_dry = secant_slope(BrushTire(1.0, stiffness), 0.4)
    return {
        'stiffness': float(stiffness),
        'k_mu_max_0.6': float(k_wet),
        'k_mu_max_1.0': float(k_dry),
        'relative_difference': float((k_dry - k_wet) / k_dry),
    }


@dataclass(frozen=True)
class CampaignRun:
    """The estimates of a simulated campaign, one main event per run."""

    surfaces: list[str]
    truth: list[float]
    events: list[EventEstimate | None]


def run_campaign(campaign: Campaign, config: EstimatorConfig, jobs: int | None = None,
                 quiet: bool = False) -> CampaignRun:
    """Simulate a campaign in memory and estimate each run's main (highest-demand) event."""
    bar = None if quiet else Progress(f'reproduce {campaign.name}', len(campaign.events()))
    surfaces, truth, events = [], [], []
    for simulated in simulated_events(campaign, jobs):
        estimates, _ = estimate_recording(simulated.recording, config)
        surfaces.append(simulated.spec.surface)
        truth.append(float(simulated.label['mu_max']))
        events.append(max(estimates, key=lambda e: e.demand) if estimates else None)
        if bar is not None:
            bar.advance(simulated.spec.name)
    return CampaignRun(surfaces, truth, events)


def slopes_at(run: CampaignRun, mu_cut: float) -> np.ndarray:
    """k_cut of each run at ``mu_cut``; NaN where the demand never got there."""
    out = []
    for event in run.events:
        if event is None or event.demand < mu_cut:
            out.append(math.nan)
            continue
        out.append(event.curve.fit_at(mu_cut).k)
    return np.asarray(out, dtype=np.float64)


def campaign_figures(run: CampaignRun, low: str = 'soapy', high: str = 'dry') -> dict[str, Any]:
    """k_0.4 ranges per surface and the best-threshold error at each mu_cut."""
    surfaces = np.asarray(run.surfaces)
    errors = {}
    thresholds = {}
    for mu_cut in MU_CUTS:
        k = slopes_at(run, mu_cut)
        fit = best_threshold(k[surfaces == low], k[surfaces == high])
        errors[f'{mu_cut:g}'] = fit.error_rate
        thresholds[f'{mu_cut:g}'] = fit.threshold
    k04 = slopes_at(run, 0.4)
    dry, soapy = k04[surfaces == high], k04[surfaces == low]

    def span(values: np.ndarray) -> list[float]:
        finite = values[np.isfinite(values)]
        return [float(finite.min()), float(finite.max())] if finite.size else [math.nan] * 2

    return {
        'events_dry': int(np.sum(surfaces == high)),
        'events_soapy': int(np.sum(surfaces == low)),
        'dry_k04': span(dry),
        'soapy_k04': span(soapy),
        'mean_k04_drop_dry_to_soapy': float(1 - np.nanmean(soapy) / np.nanmean(dry)),
        'error_mu_cut_0.2': errors['0.2'],
        'error_mu_cut_0.4': errors['0.4'],
        'threshold_mu_cut_0.4': thresholds['0.4'],
        'error_by_mu_cut': errors,
    }


def nonlinear_figures(run: CampaignRun, k0: float) -> dict[str, Any]:
    """Median ratio of the Eq. (5) mu_max estimate to the truth, by friction demand.

    The median, because a few fits at low demand are degenerate and run off
    to large values; the typical fit is what the paper describes.
    """
    ratios: dict[str, float] = {}
    demand_ratio: dict[str, float] = {}
    for demand in NONLINEAR_DEMANDS:
        values = []
        for event, truth in zip(run.events, run.truth, strict=True):
            if event is None or event.demand < demand or demand >= truth:
                continue
            pairs = [(s.mu, s.s) for s in event.samples]
            cut = next((i for i, (mu, _) in enumerate(pairs) if abs(mu) > demand), len(pairs))
            mu, s = np.asarray(pairs[:cut]).T
            values.append(fit_kiencke_dai(mu, s, k0).mu_max / truth)
        ratios[f'{demand:g}'] = float(np.nanmedian(values)) if values else math.nan
        demand_ratio[f'{demand:g}'] = float(np.median(
            [demand / t for e, t in zip(run.events, run.truth, strict=True)
             if e is not None and e.demand >= demand < t]
        ))
    return {'k0': k0, 'mu_max_ratio_by_demand': ratios, 'demand_ratio_by_demand': demand_ratio}


def monte_carlo(campaign: Campaign, config: EstimatorConfig, repeats: int,
                jobs: int | None = None, quiet: bool = False) -> dict[str, Any]:
    """The campaign's error rates over ``repeats`` further seeds.

    The paper's 28 events are one draw; a rate of 5 in 28 has a wide spread.
    Repeating the campaign with other seeds shows where the method really stands.
    """
    seeds = [campaign.seed + 1 + i for i in range(repeats)]
    low, high = campaign.surfaces[-1].name, campaign.surfaces[0].name
    figures = [
        campaign_figures(
            run_campaign(dataclasses.replace(campaign, seed=seed), config, jobs, quiet),
            low, high,
        )
        for seed in seeds
    ]

    def stats(key: str) -> dict[str, float]:
        values = np.array([f[key] for f in figures])
        return {'mean': float(values.mean()), 'std': float(values.std(ddof=1)) if values.size > 1
                else 0.0, 'min': float(values.min()), 'max': float(values.max())}

    return {'seeds': seeds, 'error_mu_cut_0.2': stats('error_mu_cut_0.2'),
            'error_mu_cut_0.4': stats('error_mu_cut_0.4')}


def reproduce(campaign: Campaign, config: EstimatorConfig, *, jobs: int | None = None,
              quiet: bool = False, repeats: int = 4) -> tuple[dict[str, Any], CampaignRun]:
    """All three anchors; return the JSON document and the campaign run (for plots).

    ``repeats`` further campaigns with other seeds give the spread of the
    error rates (`monte_carlo`).
    """
    run = run_campaign(campaign, config, jobs, quiet)
    high = campaign.surfaces[0]
    k0 = float(np.mean(high.stiffness))
    document = {
        'secant': secant_effect(),
        'campaign': campaign_figures(run, campaign.surfaces[-1].name, high.name),
        'nonlinear': nonlinear_figures(run, k0),
        'paper': PAPER,
    }
    if repeats > 0:
        document['monte_carlo'] = monte_carlo(campaign, config, repeats, jobs, quiet)
    document['table'] = comparison_rows(document)
    return document, run


def _range(values: list[float]) -> str:
    return f'[{values[0]:.1f}, {values[1]:.1f}]'


def _overlaps(ours: list[float], theirs: list[float]) -> bool:
    return ours[0] <= theirs[1] and theirs[0] <= ours[1]


def comparison_rows(document: dict[str, Any]) -> list[dict[str, str]]:
    """The side-by-side table: quantity, paper, ours, and whether they agree."""
    paper, sec, camp = document['paper'], document['secant'], document['campaign']
    ratios = document['nonlinear']['mu_max_ratio_by_demand']
    low_demand = [v for d, v in ratios.items() if float(d) <= 0.4 and math.isfinite(v)]
    high_demand = [v for d, v in ratios.items() if float(d) >= 0.6 and math.isfinite(v)]
    rows = [
        ('brush k, mu_max 1.0 (anchor)', f"{paper['secant']['k_mu_max_1.0']:.1f}",
         f"{sec['k_mu_max_1.0']:.1f}", 'anchor'),
        ('brush k, mu_max 0.6', f"{paper['secant']['k_mu_max_0.6']:.1f}",
         f"{sec['k_mu_max_0.6']:.1f}", 'prediction'),
        ('secant relative difference', '> 10%', f"{100 * sec['relative_difference']:.1f}%",
         'yes' if sec['relative_difference'] > 0.10 else 'NO'),
        ('dry k_0.4 range', _range(paper['campaign']['dry_k04']), _range(camp['dry_k04']),
         'overlaps' if _overlaps(camp['dry_k04'], paper['campaign']['dry_k04']) else 'NO'),
        ('soapy k_0.4 range', _range(paper['campaign']['soapy_k04']), _range(camp['soapy_k04']),
         'overlaps' if _overlaps(camp['soapy_k04'], paper['campaign']['soapy_k04']) else 'NO'),
        ('mean k_0.4 drop dry to soapy', '20%',
         f"{100 * camp['mean_k04_drop_dry_to_soapy']:.1f}%", ''),
        ('misclassified, mu_cut 0.4', f"{100 * paper['campaign']['error_mu_cut_0.4']:.1f}% (5/28)",
         f"{100 * camp['error_mu_cut_0.4']:.1f}%",
         'yes' if 0.05 <= camp['error_mu_cut_0.4'] <= 0.35 else 'NO'),
        ('misclassified, mu_cut 0.2', 'too noisy', f"{100 * camp['error_mu_cut_0.2']:.1f}%",
         'worse' if camp['error_mu_cut_0.2'] > camp['error_mu_cut_0.4'] else 'NO'),
    ]
    if 'monte_carlo' in document:
        mc = document['monte_carlo']
        n = len(mc['seeds'])
        for cut in ('0.4', '0.2'):
            stats = mc[f'error_mu_cut_{cut}']
            rows.append((f'  same, mean of {n} more campaigns, mu_cut {cut}', '',
                         f"{100 * stats['mean']:.1f}% +- {100 * stats['std']:.1f}", ''))
    rows += [
        ('Eq. 5 mu_max / truth, demand 0.2-0.4', 'underestimates',
         f'{np.mean(low_demand):.2f}' if low_demand else '-',
         'yes' if low_demand and np.mean(low_demand) < 0.9 else 'NO'),
        ('Eq. 5 mu_max / truth, demand 0.6-0.8', 'good above 0.5',
         f'{np.mean(high_demand):.2f}' if high_demand else '-', ''),
    ]
    return [dict(zip(('quantity', 'paper', 'ours', 'agrees'), r, strict=True)) for r in rows]


def format_rows(rows: list[dict[str, str]]) -> str:
    """Render the comparison table as text."""
    keys = ('quantity', 'paper', 'ours', 'agrees')
    widths = [max(len(k), *(len(r[k]) for r in rows)) for k in keys]
    lines = ['  '.join(k.ljust(w) for k, w in zip(keys, widths, strict=True)),
             '  '.join('-' * w for w in widths)]
    lines += ['  '.join(r[k].ljust(w) for k, w in zip(keys, widths, strict=True)) for r in rows]
    return '\n'.join(lines)


def write_reproduce_report(document: dict[str, Any], run: CampaignRun, out: Path) -> list[Path]:
    """Plots of the reproduction: Fig. 5, 6 and 10 analogues, errors and the Eq. 5 failure."""
    import matplotlib as mpl

    mpl.use('Agg')
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    # Fig. 6: secant effect
    sec = document['secant']
    fig, ax = plt.subplots(figsize=(6, 4))
    s = -np.linspace(0, 0.12, 600)
    for mu0, colour in ((0.6, 'tab:orange'), (1.0, 'tab:blue')):
        tire = BrushTire(mu0, sec['stiffness'])
        k = sec[f'k_mu_max_{mu0}']
        ax.plot(-s, -tire.mu(s), color=colour, label=f'brush, mu_max {mu0}')
        line = np.linspace(0, 0.4, 10)
        ax.plot(line / k, line, '--', color=colour, label=f'fit |mu| < 0.4: k = {k:.1f}')
    ax.axhline(0.4, color='0.6', lw=0.6)
    ax.set_xlabel('-s')
    ax.set_ylabel('-mu')
    ax.set_title('Secant effect (Fig. 6)')
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / 'secant_effect.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    # Fig. 5 and 10: mu_max versus k_0.2 and k_0.4
    surfaces = np.asarray(run.surfaces)
    truth = np.asarray(run.truth)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, mu_cut in zip(axes, (0.2, 0.4), strict=True):
        k = slopes_at(run, mu_cut)
        for name, colour in (('dry', 'tab:blue'), ('soapy', 'tab:orange')):
            sel = surfaces == name
            ax.plot(k[sel], truth[sel], 'o', color=colour, label=name)
        thr = document['campaign'].get('threshold_mu_cut_0.4') if mu_cut == 0.4 else None
        if thr is not None:
            ax.axvline(thr, color='k', ls='--', lw=0.8, label='best threshold')
        err = document['campaign']['error_by_mu_cut'][f'{mu_cut:g}']
        ax.set_title(f'mu_max vs k_{mu_cut:g}: {100 * err:.0f}% misclassified')
        ax.set_xlabel(f'k_{mu_cut:g}')
        ax.legend(fontsize=8)
    axes[0].set_ylabel('true mu_max')
    fig.tight_layout()
    paths.append(out / 'mu_max_vs_k.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    # misclassification versus demand
    errors = document['campaign']['error_by_mu_cut']
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([float(m) for m in errors], [100 * e for e in errors.values()], 'o-')
    ax.axhline(100 * PAPER['campaign']['error_mu_cut_0.4'], color='0.5', ls='--',
               label='paper, mu_cut 0.4')
    ax.set_xlabel('mu_cut')
    ax.set_ylabel('misclassified with best threshold, %')
    ax.set_title('Friction demand needed to separate the surfaces')
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / 'error_vs_mu_cut.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    # Eq. 5 failure at low demand
    ratios = document['nonlinear']['mu_max_ratio_by_demand']
    reached = document['nonlinear']['demand_ratio_by_demand']
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([float(d) for d in ratios], list(ratios.values()), 'o-', label='Eq. 5 peak (median)')
    ax.plot([float(d) for d in reached], list(reached.values()), 'k:',
            label='demand reached / mu_max')
    ax.axhline(1.0, color='0.5', ls='--')
    ax.legend(fontsize=8)
    ax.set_xlabel('friction demand used for the fit')
    ax.set_ylabel('Eq. 5 mu_max estimate / true mu_max')
    ax.set_title('Nonlinear fit of Eq. 5 underestimates at low demand (Fig. 4)')
    fig.tight_layout()
    paths.append(out / 'nonlinear_fit.png')
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths
