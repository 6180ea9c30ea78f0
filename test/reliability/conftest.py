"""The bad-input catalogue: fixtures, and the summary printed at the end of the run.

Each catalogue test takes the `catalogue` fixture and tells it what the
answer to its bad input was: ``correct`` (the right result, for example no
event at standstill, or the decision of the clean data), ``undecided`` or
``invalid`` with the reason. The summary counts the tests' actual outcomes:
a test that fails on an assertion counts as a wrong answer, a test that
fails on any other exception as a crash.
"""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from collections.abc import Generator

    from _pytest.terminal import TerminalReporter

#: Answer kinds a catalogue test may record.
ANSWERS = ('correct', 'undecided', 'invalid')

_outcomes: Counter[str] = Counter()
_examples: Counter[str] = Counter()


class Catalogue:
    """What one catalogue test answered; read by the summary."""

    def __init__(self, item: pytest.Item) -> None:
        self.item = item
        self.answers: list[tuple[str, str]] = []

    def answer(self, kind: str, reason: str = '') -> None:
        """Record the answer to the input: ``kind`` in `ANSWERS`, with the reason."""
        if kind not in ANSWERS:
            msg = f'answer kind must be one of {ANSWERS}, got {kind!r}'
            raise ValueError(msg)
        if kind != 'correct' and not reason:
            msg = f'an {kind} answer needs its reason'
            raise ValueError(msg)
        self.answers.append((kind, reason))

    def example(self) -> None:
        """Count one generated example of a property-based test."""
        _examples[self.item.nodeid] += 1


@pytest.fixture
def catalogue(request: pytest.FixtureRequest) -> Catalogue:
    """The recorder of this test's answers."""
    recorder = Catalogue(request.node)
    request.node.stash[_KEY] = recorder
    return recorder


_KEY = pytest.StashKey[Catalogue]()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    recorder = item.stash.get(_KEY, None)
    if recorder is None or report.when != 'call':
        return report
    _outcomes['inputs'] += 1
    if report.passed:
        kinds = {kind for kind, _ in recorder.answers} or {'correct'}
        # an input that was answered undecided or invalid at least once counts so
        _outcomes['correct' if kinds == {'correct'} else 'undecided or invalid'] += 1
    elif call.excinfo is not None and _only_assertions(call.excinfo.value):
        _outcomes['wrong'] += 1
    else:
        _outcomes['crashes'] += 1
    return report


def _only_assertions(err: BaseException) -> bool:
    """Whether ``err`` is a failed assertion, or a group of only those (hypothesis)."""
    if isinstance(err, BaseExceptionGroup):
        return all(_only_assertions(e) for e in err.exceptions)
    return isinstance(err, AssertionError)


def pytest_terminal_summary(terminalreporter: TerminalReporter) -> None:
    if not _outcomes['inputs']:
        return
    o = _outcomes
    terminalreporter.write_sep('-', 'bad-input catalogue')
    terminalreporter.write_line(
        f"inputs tried {o['inputs']} ({sum(_examples.values())} generated examples): "
        f"correct {o['correct']}, undecided or invalid with a reason "
        f"{o['undecided or invalid']}, wrong {o['wrong']}, crashes {o['crashes']}"
    )
