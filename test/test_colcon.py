"""
The ROS 2 side: ``colcon build`` of the package (colcon-common-extensions from PyPI, in the
venv) produces the ament layout, and each executable in
``install/puma560_control/lib/puma560_control/`` -- exactly what ``ros2 run puma560_control
<name>`` executes -- comes up from the sourced workspace with the installed config and exits
0 on SIGINT.
"""

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.processes

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).parent / 'colcon'
NODES = ('arm_sim', 'dynamics_node', 'servo_node')


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    if not COLCON.exists():
        pytest.fail(f'{COLCON} missing: colcon-common-extensions is in requirements.txt')
    work = tmp_path_factory.mktemp('colcon')
    r = subprocess.run(
        [str(COLCON), '--log-base', str(work / 'log'), 'build', '--paths', str(ROOT),
         '--build-base', str(work / 'build'), '--install-base', str(work / 'install')],
        cwd=work, capture_output=True, text=True, timeout=300,
        env={**os.environ, 'COLCON_HOME': str(work / 'colcon_home')})  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    yield work / 'install'
    shutil.rmtree(work, ignore_errors=True)


def test_ament_layout(install):
    pkg = install / 'puma560_control'
    py = f'python{sys.version_info.major}.{sys.version_info.minor}'
    for rel in [f'lib/{py}/site-packages/puma560_dynamics/__init__.py',
                f'lib/{py}/site-packages/puma560_control/servo_node.py',
                'share/puma560_control/package.xml',
                'share/puma560_control/config/puma560.yaml',
                'share/ament_index/resource_index/packages/puma560_control',
                *[f'lib/puma560_control/{n}' for n in (*NODES, 'send_goal')]]:  # fmt: skip
        assert (pkg / rel).exists(), rel


def _sourced(install: Path, command: str) -> list[str]:
    return ['bash', '-c', f'source "{install}/setup.bash" && exec {command}']


@pytest.mark.parametrize('name', NODES)
def test_installed_executable_starts_and_stops_on_sigint(install, name):
    exe = install / 'puma560_control' / 'lib' / 'puma560_control' / name
    config = install / 'puma560_control' / 'share' / 'puma560_control' / 'config' / 'puma560.yaml'
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    p = subprocess.Popen(_sourced(install, f'"{exe}" --ros-args --params-file "{config}"'),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                         cwd=install)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(p.stdout), daemon=True)
    reader.start()
    deadline = time.monotonic() + 90
    while not any(f'[{name}]: {name}:' in ln for ln in lines):
        assert p.poll() is None, ''.join(lines)
        assert time.monotonic() < deadline, 'no start-up line\n' + ''.join(lines)
        time.sleep(0.1)
    time.sleep(0.5)  # running, timers firing
    p.send_signal(signal.SIGINT)
    rc = p.wait(timeout=20)
    reader.join(timeout=5)
    out = ''.join(lines)
    assert rc == 0, out
    assert 'Traceback' not in out, out


def test_installed_modules_come_from_the_workspace(install):
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    code = ('import puma560_control, puma560_dynamics; '
            'print(puma560_control.__file__); print(puma560_dynamics.__file__)')  # fmt: skip
    r = subprocess.run(_sourced(install, f'"{sys.executable}" -c "{code}"'), cwd=install,
                       capture_output=True, text=True, env=env, timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.count(str(install)) == 2, r.stdout
