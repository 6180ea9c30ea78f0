"""The paper's published figures, the anchors of `tirefriction reproduce`.

Mueller, Uchanski, Hedrick, ASME J. Dyn. Sys. Meas. Control 125 (2003) 607-617.
"""

from __future__ import annotations

from typing import Any

PAPER: dict[str, Any] = {
    'secant': {'k_mu_max_0.6': 21.8, 'k_mu_max_1.0': 24.3, 'relative_difference': 0.10,
               'claim': 'brush model, same stiffness, fit over |mu| < 0.4: more than 10%'},
    'campaign': {
        'events_dry': 18,
        'events_soapy': 10,
        'dry_k04': [23.0, 40.0],
        'soapy_k04': [17.0, 28.2],
        'dry_mu_max': [0.85, 1.15],
        'soapy_mu_max': [0.45, 0.75],
        'error_mu_cut_0.2': 'too noisy to separate (Fig. 5, left)',
        'error_mu_cut_0.4': 5 / 28,
        'correct_mu_cut_0.4': '23 of 28',
        'mean_k04_drop_dry_to_soapy': 0.20,
    },
    'nonlinear': {
        'claim': 'Eq. (5) underestimates mu_max unless the friction demand is above 0.5',
    },
}
