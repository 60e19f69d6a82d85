"""
The planning process's idle cpu cgroup (servo.idle_cgroup, issue 17): which hierarchy and
which directory it chooses from /proc/self/cgroup and /proc/self/mountinfo (made-up texts
and trees: cgroup v1, v2 at the root and in a session's cgroup, none), why it declines, and
on this machine, where the system lets it, that a process moved there is in a group whose
cpu.idle is 1.
"""

import os
import subprocess
import sys

import pytest

from puma560_control.servo.idle_cgroup import (
    GROUP,
    IdleGroup,
    cpu_cgroup,
    enter,
    prepare_idle_group,
)

V1_MOUNTS = (
    '32 23 0:29 / /sys/fs/cgroup rw,relatime - tmpfs tmpfs rw,mode=755\n'
    '33 32 0:30 / /sys/fs/cgroup/cpu,cpuacct rw,relatime - cgroup cgroup rw,cpu,cpuacct\n'
    '35 32 0:32 / /sys/fs/cgroup/cpuset rw,relatime - cgroup cgroup rw,cpuset\n'
    '42 32 0:39 / /sys/fs/cgroup/unified rw,relatime - cgroup2 cgroup2 rw\n')
V2_MOUNTS = '30 23 0:26 / /sys/fs/cgroup rw,nosuid - cgroup2 cgroup2 rw,nsdelegate\n'


def test_cgroup_v1_wins_where_the_cpu_controller_is_bound_there():
    cg = '3:cpuset:/\n2:cpu,cpuacct:/user/me\n0::/\n'
    assert cpu_cgroup(cg, V1_MOUNTS) == ('v1', '/sys/fs/cgroup/cpu,cpuacct', 'user/me')
    assert cpu_cgroup('0::/user.slice/s.scope\n', V2_MOUNTS) == (
        'v2', '/sys/fs/cgroup', 'user.slice/s.scope')
    # a mount of a sub-tree (a container's view): the path is taken relative to its root
    sub = '33 32 0:30 /docker/ab /sys/fs/cgroup/cpu rw - cgroup cgroup rw,cpu\n'
    assert cpu_cgroup('1:cpu:/docker/ab/x\n', sub) == ('v1', '/sys/fs/cgroup/cpu', 'x')
    # an escaped mount point (a space is \040 in mountinfo)
    odd = '33 32 0:30 / /mnt/cg\\040cpu rw - cgroup cgroup rw,cpu\n'
    assert cpu_cgroup('1:cpu:/\n', odd) == ('v1', '/mnt/cg cpu', '')


def test_no_cpu_hierarchy_is_said():
    assert 'not mounted' in cpu_cgroup('1:cpu:/\n', V2_MOUNTS)
    assert 'not mounted' in cpu_cgroup('0::/\n', V1_MOUNTS.replace('cgroup2 cgroup2', 'x x'))
    assert 'no cpu cgroup' in cpu_cgroup('', V1_MOUNTS)


def _tree(tmp_path, *dirs, files=()):
    for d in dirs:
        os.makedirs(str(tmp_path) + d, exist_ok=True)
    for f, text in files:
        with open(str(tmp_path) + f, 'w') as fh:
            fh.write(text)
    return str(tmp_path)


def test_v1_the_group_is_a_child_of_the_process_cgroup(tmp_path):
    base = '/sys/fs/cgroup/cpu,cpuacct/user/me'
    # a real cgroup file system makes cpu.idle with the directory; a made-up tree has it
    root = _tree(tmp_path, f'{base}/{GROUP}', files=[(f'{base}/{GROUP}/cpu.idle', '0')])
    group = prepare_idle_group('2:cpu,cpuacct:/user/me\n', V1_MOUNTS, root)
    assert isinstance(group, IdleGroup) and group == f'{root}{base}/{GROUP}'
    with open(f'{group}/cpu.idle') as fh:
        assert fh.read() == '1'


