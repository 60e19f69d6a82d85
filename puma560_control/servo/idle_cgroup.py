"""
An idle cpu cgroup for the planning process (:mod:`.plan_worker`), where the system lets
this process make one.

Why a cgroup and not only the SCHED_IDLE policy. The fair scheduler decides whether a
waking task preempts the running one between their scheduling entities at the level where
their groups meet (``find_matching_se`` in the kernel's ``fair.c``), and asks whether
*those* entities are idle (``se_is_idle``). With autogroups on
(``kernel.sched_autogroup_enabled = 1``, the default of most desktop and server kernels)
every session is a group of its own: the servo's loop in one session waking on the CPU
where the planning process of another runs meets it as two session groups, neither idle,
and the planner's SCHED_IDLE policy is never consulted; the loop waits for the planner's
slice to end, up to a tick (docs/REALTIME.md). A cpu cgroup whose ``cpu.idle`` is 1 is an
idle entity at that level: the kernel lets any normal task preempt it on wake-up.

Where the group is. cgroup v1 (a ``cgroup`` mount with the ``cpu`` controller): a child
``puma560-planning`` of this process's cpu cgroup. cgroup v2 (the unified ``cgroup2``
mount): cgroups that hold processes cannot enable controllers for children, so the group is
made beside this process's cgroup, in its parent (whose children have the cpu controller
when this one has it), or below the root when this process is in the root. Making it needs
write access there: root, or a cgroup delegated to the user; otherwise
:func:`prepare_idle_group` answers why not, and the caller keeps SCHED_IDLE alone. The group
is shared by every planning process and left in place when they end (an empty cgroup costs
nothing; ``rmdir`` removes it).

Pure functions of the text of ``/proc/self/cgroup`` and ``/proc/self/mountinfo`` and of a
file system root, so that the choice is tested on made-up trees.
"""

from __future__ import annotations

import os

__all__ = ['GROUP', 'IdleGroup', 'cpu_cgroup', 'prepare_idle_group', 'enter']

GROUP = 'puma560-planning'


class IdleGroup(str):
    """The directory of a prepared idle cpu cgroup (a str: its path)."""


def _unescape(field: str) -> str:
    """A mountinfo path field ('\\040' for a space, and so on: octal escapes)."""
    out, i = [], 0
    while i < len(field):
        code = field[i + 1:i + 4]
        if field[i] == '\\' and len(code) == 3 and all(c in '01234567' for c in code):
            out.append(chr(int(code, 8)))
            i += 4
        else:
            out.append(field[i])
            i += 1
    return ''.join(out)


def _mounts(mountinfo: str) -> list[tuple[str, str, str, set[str]]]:
    """The cgroup mounts of a mountinfo text: (fstype, root, mount point, super options)."""
    mounts = []
    for line in mountinfo.splitlines():
        pre, sep, post = line.partition(' - ')
        fields, tail = pre.split(), post.split()
        if not sep or len(fields) < 5 or len(tail) < 3 or tail[0] not in ('cgroup', 'cgroup2'):
            continue
        mounts.append((tail[0], _unescape(fields[3]), _unescape(fields[4]),
                       set(tail[2].split(','))))  # fmt: skip
    return mounts


def _inside(mount_root: str, path: str) -> str:
    """A cgroup path relative to a mount whose root is ``mount_root`` ('' for the root)."""
    if mount_root != '/' and (path == mount_root or path.startswith(mount_root + '/')):
        path = path[len(mount_root):]
    return path.strip('/')


def cpu_cgroup(proc_cgroup: str, mountinfo: str) -> tuple[str, str, bool] | str:
    """
    This process's cpu cgroup: (version 'v1' or 'v2', the mount point, the path of its
    cgroup below that mount, '' for the root) from the texts of ``/proc/self/cgroup`` and
    ``/proc/self/mountinfo``; or why there is none (a str). A cgroup v1 cpu hierarchy wins
    (the cpu controller is bound there, not in v2).
    """
    v1_path = v2_path = None
    for line in proc_cgroup.splitlines():
        hier, sep, rest = line.partition(':')
        controllers, sep2, path = rest.partition(':')
        if not (sep and sep2):
            continue
        if hier == '0' and controllers == '':
            v2_path = path
        elif 'cpu' in controllers.split(','):
            v1_path = path
    mounts = _mounts(mountinfo)
    if v1_path is not None:
        for fstype, root, point, options in mounts:
            if fstype == 'cgroup' and 'cpu' in options:
                return ('v1', point, _inside(root, v1_path))
        return 'the cpu cgroup hierarchy (v1) is not mounted here'
    if v2_path is not None:
        for fstype, root, point, _ in mounts:
            if fstype == 'cgroup2':
                return ('v2', point, _inside(root, v2_path))
        return 'the unified cgroup hierarchy (v2) is not mounted here'
    return 'this process is in no cpu cgroup (a kernel without cgroups?)'


def _read(path: str) -> str:
    with open(path) as fh:
        return fh.read()


def prepare_idle_group(proc_cgroup: str | None = None, mountinfo: str | None = None,
                       fs_root: str = '') -> IdleGroup | str:
    """
    Make (or find) the idle cpu cgroup :data:`GROUP` (module docstring: where) and set its
    ``cpu.idle`` to 1. Returns the group (:class:`IdleGroup`, its directory) or why it is
    not available (a str, for the start line). ``proc_cgroup`` and ``mountinfo`` default to
    this process's; ``fs_root`` is prefixed to every path (a made-up tree in the tests).
    """
    try:
        if proc_cgroup is None:
            proc_cgroup = _read('/proc/self/cgroup')
        if mountinfo is None:
            mountinfo = _read('/proc/self/mountinfo')
    except OSError as exc:
        return f'cannot read its cgroup: {type(exc).__name__}: {exc}'
    found = cpu_cgroup(proc_cgroup, mountinfo)
    if isinstance(found, str):
        return found
    version, point, path = found
    base = fs_root + point
    if version == 'v1':
        parent = os.path.join(base, path) if path else base
    else:
        parent = os.path.join(base, os.path.dirname(path)) if path else base
        try:
            enabled = _read(os.path.join(parent, 'cgroup.subtree_control')).split()
        except OSError as exc:
            return f'{parent}: {type(exc).__name__}: {exc.strerror or exc}'
        if 'cpu' not in enabled:
            return (f'the cpu controller is not enabled for the cgroups in {parent} '
                    '(cgroup v2: its cgroup.subtree_control has no "cpu")')  # fmt: skip
    group = os.path.join(parent, GROUP)
    try:
        os.mkdir(group)  # in a cgroup that exists: never a parent of ours made on the way
    except FileExistsError:
        pass
    except OSError as exc:
        return f'cannot make {group}: {type(exc).__name__}: {exc.strerror or exc}'
    idle = os.path.join(group, 'cpu.idle')
    if not os.path.exists(idle):
        return f'{group} has no cpu.idle (a kernel before 5.15)'
    try:
        with open(idle, 'w') as fh:
            fh.write('1')
    except OSError as exc:
        return f'cannot set {idle}: {type(exc).__name__}: {exc.strerror or exc}'
    return IdleGroup(group)


def enter(group: IdleGroup, pid: int = 0) -> None:
    """Move the process ``pid`` (0: this one), all its threads, into ``group``
    (OSError if refused)."""
    with open(os.path.join(group, 'cgroup.procs'), 'w') as fh:
        fh.write(str(pid or os.getpid()))
