"""`evaluate --workers N` and `--scheduler ADDRESS` give the serial results, in the same order."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from tirefriction_ros.cli import expand_bags, main
from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.params import EstimatorConfig
from tirefriction_ros.tools import evaluate
from tirefriction_ros.tools.evaluate import evaluate_fleet, evaluation_document

if TYPE_CHECKING:
    from collections.abc import Iterator

ROOT = Path(__file__).resolve().parents[2]
BAD = 'event_001_dry'


@pytest.fixture(scope='module')
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped bags, with a truncated copy of one of them in the middle."""
    out = tmp_path_factory.mktemp('fleet') / 'bags'
    shutil.copytree(ROOT / 'bags', out)
    mcap = out / 'paper' / BAD / f'{BAD}.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    return out


def document(fleet: Path, **kwargs: object) -> str:
    config = EstimatorConfig()
    result = evaluate_fleet(expand_bags([fleet]), config, quiet=True, **kwargs)  # type: ignore[arg-type]
    return json.dumps(evaluation_document(result.results, config, result.failures),
                      sort_keys=True, default=str)


@pytest.fixture(scope='module')
def serial(fleet: Path) -> str:
    """The JSON of the fleet evaluated in this process, one bag after another."""
    return document(fleet)


def test_workers_give_the_serial_results_in_order(fleet: Path, serial: str) -> None:
    assert document(fleet, workers=3) == serial
    events = json.loads(serial)['events']
    assert len(events) == 10 and json.loads(serial)['summary']['bad_bags'][0]['bag'] == BAD
    order = [b.name for b in expand_bags([fleet]) if b.name != BAD]
    seen = list(dict.fromkeys(e['bag'] for e in events))
    assert seen == [name for name in order if name in seen]


def test_workers_of_a_process_with_threads_give_the_serial_results(fleet: Path,
                                                                   serial: str) -> None:
    """A process that runs threads is not forked (their locks would be copied held)."""
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, daemon=True)
    thread.start()
    try:
        assert document(fleet, workers=2) == serial
    finally:
        stop.set()
        thread.join()


def test_strict_with_workers_stops_at_the_first_bad_bag(fleet: Path) -> None:
    config = EstimatorConfig()
    paths = expand_bags([fleet])
    result = evaluate_fleet(paths, config, quiet=True, strict=True, workers=2)
    assert [f.bag for f in result.failures] == [BAD]
    before = [p.name for p in paths[: [p.name for p in paths].index(BAD)]]
    assert [r.bag for r in result.results] == before


