"""Fuzzing in the suite: each target of ``bench/fuzz_inputs.py`` for a few dozen examples.

The examples are derandomized, so every run tries the same ones; the long
job (``python bench/fuzz_inputs.py --minutes 10``) draws fresh ones.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location('fuzz_inputs', ROOT / 'bench' / 'fuzz_inputs.py')
assert _spec is not None and _spec.loader is not None
fuzz_inputs = importlib.util.module_from_spec(_spec)
sys.modules['fuzz_inputs'] = fuzz_inputs  # dataclasses look their module up
_spec.loader.exec_module(fuzz_inputs)

#: Examples per target: bounded, so the whole file stays within seconds.
EXAMPLES = {'validator': 60, 'converter': 60, 'mappings': 40, 'params': 60, 'bag': 25}


@pytest.mark.parametrize('target', sorted(EXAMPLES))
def test_fuzz_target(target: str) -> None:
    before = fuzz_inputs.EXAMPLES[target]
    test = fuzz_inputs.hypothesis_test(target, max_examples=EXAMPLES[target],
                                       derandomize=True, database=None)
    test()
    assert fuzz_inputs.EXAMPLES[target] - before >= min(10, EXAMPLES[target])
