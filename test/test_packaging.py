"""The package is a correct ament_python package: metadata, launch file, and a colcon build."""

from __future__ import annotations

import ast
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = 'tirefriction_ros'
EXECUTABLES = ('wheel_speed_node', 'slip_estimator_node', 'mu_max_classifier_node',
               'vehicle_sim_node', 'bag_recorder_node')


def console_scripts() -> dict[str, str]:
    text = (ROOT / 'setup.py').read_text()
    return dict(re.findall(r"'([\w_]+) = ([\w_.]+:main)'", text))


def test_package_xml_is_format_3_with_the_ros_and_pip_dependencies() -> None:
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.find('export/build_type').text == 'ament_python'
    depends = {e.text for e in root.iter() if e.tag.endswith('depend')}
    for key in ('rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'diagnostic_msgs',
                'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
                'python3-rosbags-pip', 'python3-mcap-pip'):
        assert key in depends, key


def test_scripts_go_where_ros2_run_looks() -> None:
    text = (ROOT / 'setup.cfg').read_text()
    assert 'script_dir=$base/lib/tirefriction_ros' in text
    assert 'install_scripts=$base/lib/tirefriction_ros' in text
    assert (ROOT / 'resource' / PACKAGE).exists()


def test_every_node_and_the_cli_have_a_console_script() -> None:
    scripts = console_scripts()
    for name in (*EXECUTABLES, 'tirefriction_pipeline', 'tirefriction'):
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


@pytest.fixture(scope='module')
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    colcon = Path(sys.executable).with_name('colcon')
    if not colcon.exists():
        pytest.skip('colcon is not installed in this environment')
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / PACKAGE
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
        '.pytest_cache', '.ruff_cache', '.hypothesis'))
    result = subprocess.run([str(colcon), 'build'], cwd=ws, capture_output=True, text=True,
                            timeout=300, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    return ws


def test_colcon_build_installs_executables_config_and_launch(workspace: Path) -> None:
    lib = workspace / 'install' / PACKAGE / 'lib' / PACKAGE
    share = workspace / 'install' / PACKAGE / 'share' / PACKAGE
    for name in (*EXECUTABLES, 'tirefriction_pipeline', 'tirefriction'):
        assert (lib / name).exists() and os.access(lib / name, os.X_OK), name
    assert (share / 'package.xml').exists()
    assert (share / 'launch' / 'pipeline.launch.py').exists()
    assert (share / 'config' / 'tirefriction_params.yaml').exists()
    assert (share / 'config' / 'campaign_paper.yaml').exists()
    assert (share / 'msg_defs' / PACKAGE / 'msg' / 'RoadEstimate.msg').exists()
    marker = workspace / 'install' / PACKAGE / 'share' / 'ament_index' / 'resource_index'
    assert (marker / 'packages' / PACKAGE).exists()


@pytest.mark.parametrize('executable', EXECUTABLES)
def test_installed_executable_starts_and_exits_cleanly_on_sigint(workspace: Path,
                                                                  executable: str,
                                                                  tmp_path: Path) -> None:
    setup = workspace / 'install' / 'setup.bash'
    lib = workspace / 'install' / PACKAGE / 'lib' / PACKAGE
    command = f'source {setup} && exec {lib / executable}'
    process = subprocess.Popen(['bash', '-c', command], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        time.sleep(4.0)
        assert process.poll() is None, f'{executable} died at start:\n{process.stdout.read()}'
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 0, f'{executable} exit {process.returncode}:\n{output}'
    assert 'Traceback' not in output, output
