"""evaluate reports traction and braking decisions apart."""

from __future__ import annotations

from tirefriction_ros.tools.evaluate import format_summary, format_table, kind_summary

RECORD = {'bag': 'b', 'wheel': 'wheel_fl', 't_start': 1.0, 't_end': 2.0, 'mu_cut': 0.15,
          'k': 30.0, 'delta': 0.001, 'surface': 'dry', 'mu_max': 1.0, 'confidence': 1.0}


def test_per_kind_figures_and_the_kind_column() -> None:
    events = [{**RECORD, 'kind': 'braking', 'correct': True},
              {**RECORD, 'kind': 'traction', 'correct': False},
              {**RECORD, 'kind': 'traction', 'surface': None, 'correct': None}]
    assert kind_summary(events[1:]) == {'events': 2, 'decided': 1, 'scored': 1, 'correct': 0,
                                        'accuracy': 0.0}
    header = format_table(events).splitlines()[0].split()
    assert header[:3] == ['bag', 'wheel', 'kind']
    assert 'kind' not in format_table(events[:1]).splitlines()[0].split()
    summary = {'events': 3, 'bags': 1, 'decided': 2,
               'by_kind': {'braking': kind_summary(events[:1]),
                           'traction': kind_summary(events[1:])}}
    assert format_summary(summary) == ('3 events in 1 bags, 2 decided; braking: 1/1 decided, '
                                       '1/1 correct; traction: 1/2 decided, 0/1 correct')
