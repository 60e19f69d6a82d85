"""
Lockstep fingerprint: every row of the control quality map (bench/bench_control_quality.py)
run once, its record (t, q, q_ref, command per servo period) saved, so that a change of the
nodes can be checked against the results it must keep ("lockstep numbers bit for bit").

    .venv/bin/python tools/lockstep_fingerprint.py save  FILE.npz [--quick]
    .venv/bin/python tools/lockstep_fingerprint.py compare OLD.npz NEW.npz

``compare`` prints, per row, the number of periods and the largest difference of q, q_ref
[rad] and of the command [N m], and exits 1 if a row's q differs by more than 1e-9 rad
(the README's tolerance for "identical").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'bench'))

from benchutil import isolate_ros  # noqa: E402

isolate_ros()

import numpy as np  # noqa: E402


def save(path: str, quick: bool) -> int:
    import tempfile

    import rclpy.logging as rlog
    from bench_control_quality import cases, identified_params, run_case

    for name in ('arm_sim', 'servo_node', 'dynamics_node', 'identify'):
        rlog.set_logger_level(name, rlog.LoggingSeverity.ERROR)
    out = {}
    tmp = Path(tempfile.mkdtemp(prefix='fingerprint_'))
    for k, c in enumerate(cases(quick)):
        if c['group'] == 'identified':
            c.update(identified_params(c, tmp))
        rec, _, _ = run_case(c.get('arm'), c.get('servo'), c.get('dynamics'))
        for key in ('t', 'q', 'q_ref', 'command'):
            out[f'{k:02d}|{c["name"]}|{key}'] = rec[key]
        print(f'  {c["name"]}: {len(rec["t"])} periods', flush=True)
    np.savez_compressed(path, **out)
    print(f'wrote {path}')
    return 0


def compare(old: str, new: str) -> int:
    a, b = np.load(old), np.load(new)
    rows = sorted({k.rsplit('|', 1)[0] for k in a.files})
    worst = 0.0
    for r in rows:
        ta, tb = a[f'{r}|t'], b.get(f'{r}|t') if f'{r}|t' in b.files else None
        if tb is None:
            print(f'{r}: missing in {new}')
            worst = np.inf
            continue
        n = min(len(ta), len(tb))
        shift = '' if len(ta) == len(tb) else f' (periods {len(ta)} vs {len(tb)})'
        if not np.array_equal(ta[-n:], tb[-n:]):
            print(f'{r}: different period times{shift}')
            worst = np.inf
            continue
        dq = np.abs(a[f'{r}|q'][-n:] - b[f'{r}|q'][-n:]).max()
        dr = np.abs(a[f'{r}|q_ref'][-n:] - b[f'{r}|q_ref'][-n:]).max()
        dc = np.abs(a[f'{r}|command'][-n:] - b[f'{r}|command'][-n:]).max()
        worst = max(worst, dq)
        print(f'{r}: {n} periods{shift}, max |dq| {dq:.3g} rad, |dq_ref| {dr:.3g} rad, '
              f'|dcommand| {dc:.3g} N m')  # fmt: skip
    print(f'largest |dq| {worst:.3g} rad')
    return 0 if worst <= 1e-9 else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    s = sub.add_parser('save')
    s.add_argument('path')
    s.add_argument('--quick', action='store_true')
    c = sub.add_parser('compare')
    c.add_argument('old')
    c.add_argument('new')
    args = ap.parse_args(argv)
    if args.cmd == 'save':
        return save(args.path, args.quick)
    return compare(args.old, args.new)


if __name__ == '__main__':
    sys.exit(main())
