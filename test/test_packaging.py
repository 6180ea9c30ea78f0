"""The package installs as a vehicle computer installs it, and runs from there.

The metadata is checked statically. Then the package is built twice from a
copy of the source tree, with `colcon build` and with `pip install .`, each
into its own fresh virtual environment: a Python that has the dependencies
(this test environment's site-packages, read through a ``.pth`` file) but
neither the source tree nor the editable install of this environment. Every
executable must start and stop cleanly there, and ``tirefriction simulate``
and ``evaluate`` must work.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from ros_process import STARTED, RosProcess
from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'tirefriction_ros'
EXECUTABLES = ('wheel_speed_node', 'slip_estimator_node', 'mu_max_classifier_node',
               'vehicle_sim_node', 'bag_recorder_node')
PROCESSES = (*EXECUTABLES, 'tirefriction_pipeline')
#: Folders installed below ``share/tirefriction_ros``, beside package.xml.
DATA_DIRS = ('launch', 'config', 'msg_defs')
#: What a clone would not hold, and what a build leaves behind.
NOT_SOURCE = ('.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
              '.pytest_cache', '.ruff_cache', '.hypothesis')
#: Generous limits: a slow or busy machine takes longer, it does not fail.
BUILD_TIMEOUT_S = 900.0
START_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 60.0
#: rosdep key of each module the package imports: ROS package names, rosdistro's system keys
#: (rosdep/base.yaml, python.yaml) and its pip keys for what is on PyPI only.
ROSDEP_KEYS = {
    'ament_index_python': 'ament_index_python',
    'builtin_interfaces': 'builtin_interfaces',
    'diagnostic_msgs': 'diagnostic_msgs',
    'geometry_msgs': 'geometry_msgs',
    'launch': 'launch',
    'launch_ros': 'launch_ros',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'numpy': 'python3-numpy',
    'rcl_interfaces': 'rcl_interfaces',
    'rclpy': 'rclpy',
    'rosbags': 'python3-rosbags-pip',
    'rosgraph_msgs': 'rosgraph_msgs',
    'scipy': 'python3-scipy',
    'sensor_msgs': 'sensor_msgs',
    'std_msgs': 'std_msgs',
    'yaml': 'python3-yaml',
}
#: Modules of optional features, without a rosdep key: installed with pip by those who use
#: them, and imported only inside the function that needs them.
OPTIONAL_MODULES = {'distributed'}
TINY_CAMPAIGN = {
    'name': 'tiny', 'seed': 11, 'speed_mps': [12.0, 14.0], 'ramp_s': [0.6, 0.8],
    'coast_s': 0.2,
    'surfaces': [{'name': 'dry', 'count': 1, 'mu_max': [0.9, 1.0], 'stiffness': [30.0, 32.0]},
                 {'name': 'wet', 'count': 1, 'mu_max': [0.5, 0.6], 'stiffness': [26.0, 28.0]}],
}


def console_scripts() -> dict[str, str]:
    text = (ROOT / 'setup.py').read_text()
    return dict(re.findall(r"'([\w_]+) = ([\w_.]+:main)'", text))


def source_packages() -> set[str]:
    """Every folder of the package tree that holds Python modules, as a dotted name."""
    return {'.'.join(p.parent.relative_to(ROOT).parts)
            for p in (ROOT / PACKAGE).rglob('*.py') if '__pycache__' not in p.parts}


def data_files() -> set[str]:
    """The files that must land below ``share/tirefriction_ros``, relative to it."""
    files = {'package.xml'}
    for folder in DATA_DIRS:
        files |= {str(p.relative_to(ROOT)) for p in (ROOT / folder).rglob('*')
                  if p.is_file() and '__pycache__' not in p.parts}
    return files


# ---------------------------------------------------------------- metadata


def test_every_folder_with_modules_is_a_package_that_setup_finds() -> None:
    wanted = source_packages()
    missing = sorted(p for p in wanted
                     if not (ROOT / p.replace('.', '/') / '__init__.py').exists())
    assert not missing, f'no __init__.py in {missing}'
    found = set(find_packages(str(ROOT), exclude=['test', 'test.*']))
    assert found == wanted, (sorted(wanted - found), sorted(found - wanted))


def imported_modules() -> set[str]:
    """Top-level names of the modules the package and its launch file import, stdlib aside."""
    names: set[str] = set()
    for path in [*(ROOT / PACKAGE).rglob('*.py'), *(ROOT / 'launch').glob('*.py')]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.partition('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.partition('.')[0])
    return names - set(sys.stdlib_module_names) - {PACKAGE}


def test_package_xml_is_format_3_with_a_rosdep_key_for_every_import() -> None:
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.find('export/build_type').text == 'ament_python'
    depends = {e.text for e in root.iter() if e.tag.endswith('depend')}
    unknown = sorted(imported_modules() - set(ROSDEP_KEYS) - OPTIONAL_MODULES)
    assert not unknown, f'imports without a rosdep key in ROSDEP_KEYS: {unknown}'
    missing = sorted(set(ROSDEP_KEYS.values()) - depends)
    assert not missing, f'package.xml lacks {missing}'
    # a key rosdep cannot resolve stops `rosdep install` for every user
    assert not {d for d in depends if 'distributed' in d or 'dask' in d}


def test_optional_modules_are_imported_only_where_they_are_used() -> None:
    for path in (ROOT / PACKAGE).rglob('*.py'):
        tree = ast.parse(path.read_text())
        for node in tree.body:
            names = ({alias.name.partition('.')[0] for alias in node.names}
                     if isinstance(node, ast.Import) else
                     {node.module.partition('.')[0]}
                     if isinstance(node, ast.ImportFrom) and node.module else set())
            assert not names & OPTIONAL_MODULES, f'{path}: imports {names} at module level'


def test_pip_keys_are_the_pinned_pypi_only_dependencies() -> None:
    pinned = {line.split('==')[0].lower() for line in (ROOT / 'requirements.txt').read_text()
              .splitlines() if '==' in line}
    pip_keys = {key for key in ROSDEP_KEYS.values() if key.endswith('-pip')}
    # rosdistro's pip keys are python3-<PyPI name>-pip
    assert {key.removeprefix('python3-').removesuffix('-pip') for key in pip_keys} <= pinned
    readme = (ROOT / 'README.md').read_text()
    for key in pip_keys:
        assert key in readme, f'README does not say that {key} is installed with pip'


def test_scripts_go_where_ros2_run_looks() -> None:
    text = (ROOT / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/tirefriction_ros' in text
    assert 'install_scripts=$base/lib/tirefriction_ros' in text
    assert (ROOT / 'resource' / PACKAGE).exists()


def test_every_node_and_the_cli_have_a_console_script() -> None:
    scripts = console_scripts()
    for name in (*PROCESSES, 'tirefriction'):
        assert name in scripts, name
        module, _, func = scripts[name].partition(':')
        path = ROOT / (module.replace('.', '/') + '.py')
        assert path.exists(), path
        assert f'def {func}(' in path.read_text(), scripts[name]


def test_launch_file_names_existing_executables_and_parameter_files() -> None:
    tree = ast.parse((ROOT / 'launch' / 'pipeline.launch.py').read_text())
    constants = {t.id: ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
                 for t in n.targets if isinstance(t, ast.Name)}
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and getattr(n.func, 'id', '') == 'Node']
    assert calls, 'the launch file starts no Node'
    named = set()
    for call in calls:
        kwargs = {k.arg: k.value for k in call.keywords}
        package = kwargs['package']
        value = constants[package.id] if isinstance(package, ast.Name) else package.value
        assert value == PACKAGE
        if isinstance(kwargs['executable'], ast.Constant):
            named.add(kwargs['executable'].value)
    for comp in ast.walk(tree):
        if isinstance(comp, ast.comprehension) and isinstance(comp.iter, ast.Tuple):
            named.update(ast.literal_eval(comp.iter))
    assert named == set(EXECUTABLES), named
    assert named <= set(console_scripts())
    files = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
             and isinstance(n.value, str) and n.value.endswith('.yaml')}
    assert files, 'the launch file names no parameter file'
    for name in files:
        assert (ROOT / 'config' / name).exists(), name


# ---------------------------------------------------------------- the vehicle's Python


def base_environment() -> dict[str, str]:
    """This process's environment (ROS domain, library path) without any Python or ament path
    that could point into the source tree."""
    env = dict(os.environ)
    for name in ('PYTHONPATH', 'PYTHONHOME', 'PYTHONSTARTUP', 'VIRTUAL_ENV', 'AMENT_PREFIX_PATH',
                 'COLCON_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        env.pop(name, None)
    env['PYTHONNOUSERSITE'] = '1'
    env['PYTHONUNBUFFERED'] = '1'
    return env


def vehicle_python(folder: Path) -> Path:
    """A fresh venv whose site-packages reads this environment's, but not its editable install.

    A ``.pth`` file adds this environment's site-packages to ``sys.path`` and runs every
    ``.pth`` file there except the editable install's, whose finder would otherwise supply
    the package from the source tree.
    """
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', str(folder)], check=True,
                   capture_output=True, timeout=BUILD_TIMEOUT_S)
    python = folder / 'bin' / 'python'
    ours = Path(sysconfig.get_path('purelib'))
    kept = sorted(p.name for p in ours.glob('*.pth') if not p.name.startswith('__editable__'))
    purelib = subprocess.run(
        [str(python), '-c', 'import sysconfig; print(sysconfig.get_path("purelib"))'],
        check=True, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S,
    ).stdout.strip()
    (Path(purelib) / '_test_dependencies.pth').write_text(
        f'{ours}\n'
        f"import site; [__import__('site').addpackage({str(ours)!r}, n, None) for n in {kept!r}]\n"
    )
    probe = subprocess.run(
        [str(python), '-c', 'import importlib.util as u, rclpy, numpy, setuptools; '
                            f'print(u.find_spec({PACKAGE!r}))'],
        capture_output=True, text=True, env=base_environment(), cwd=folder,
        timeout=BUILD_TIMEOUT_S, check=False,
    )
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == 'None', f'the vehicle Python sees {PACKAGE}: {probe.stdout}'
    return python


def copy_source(target: Path) -> Path:
    shutil.copytree(ROOT, target, ignore=shutil.ignore_patterns(*NOT_SOURCE))
    return target


@dataclass(frozen=True)
class Install:
    """One install of the package: where it is, and how to run its executables."""

    kind: str
    python: Path
    scripts: Path
    share: Path
    site_packages: Path
    env: dict[str, str]
    setup: Path | None = None

    def argv(self, name: str, *args: str) -> list[str]:
        """The command line that runs executable ``name``, as its user would."""
        exe = str(self.scripts / name)
        if self.setup is None:
            return [exe, *args]
        return ['bash', '-c', f'source {self.setup} && exec "$0" "$@"', exe, *args]

    def run(self, *argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run(argv, capture_output=True, text=True, env=self.env, cwd=cwd,
                              timeout=BUILD_TIMEOUT_S, check=False)


def colcon_install(tmp: Path) -> Install:
    python = vehicle_python(tmp / 'venv')
    ws = tmp / 'ws'
    copy_source(ws / 'src' / PACKAGE)
    env = base_environment()
    colcon = Path(sys.executable).with_name('colcon')
    result = subprocess.run([str(python), str(colcon), 'build'], cwd=ws, env=env,
                            capture_output=True, text=True, timeout=BUILD_TIMEOUT_S, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    prefix = ws / 'install' / PACKAGE
    version = f'python{sys.version_info.major}.{sys.version_info.minor}'
    return Install('colcon', python, prefix / 'lib' / PACKAGE, prefix / 'share' / PACKAGE,
                   prefix / 'lib' / version / 'site-packages', env, ws / 'install' / 'setup.bash')


def pip_install(tmp: Path) -> Install:
    python = vehicle_python(tmp / 'venv')
    source = copy_source(tmp / 'src' / PACKAGE)
    env = base_environment()
    # --ignore-installed: the editable install of this environment is visible to pip, and
    # it must neither be uninstalled nor count as already installed
    result = subprocess.run(
        [str(python), '-m', 'pip', 'install', '--no-deps', '--no-build-isolation',
         '--ignore-installed', '--no-index', '--quiet', str(source)],
        cwd=tmp, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    prefix = tmp / 'venv'
    version = f'python{sys.version_info.major}.{sys.version_info.minor}'
    return Install('pip', python, prefix / 'bin', prefix / 'share' / PACKAGE,
                   prefix / 'lib' / version / 'site-packages', env)


@pytest.fixture(scope='module', params=['colcon', 'pip'])
def install(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Install:
    if not Path(sys.executable).with_name('colcon').exists():
        pytest.skip('colcon is not installed in this environment')
    tmp = tmp_path_factory.mktemp(request.param)
    return colcon_install(tmp) if request.param == 'colcon' else pip_install(tmp)


# ---------------------------------------------------------------- the installs


def test_install_holds_every_package_and_executable(install: Install) -> None:
    root = install.site_packages / PACKAGE
    missing = sorted(p for p in source_packages()
                     if not (install.site_packages / p.replace('.', '/') / '__init__.py').exists())
    assert root.is_dir() and not missing, f'{install.kind} install lacks {missing}'
    for name in (*PROCESSES, 'tirefriction'):
        path = install.scripts / name
        assert path.exists() and os.access(path, os.X_OK), name
        # the script runs the vehicle's Python, not this environment's
        assert path.read_text().splitlines()[0] == f'#!{install.python}', name


def test_install_puts_the_data_files_where_resources_finds_them(install: Install,
                                                                 tmp_path: Path) -> None:
    installed = {str(p.relative_to(install.share)) for p in install.share.rglob('*')
                 if p.is_file()}
    missing = sorted(data_files() - installed)
    assert not missing, f'{install.kind} install lacks {missing}'
    marker = install.share.parent / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
    assert marker.exists()
    # as the package itself looks them up, from the installed package
    code = ('from tirefriction_ros.resources import default_campaign_path, find_share; '
            'print(find_share("msg_defs")); print(default_campaign_path())')
    argv = (['bash', '-c', f'source {install.setup} && exec "$0" "$@"'] if install.setup
            else [])
    result = install.run(*argv, str(install.python), '-c', code, cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    msg_defs, campaign = (Path(line) for line in result.stdout.split())
    assert msg_defs == install.share / 'msg_defs', result.stdout
    assert campaign == install.share / 'config' / 'campaign_paper.yaml', result.stdout


@pytest.mark.parametrize('executable', PROCESSES)
def test_installed_executable_starts_and_exits_cleanly_on_sigint(install: Install,
                                                                  executable: str,
                                                                  tmp_path: Path) -> None:
    with RosProcess(install.argv(executable), env=install.env, cwd=tmp_path) as proc:
        started = proc.wait_for(STARTED, START_TIMEOUT_S)
        assert started, f'{executable} ({install.kind}) did not start:\n{proc.output}'
        status, elapsed = proc.interrupt(STOP_TIMEOUT_S)
    report = (f'{executable} ({install.kind}): exit status {status} {elapsed:.2f} s after '
              f'SIGINT:\n{proc.output}')
    assert status == 0, report
    assert 'Traceback' not in proc.output, report


def test_installed_cli_simulates_and_evaluates_a_campaign(install: Install,
                                                          tmp_path: Path) -> None:
    campaign = tmp_path / 'tiny.yaml'
    campaign.write_text(yaml.safe_dump(TINY_CAMPAIGN))
    bags = tmp_path / 'bags'
    result = install.run(*install.argv('tirefriction', 'simulate', str(campaign), '--out',
                                       str(bags), '--quiet', '--jobs', '1'), cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    labels = json.loads((bags / 'labels.json').read_text())
    names = [e['bag'] for e in labels['events']]
    assert len(names) == 2
    for name in names:
        assert (bags / name / 'metadata.yaml').exists(), name
    out = tmp_path / 'evaluation.json'
    result = install.run(*install.argv('tirefriction', 'evaluate', str(bags), '--json', str(out)),
                         cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    events = json.loads(out.read_text())['events']
    assert sorted(Path(e['bag']).name for e in events) == sorted(names)
