"""
Lockstep fingerprint: every row of the control quality map (bench/bench_control_quality.py)
run once, its record (t, q, q_ref, command per servo period) saved, so that a change of the
nodes can be checked against the results it must keep ("lockstep numbers bit for bit").

    .venv/bin/python tools/lockstep_fingerprint.py save  FILE.npz [--quick] [--cold]
    .venv/bin/python tools/lockstep_fingerprint.py compare OLD.npz NEW.npz

``save`` also keeps each row's count of the arm's lockstep timeouts (a command later than
the arm waited: 0 expected) and prints it. ``--cold`` runs with an empty numba cache (a new
temporary ``NUMBA_CACHE_DIR``, removed after), as a fresh clone does: everything compiles
in this process, and the rows must still be those of a warm run.

``compare`` prints, per row, the number of periods and the largest difference of q, q_ref
[rad] and of the command [N m] (and the rows' timeouts where either has some), and exits 1
if a row's q differs by more than 1e-9 rad (the docs' "the same": docs/RESULTS.md, "Closed
loop, per joint").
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
    from bench_control_quality import cases, consistent_params, identified_params, run_case

    for name in ('arm_sim', 'servo_node', 'dynamics_node', 'identify'):
        rlog.set_logger_level(name, rlog.LoggingSeverity.ERROR)
    out = {}
    tmp = Path(tempfile.mkdtemp(prefix='fingerprint_'))
    for k, c in enumerate(cases(quick)):
        if c['group'] == 'identified':
            c.update(identified_params(c, tmp))
        if c.get('consistent'):
            c.update(consistent_params(tmp))
        rec, stats, _ = run_case(c.get('arm'), c.get('servo'), c.get('dynamics'))
        for key in ('t', 'q', 'q_ref', 'command'):
            out[f'{k:02d}|{c["name"]}|{key}'] = rec[key]
        out[f'{k:02d}|{c["name"]}|timeouts'] = np.array(stats['lockstep_timeouts'])
        print(f'  {c["name"]}: {len(rec["t"])} periods, {stats["lockstep_timeouts"]} lockstep '
              'timeouts', flush=True)  # fmt: skip
    np.savez_compressed(path, **out)
    print(f'wrote {path}')
    return 0


def compare(old: str, new: str) -> int:
    """Rows matched by name (a row added or moved in the map does not shift the others)."""
    a, b = np.load(old), np.load(new)

    def rows(f):
        return {k.split('|')[1]: k.rsplit('|', 1)[0] for k in f.files}

    ra, rb = rows(a), rows(b)
    worst = 0.0
    for name, ka in ra.items():
        kb = rb.get(name)
        if kb is None:
            print(f'{name}: missing in {new}')
            worst = np.inf
            continue
        ta, tb = a[f'{ka}|t'], b[f'{kb}|t']
        n = min(len(ta), len(tb))
        shift = '' if len(ta) == len(tb) else f' (periods {len(ta)} vs {len(tb)})'
        if not np.array_equal(ta[-n:], tb[-n:]):
            print(f'{name}: different period times{shift}')
            worst = np.inf
            continue
        dq = np.abs(a[f'{ka}|q'][-n:] - b[f'{kb}|q'][-n:]).max()
        dr = np.abs(a[f'{ka}|q_ref'][-n:] - b[f'{kb}|q_ref'][-n:]).max()
        dc = np.abs(a[f'{ka}|command'][-n:] - b[f'{kb}|command'][-n:]).max()
        worst = max(worst, dq)
        ta, tb = (int(f[f'{k}|timeouts']) if f'{k}|timeouts' in f.files else None
                  for f, k in ((a, ka), (b, kb)))  # fmt: skip
        timeouts = f', lockstep timeouts {ta} vs {tb}' if ta or tb else ''
        print(f'{name}: {n} periods{shift}, max |dq| {dq:.3g} rad, |dq_ref| {dr:.3g} rad, '
              f'|dcommand| {dc:.3g} N m{timeouts}')  # fmt: skip
    for name in set(rb) - set(ra):
        print(f'{name}: new in {new}')
    print(f'largest |dq| {worst:.3g} rad')
    return 0 if worst <= 1e-9 else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    s = sub.add_parser('save')
    s.add_argument('path')
    s.add_argument('--quick', action='store_true')
    s.add_argument('--cold', action='store_true',
                   help="an empty numba cache (a fresh clone's): everything compiles")
    c = sub.add_parser('compare')
    c.add_argument('old')
    c.add_argument('new')
    args = ap.parse_args(argv)
    if args.cmd == 'save':
        if not args.cold:
            return save(args.path, args.quick)
        import os
        import shutil
        import tempfile

        if 'puma560_dynamics' in sys.modules:
            raise RuntimeError('--cold: the models were imported before the cache was set')
        cache = tempfile.mkdtemp(prefix='fingerprint_numba_')
        os.environ['NUMBA_CACHE_DIR'] = cache  # read when puma560_dynamics is imported
        try:
            return save(args.path, args.quick)
        finally:
            shutil.rmtree(cache, ignore_errors=True)
    return compare(args.old, args.new)


if __name__ == '__main__':
    sys.exit(main())
