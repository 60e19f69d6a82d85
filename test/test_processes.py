"""
The system as users run it: arm_sim, dynamics_node and servo_node as three processes (the
console scripts, the shipped config/puma560.yaml, real time), talking over DDS on
loopback in this test process's private domain; send_goal --wait moves the arm and
reports it settled; every process exits 0 on SIGINT.
"""

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.processes

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'puma560.yaml'
BIN = Path(sys.executable).parent


def start(name: str, *args: str) -> subprocess.Popen:
    exe = BIN / name
    assert exe.exists(), f'{exe} missing: is the package installed in this venv?'
    return subprocess.Popen([str(exe), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=dict(os.environ))  # fmt: skip


def stop(procs, timeout=20.0) -> dict[str, tuple[int, str]]:
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    out = {}
    for name, p in procs.items():
        try:
            text, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            text, _ = p.communicate()
        out[name] = (p.returncode, text)
    return out


def test_three_processes_reach_the_goal():
    ros = ['--ros-args', '--params-file', str(CONFIG)]
    procs = {n: start(n, *ros) for n in ('arm_sim', 'dynamics_node', 'servo_node')}
    try:
        goal = subprocess.run(
            [str(BIN / 'send_goal'), '--deg', '20', '-10', '15', '10', '10', '10', '--time',
             '1.0', '--wait', '--tolerance-deg', '0.5', '--timeout', '60'],
            capture_output=True, text=True, timeout=90, env=dict(os.environ))  # fmt: skip
        pose = None
        if goal.returncode == 0:
            pose = subprocess.run(
                [str(BIN / 'send_goal'), '--pose', '0.36473', '0.29248', '0.40820', '-0.01512',
                 '0.12920', '0.33973', '0.93148', '--wait', '--tolerance-mm', '1.0',
                 '--tolerance-deg', '0.2', '--timeout', '60'],
                capture_output=True, text=True, timeout=90, env=dict(os.environ))  # fmt: skip
    finally:
        results = stop(procs)
    logs = '\n'.join(f'--- {n} (exit {rc})\n{text}' for n, (rc, text) in results.items())
    assert goal.returncode == 0, f'{goal.stdout}\n{goal.stderr}\n{logs}'
    assert 'settled' in goal.stdout
    assert pose.returncode == 0, f'{pose.stdout}\n{pose.stderr}\n{logs}'
    assert 'settled: tool pose error' in pose.stdout
    for name, (rc, text) in results.items():
        assert rc == 0, f'{name} exited {rc}\n{logs}'
        assert 'Traceback' not in text, logs
    assert 'goal accepted' in results['servo_node'][1]
    assert 'target_pose accepted' in results['servo_node'][1]


@pytest.mark.parametrize('node, override', [
    ('servo_node', 'rate_hz:=-5.0'),
    ('servo_node', 'mode:=fast'),
    ('dynamics_node', 'variant:=quick'),
    ('arm_sim', 'clock_mode:=sometimes'),
])  # fmt: skip
def test_bad_parameter_refuses_to_start(node, override):
    r = subprocess.run([str(BIN / node), '--ros-args', '--params-file', str(CONFIG), '-p',
                        override], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ))  # fmt: skip
    name = override.split(':=')[0]
    assert r.returncode == 2, r.stdout + r.stderr
    assert f'{node}.{name}' in r.stderr