def test_workers_must_be_at_least_one(fleet: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(['evaluate', str(fleet), '--workers', '0'])
    assert exit_info.value.code == 2
    assert 'at least 1' in capsys.readouterr().err
    with pytest.raises(ConfigError, match='at least 1'):
        evaluate_fleet([fleet], EstimatorConfig(), workers=0)


def test_cli_workers_writes_the_serial_json(fleet: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    documents = []
    for workers in ('1', '2'):
        out = tmp_path / f'eval_{workers}.json'
        assert main(['evaluate', str(fleet), '--workers', workers, '--quiet',
                     '--json', str(out)]) == 1  # the bad bag
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and err[0].startswith(f'tirefriction: bad bag {fleet}'), err
        documents.append(json.loads(out.read_text()))
    assert documents[0] == documents[1]


def test_default_workers_are_the_usable_cores() -> None:
    assert evaluate.default_workers() >= 1


# -- Dask -----------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def scheduler() -> Iterator[str]:
    """The address of a light Dask cluster in this process: one worker, one thread."""
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_dask_cluster_gives_the_local_results(fleet: Path, tmp_path: Path, scheduler: str,
                                              serial: str,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    local = serial
    assert document(fleet, scheduler=scheduler) == local
    out = tmp_path / 'eval.json'
    assert main(['evaluate', str(fleet), '--scheduler', scheduler, '--quiet',
                 '--json', str(out)]) == 1
    assert json.loads(out.read_text()) == json.loads(local)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and 'bad bag' in err[0], err


def test_a_task_that_fails_on_the_cluster_is_its_bag_failure(
        fleet: Path, scheduler: str, monkeypatch: pytest.MonkeyPatch) -> None:
    original = evaluate.evaluate_bag

    def exhausting(path: Path, *args: Any, **kwargs: Any) -> Any:
        if path.name == 'event_000_dry':
            msg = 'the worker ran out of memory'
            raise MemoryError(msg)
        return original(path, *args, **kwargs)

    monkeypatch.setattr(evaluate, 'evaluate_bag', exhausting)  # the worker runs in this process
    result = evaluate_fleet(expand_bags([fleet / 'paper']), EstimatorConfig(), quiet=True,
                            scheduler=scheduler)
    assert [(f.bag, f.reason) for f in result.failures] == [
        ('event_000_dry', 'on the cluster: MemoryError: the worker ran out of memory'),
        (BAD, result.failures[1].reason)]
    assert [r.bag for r in result.results] == ['event_018_soapy', 'event_019_soapy']


def test_unreachable_scheduler_is_one_line(fleet: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip('distributed')
    monkeypatch.setattr(evaluate, 'DASK_CONNECT_TIMEOUT_S', 1.0)
    assert main(['evaluate', str(fleet / 'paper'), '--scheduler', 'tcp://127.0.0.1:9',
                 '--quiet']) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(
        "tirefriction: error: cannot reach the Dask scheduler 'tcp://127.0.0.1:9'"), err


def test_without_dask_scheduler_says_what_is_missing(fleet: Path,
                                                     monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, 'distributed', None)  # as if not installed
    assert main(['evaluate', str(fleet / 'paper'), '--scheduler', 'tcp://127.0.0.1:9',
                 '--quiet']) == 1
    err = capsys.readouterr().err.splitlines()
    assert err == ['tirefriction: error: --scheduler needs Dask distributed, which is not '
                   'installed: pip install -r requirements.txt (dask, distributed)']


def test_calibrate_with_workers_writes_the_serial_file(fleet: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    files = []
    for workers in ('1', '2'):
        out = tmp_path / f'car_{workers}.yaml'
        assert main(['calibrate', str(fleet), '--out', str(out), '--workers', workers,
                     '--quiet']) == 1  # the bad bag is skipped
        files.append(out.read_text())
    capsys.readouterr()
    assert files[0] == files[1]


@pytest.fixture(scope='module')
def evaluate_imports(tmp_path_factory: pytest.TempPathFactory) -> set[str]:
    """Every module that a whole `tirefriction evaluate` process imported.

    On one worker, so that the evaluation itself runs in this process whatever the cores.
    """
    code = ('import sys; from tirefriction_ros.cli import main; '
            f'status = main(["evaluate", {str(ROOT / "bags" / "paper")!r}, "--quiet", '
            '"--workers", "1"]); '
            'print(status, *sorted(sys.modules))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=300, check=False, cwd=tmp_path_factory.mktemp('imports'))
    assert result.returncode == 0, result.stderr
    status, *modules = result.stdout.splitlines()[-1].split()
    assert status == '0', result.stdout
    return set(modules)


def test_evaluate_starts_without_ros_plots_or_the_simulator(evaluate_imports: set[str]) -> None:
    """What `evaluate` imports (see `python -X importtime`): none of these start-up costs."""
    assert not {m for m in evaluate_imports
                if m.split('.')[0] in {'rclpy', 'matplotlib'}
                or m.startswith('tirefriction_ros.sim')}


def test_evaluate_starts_without_scipy_signal(evaluate_imports: set[str]) -> None:
    """scipy.signal alone took 2.4 s to import on the bench machine: more than reading a fleet."""
    assert 'scipy.signal' not in evaluate_imports
