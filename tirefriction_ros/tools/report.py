"""PNG plots of an evaluation: slip curves with fits, k_cut versus mu_cut, mu_max versus k."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import matplotlib as mpl

mpl.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from matplotlib.axes import Axes

    from tirefriction_ros.core.params import ClassifierParams
    from tirefriction_ros.tools.evaluate import BagResult

COLOURS = ('tab:orange', 'tab:blue', 'tab:green', 'tab:red', 'tab:purple')


def _colour(truth: float | None, params: ClassifierParams) -> str:
    if truth is None:
        return 'tab:gray'
    index = int(np.argmin(np.abs(np.asarray(params.mu_max) - truth)))
    return COLOURS[index % len(COLOURS)]


def _legend(ax: Axes, params: ClassifierParams, truth: bool) -> None:
    if not truth:
        return
    for i, name in enumerate(params.surfaces):
        ax.plot([], [], 'o', color=COLOURS[i % len(COLOURS)], label=f'truth: {name}')
    ax.legend(loc='best', fontsize=8)


def plot_slip_curves(results: Sequence[BagResult], params: ClassifierParams, path: Path) -> None:
    """Mu versus s of every event with its fitted line s = mu/k + delta up to mu_cut."""
    events = [(r, e, t) for r in results for e, t in r.labelled() if e.samples]
    cols = max(1, min(6, math.ceil(math.sqrt(len(events) or 1))))
    rows = max(1, math.ceil(len(events) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.2 * rows), squeeze=False,
                             sharex=True, sharey=True)
    for ax in axes.flat[len(events):]:
        ax.set_visible(False)
    for ax, (result, event, truth) in zip(axes.flat, events, strict=False):
        mu = np.array([s.mu for s in event.samples])
        s = np.array([s.s for s in event.samples])
        colour = _colour(truth, params)
        ax.plot(-s, -mu, '.', ms=2, color=colour, alpha=0.6)
        if math.isfinite(event.k):
            line = np.linspace(0.0, event.mu_cut, 20)
            ax.plot(line / event.k - event.delta, line, 'k-', lw=1.2)
        label = event.decision.surface or 'undecided'
        ax.set_title(f'{result.bag}\nk={event.k:.1f} {label}', fontsize=7)
        ax.axhline(event.mu_cut, color='0.6', lw=0.6, ls='--')
        ax.set_xlim(-0.005, 0.06)
        ax.set_ylim(-0.05, 1.2)
    for ax in axes[-1]:
        ax.set_xlabel('-s')
    for ax in axes[:, 0]:
        ax.set_ylabel('-mu')
    fig.suptitle('Slip curves and fitted lines s = mu/k + delta (Eq. 6), up to mu_cut')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_k_cut(results: Sequence[BagResult], params: ClassifierParams, path: Path) -> None:
    """k_cut against mu_cut for every event (Fig. 9 of the paper)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for result in results:
        for event, truth in result.labelled():
            curve = event.curve
            ok = np.isfinite(curve.k) & (curve.n >= 5)
            ax.plot(curve.mu_cut[ok], curve.k[ok], '-', lw=0.9, color=_colour(truth, params),
                    alpha=0.8)
    ax.axvline(params.mu_cut, color='k', ls='--', lw=0.8, label=f'mu_cut = {params.mu_cut:g}')
    for threshold in params.k_threshold:
        ax.axhline(threshold, color='0.4', ls=':', lw=0.8)
    ax.set_ylim(0, 80)
    ax.set_xlim(0, 1.0)
    ax.set_xlabel('friction demand mu_cut')
    ax.set_ylabel('k_cut')
    ax.set_title('Slope of the fit versus friction demand (Fig. 9)')
    _legend(ax, params, any(r.has_truth for r in results))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_mu_max_vs_k(results: Sequence[BagResult], params: ClassifierParams, path: Path) -> None:
    """mu_max (truth when known, else the estimate) against k at mu_cut (Fig. 10)."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    truth = any(r.has_truth for r in results)
    for result in results:
        for event, mu_max in result.labelled():
            y = mu_max if mu_max is not None else event.decision.mu_max
            if y is None or not math.isfinite(event.k):
                continue
            marker = 'o' if event.decision.decided else 'x'
            ax.plot(event.k, y, marker, color=_colour(mu_max, params))
    for threshold in params.k_threshold:
        ax.axvline(threshold, color='k', ls='--', lw=0.8)
    ax.set_xlabel(f'k at mu_cut = {params.mu_cut:g}')
    ax.set_ylabel('true mu_max' if truth else 'estimated mu_max')
    ax.set_title('mu_max versus slip slope (Fig. 10); dashed: threshold')
    _legend(ax, params, truth)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(results: Sequence[BagResult], params: ClassifierParams, out: Path) -> list[Path]:
    """Write the three evaluation plots into ``out``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / 'slip_curves.png', out / 'k_cut_vs_mu_cut.png', out / 'mu_max_vs_k.png']
    plot_slip_curves(results, params, paths[0])
    plot_k_cut(results, params, paths[1])
    plot_mu_max_vs_k(results, params, paths[2])
    return paths