def test_v2_the_group_is_made_beside_the_process_cgroup(tmp_path):
    parent = '/sys/fs/cgroup/user.slice'
    root = _tree(tmp_path, f'{parent}/{GROUP}',
                 files=[(f'{parent}/cgroup.subtree_control', 'cpu memory pids\n'),
                        (f'{parent}/{GROUP}/cpu.idle', '0')])  # fmt: skip
    group = prepare_idle_group('0::/user.slice/session-2.scope\n', V2_MOUNTS, root)
    assert group == f'{root}{parent}/{GROUP}'
    # at the root it is made below the root
    root2 = _tree(tmp_path / 'r', f'/sys/fs/cgroup/{GROUP}',
                  files=[('/sys/fs/cgroup/cgroup.subtree_control', 'cpu\n'),
                         (f'/sys/fs/cgroup/{GROUP}/cpu.idle', '0')])  # fmt: skip
    assert prepare_idle_group('0::/\n', V2_MOUNTS, root2) == f'{root2}/sys/fs/cgroup/{GROUP}'


def test_why_not_is_said(tmp_path):
    parent = '/sys/fs/cgroup/user.slice'
    root = _tree(tmp_path, parent, files=[(f'{parent}/cgroup.subtree_control', 'memory\n')])
    why = prepare_idle_group('0::/user.slice/s.scope\n', V2_MOUNTS, root)
    assert not isinstance(why, IdleGroup)
    assert why == (f'the cpu controller is not enabled for the cgroups in {root}{parent} '
                   '(cgroup v2: its cgroup.subtree_control has no "cpu")')  # fmt: skip
    # a directory without cpu.idle: a kernel without the idle group
    root = _tree(tmp_path / 'old', '/sys/fs/cgroup/cpu,cpuacct')
    why = prepare_idle_group('2:cpu,cpuacct:/\n', V1_MOUNTS, root)
    assert why == f'{root}/sys/fs/cgroup/cpu,cpuacct/{GROUP} has no cpu.idle (a kernel before 5.15)'
    # a parent the file system refuses to make a directory in (a file where the cgroup
    # should be: refused to root too, unlike a read-only directory)
    blocked = tmp_path / 'blocked' / 'sys' / 'fs' / 'cgroup' / 'cpu,cpuacct'
    blocked.parent.mkdir(parents=True)
    blocked.write_text('')
    why = prepare_idle_group('2:cpu,cpuacct:/\n', V1_MOUNTS, str(tmp_path / 'blocked'))
    assert why.startswith(f'cannot make {blocked}/{GROUP}: NotADirectoryError')
    # a process cgroup the tree does not have (gone, or a mount that hides it): declined,
    # and no cgroup is made on the way to it
    root = _tree(tmp_path / 'gone', '/sys/fs/cgroup/cpu,cpuacct')
    why = prepare_idle_group('2:cpu,cpuacct:/user/gone\n', V1_MOUNTS, root)
    assert why.startswith(f'cannot make {root}/sys/fs/cgroup/cpu,cpuacct/user/gone/{GROUP}: '
                          'FileNotFoundError')
    assert not os.path.exists(f'{root}/sys/fs/cgroup/cpu,cpuacct/user')


def _system_group():
    group = prepare_idle_group()
    if not isinstance(group, IdleGroup):
        pytest.skip(f'no idle cpu cgroup on this system: {group}')
    return group


def test_a_process_moved_into_the_group_runs_in_an_idle_cgroup():
    """The real thing, where the system allows it (here: root, cgroup v1 cpu): a child
    moved there is listed in the group, and the group's cpu.idle reads 1."""
    group = _system_group()
    with open(os.path.join(group, 'cpu.idle')) as fh:
        assert fh.read().strip() == '1'
    child = subprocess.Popen([sys.executable, '-c', 'import sys; sys.stdin.read()'],
                             stdin=subprocess.PIPE)  # fmt: skip
    try:
        enter(group, child.pid)
        with open(os.path.join(group, 'cgroup.procs')) as fh:
            assert str(child.pid) in fh.read().split()
        with open(f'/proc/{child.pid}/cgroup') as fh:
            assert any(line.endswith('/' + GROUP) for line in fh.read().splitlines())
    finally:
        child.communicate(b'', timeout=30)
