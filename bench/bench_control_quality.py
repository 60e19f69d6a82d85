"""
Control quality map: max and RMS tracking error per joint on the standard motion (zero pose
-> (45, -30, 60, 30, 45, 60) deg in 2 s, hold, back in 2 s; 6 s simulated, 1 kHz servo), in
lockstep simulated time, for the variations of issue 6 part 3.

    .venv/bin/python bench/bench_control_quality.py [--quick]

Every row is one closed-loop run of the three nodes in one process
(:class:`puma560_control.composition.harness.LockstepLoop`, the schedule of
:func:`~puma560_control.composition.harness.run_standard_motion`),
so the numbers depend neither on the
machine's speed nor on its load, nor on numba's cache being warm: the nodes compile (or
load) all their code when they are built and the loop starts at t = 0 after that. What
would break it is a command later than the arm's lockstep timeout; ``periods`` (6000 per
run) and ``lockstep_timeouts`` (0; table footer, JSON ``stats``) say that none was.

The baseline is the shipped configuration (config/puma560.yaml): computed torque, full
model, printed Table A3 constants, configuration terms at 250 Hz (divider 4), 12-bit D/A,
friction in the plant and its feedforward in the servo, the plant on the measured
parameters. Each other row changes one thing. The 'MuJoCo plant' rows (group ``mujoco``) run
the same variations on arm_sim's ``plant: mujoco`` (MuJoCo's RK4 on the MJCF of the measured
parameters made consistent): the issue's goal is its Table A3 row within 1.5x the
baseline's RMS.

The divider rows set the arm's ``decimation`` to the divider, the dynamics node's
``rate_hz`` to 1000 / divider and the servo's ``stale_terms_s`` to
max(0.02, 2 x divider / 1000) s, so that the servo never falls back to evaluating the model
itself; the ``local ev.`` column counts the periods where it did (expected: 1, the very
first period, before the first terms arrived; then 0). The
``terms age`` column is the age of the configuration terms the servo used, t - stamp of the
joint state they were computed from [ms], mean and max over the motion.

Writes ``bench/out/control_quality.json`` and ``bench/out/control_quality.png`` (RMS error vs
divider, one line per joint; ``--quick``: ``control_quality_quick.*``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import OUT, fmt_markdown, fmt_table, isolate_ros, machine_info, machine_line, sig  # noqa: E402, I001

isolate_ros()  # before rclpy is imported (by the harness)

import numpy as np  # noqa: E402

from puma560_control.composition.harness import LockstepLoop, tracking_stats  # noqa: E402
from puma560_dynamics.friction import BREAKAWAY_TORQUE, VISCOUS_FRICTION  # noqa: E402

DIVIDERS = (1, 2, 4, 8, 16, 32)
SEEDS = (0, 1, 2, 3, 4)
SERVO_HZ = 1000.0  # the servo (and plant) rate of the standard motion


def divider_params(divider: int) -> tuple[dict, dict, dict]:
    """(arm, dynamics, servo) parameters of a divider: the arm decimates its states for the
    configuration node by the same factor, the node evaluates on each."""
    rate = SERVO_HZ / divider
    return ({'decimation': divider}, {'rate_hz': rate},
            {'stale_terms_s': max(0.02, 2.0 / rate)})  # fmt: skip


def cases(quick: bool) -> list[dict]:
    """The rows: name, group, arm / servo / dynamics overrides (None: defaults; False: no
    dynamics node)."""
    rows = [dict(name='baseline: CT full, Table A3, div 4', group='model', divider=4)]
    rows.append(
        dict(
            name='CT abbreviated model',
            group='model',
            servo={'variant': 'abbreviated'},
            dynamics={'variant': 'abbreviated'},
        )
    )
    rows.append(
        dict(
            name='CT measured constants',
            group='model',
            servo={'constants': 'measured'},
            dynamics={'constants': 'measured'},
        )
    )
    for s in SEEDS[:2] if quick else SEEDS:
        rows.append(
            dict(name=f'plant perturbed, seed {s}', group='plant', arm={'perturbation_seed': s})
        )
    rows.append(
        dict(name='plant + 2 kg payload (unknown)', group='plant', arm={'payload_mass': 2.0})
    )
    for d in (1, 32) if quick else DIVIDERS:
        if d == 4:
            continue  # = the baseline (same parameters)
        arm, dyn, servo = divider_params(d)
        rows.append(
            dict(
                name=f'dynamics divider {d} ({SERVO_HZ / d:g} Hz)',
                group='divider',
                divider=d,
                arm=arm,
                servo=servo,
                dynamics=dyn,
            )
        )
    rows.append(
        dict(
            name='terms in the servo every period',
            group='divider',
            servo={'local_model': True},
            dynamics=False,
        )
    )
    rows.append(dict(name='D/A quantization off', group='servo', servo={'dac_enabled': False}))
    rows.append(
        dict(
            name='friction off (plant and servo)',
            group='friction',
            arm={'friction': False},
            servo={'friction_compensation': False},
        )
    )
    rows.append(
        dict(
            name='friction on, not compensated',
            group='friction',
            servo={'friction_compensation': False},
        )
    )
    # The feedforward's default constants are the simulator's own (Table 7 and the assumed
    # viscous ones): the rows above compensate a perfectly known friction. The paper gives
    # no tolerance for Table 7's breakaway torques; its measured parameters carry 5-25 %
    # (Tables 4-6, A3), so the controller's friction off by 20 % either way:
    for factor in (0.8, 1.2):
        rows.append(
            dict(
                name=f'friction on, controller estimate x{factor:g}',
                group='friction',
                servo={'coulomb_friction': (factor * BREAKAWAY_TORQUE).tolist(),
                       'viscous_friction': (factor * np.array(VISCOUS_FRICTION)).tolist()},
            )
        )
    rows.append(dict(name='pd_gravity baseline', group='baseline', servo={'mode': 'pd_gravity'}))
    rows.append(dict(name='pd baseline', group='baseline', servo={'mode': 'pd'}, dynamics=False))
    for seed in (None,) if quick else (None, *SEEDS):  # identify's constants (issue 10)
        plant = 'measured plant' if seed is None else f'plant perturbed, seed {seed}'
        rows.append(dict(name=f'identified constants and friction, {plant}', group='identified',
                         arm={} if seed is None else {'perturbation_seed': seed},
                         identify=seed))  # fmt: skip
    rows.append(dict(name='plant + 2 kg payload, estimated, against Table A3',
                     group='identified', arm={'payload_mass': 2.0}, payload=True))
    rows.extend(mujoco_cases())
    return rows


MUJOCO = {'plant': 'mujoco'}
# the explicit-plant rows the MuJoCo rows repeat (``--mujoco`` runs these and those)
EXPLICIT_PAIRS = ('baseline: CT full, Table A3, div 4', 'CT measured constants',
                  'pd_gravity baseline', 'plant + 2 kg payload (unknown)',
                  'friction off (plant and servo)')


def mujoco_cases() -> list[dict]:
    """The same variations on arm_sim's MuJoCo plant (``plant: mujoco``: mj_step on the
    MJCF of the measured parameters made consistent, docs/ENGINES.md). 'consistent
    constants' gives the nodes lumped_constants(CONSISTENT), the MuJoCo arm's own model, as
    a constants file (the nodes take 'table_a3', 'measured' or a file)."""
    m = 'MuJoCo plant'
    return [
        dict(name=f'{m}: CT full, Table A3, div 4', group='mujoco', arm=MUJOCO),
        dict(name=f'{m}: CT measured constants', group='mujoco', arm=MUJOCO,
             servo={'constants': 'measured'}, dynamics={'constants': 'measured'}),
        dict(name=f'{m}: CT consistent constants', group='mujoco', arm=MUJOCO,
             consistent=True),
        dict(name=f'{m}: pd_gravity', group='mujoco', arm=MUJOCO, servo={'mode': 'pd_gravity'}),
        dict(name=f'{m} + 2 kg payload (unknown)', group='mujoco',
             arm={**MUJOCO, 'payload_mass': 2.0}),
        dict(name=f'{m}: friction off (plant and servo)', group='mujoco',
             arm={**MUJOCO, 'friction': False}, servo={'friction_compensation': False}),
    ]  # fmt: skip


def consistent_params(tmp: Path) -> dict:
    """The servo's and dynamics node's ``constants``: a file of lumped_constants(CONSISTENT)."""
    from puma560_dynamics import lumped_constants
    from puma560_dynamics.identification import save_constants
    from puma560_dynamics.parameters import CONSISTENT

    path = tmp / 'consistent.yaml'
    save_constants(path, lumped_constants(CONSISTENT), {'source': 'lumped_constants(CONSISTENT)'})
    return {'servo': {'constants': str(path)}, 'dynamics': {'constants': str(path)}}


def identified_params(c: dict, tmp: Path) -> dict:
    """For an 'identified' row: identify's procedure on its plant in lockstep (one period
    of the optimised excitation, :mod:`bench_identification`) or, for the payload row, its
    static poses; the constants file and friction for the servo and the dynamics node."""
    import bench_identification as bi

    from puma560_control.tools.identify import record_excitation, record_static_poses
    from puma560_control.tools.identify_core import default_excitation, identify
    from puma560_dynamics import ExplicitModel, table_a3_constants
    from puma560_dynamics.identification import (
        estimate_payload,
        payload_constants,
        save_constants,
    )

    path = tmp / f'{len(list(tmp.iterdir()))}.yaml'
    servo = {}
    # before the loop starts: its optimisation takes seconds, longer than the arm waits for
    # a command (the harness's lockstep timeout), which would make the recording another
    exc = None if c.get('payload') else default_excitation(seed=0)
    with LockstepLoop(arm=c['arm']) as loop:
        node, session = bi.attach(loop)
        try:
            if c.get('payload'):
                poses, torques = record_static_poses(session)
            else:
                rec = record_excitation(session, exc, 1)
        finally:
            bi.detach(loop, node)
    if c.get('payload'):
        a3 = table_a3_constants()
        mass, com_z = estimate_payload(poses, torques, ExplicitModel('full', a3))
        save_constants(path, payload_constants(a3, mass, com_z), {'payload_kg': mass})
        c['note'] = f'estimated {mass:.3f} kg at z6 = {com_z:.4f} m'
    else:
        f = identify(rec)
        save_constants(path, f, {'source': 'bench_control_quality'})
        servo = {'coulomb_friction': np.maximum(f.friction.coulomb, 0.0).tolist(),
                 'viscous_friction': np.maximum(f.friction.viscous, 0.0).tolist(),
                 'stiction_velocity': float(f.friction.velocity_scale)}  # fmt: skip
    return {'servo': {**servo, 'constants': str(path)}, 'dynamics': {'constants': str(path)}}


def run_case(arm=None, servo=None, dynamics=None) -> tuple[dict, dict, np.ndarray]:
    """The standard motion (:meth:`LockstepLoop.standard_motion`): the record, the servo's
    stats (with ``lockstep_timeouts``: the arm's, expected 0), and the age [s] of the terms
    used each period."""
    with LockstepLoop(arm=arm, servo=servo, dynamics=dynamics) as loop:
        node = loop.servo.core
        ages = []
        inner = node.current_terms

        def current_terms(q, t):  # measure the age of the terms actually used
            out = inner(q, t)
            fresh = node.terms is not None and abs(t - node.terms.stamp) <= node.stale_after
            ages.append(t - node.terms.stamp if fresh and not node.local_model else 0.0)
            return out

        node.current_terms = current_terms
        rec = loop.standard_motion()
        stats = {**node.stats, 'lockstep_timeouts': loop.arm.timeouts}
        return rec, stats, np.asarray(ages)


def overall_rms(st: dict) -> float:
    return float(np.sqrt(np.mean(st['rms'] ** 2)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='fewer seeds and dividers')
    ap.add_argument('--mujoco', action='store_true',
                    help='only the MuJoCo rows and their explicit counterparts (same run)')
    ap.add_argument('--verbose', action='store_true', help="show the nodes' log (else errors)")
    args = ap.parse_args(argv)
    if not args.verbose:
        import rclpy.logging as rlog

        for name in ('arm_sim', 'servo_node', 'dynamics_node'):
            rlog.set_logger_level(name, rlog.LoggingSeverity.ERROR)
    info = machine_info()
    print(machine_line(info))
    t0 = time.perf_counter()
    results = []
    rows = cases(args.quick)
    if args.mujoco:
        rows = [c for c in rows if c['group'] == 'mujoco' or c['name'] in EXPLICIT_PAIRS]
    tmp = Path(tempfile.mkdtemp(prefix='quality_constants_'))
    for k, c in enumerate(rows):
        t = time.perf_counter()
        if c['group'] == 'identified':
            c.update(identified_params(c, tmp))
        if c.get('consistent'):
            c.update(consistent_params(tmp))
        rec, stats, ages = run_case(c.get('arm'), c.get('servo'), c.get('dynamics'))
        st = tracking_stats(rec)
        r = {**{key: c.get(key) for key in ('name', 'group', 'divider', 'arm', 'servo',
                                            'dynamics')},
             'max_rad': st['max'].tolist(), 'rms_rad': st['rms'].tolist(),
             'overall_rms_rad': overall_rms(st), 'periods': int(len(rec['t'])),
             't_end_s': float(rec['t'][-1]), 'stats': stats,
             'note': c.get('note', ''),
             'terms_age_mean_s': float(ages.mean()) if ages.size else None,
             'terms_age_max_s': float(ages.max()) if ages.size else None,
             'wall_s': time.perf_counter() - t}  # fmt: skip
        results.append(r)
        print(
            f'  [{k + 1}/{len(rows)}] {c["name"]}: overall RMS '
            f'{r["overall_rms_rad"] * 1e3:.4f} mrad, {r["wall_s"]:.1f} s wall',
            flush=True,
        )

    base = results[0]['overall_rms_rad']
    headers = (['case'] + [f'max{j}' for j in range(1, 7)] + [f'rms{j}' for j in range(1, 7)]
               + ['RMS all', 'x base', 'local ev.', 'terms age'])  # fmt: skip
    table = []
    for r in results:
        s = r['stats']
        age = (
            '-'
            if r['terms_age_mean_s'] is None or r['servo'] and r['servo'].get('local_model')
            else f'{r["terms_age_mean_s"] * 1e3:.1f}/{r["terms_age_max_s"] * 1e3:.0f}'
        )
        if r['servo'] and r['servo'].get('mode') == 'pd':
            age, local = '-', '-'
        elif r['servo'] and r['servo'].get('local_model'):
            local = f'all ({s["local_evaluations"]})'
        else:
            local = str(s['local_evaluations'])
        table.append([r['name']] + [sig(x * 1e3) for x in r['max_rad']]
                     + [sig(x * 1e3) for x in r['rms_rad']]
                     + [sig(r['overall_rms_rad'] * 1e3), f'{r["overall_rms_rad"] / base:.2f}',
                        local, age])  # fmt: skip
    title = (
        'Tracking error on the standard motion (lockstep, 1 kHz servo, 6 s): max |e| and '
        'RMS e per joint [mrad]; RMS all = sqrt(mean of the joint RMS^2) [mrad]; x base = '
        'RMS all / baseline; local ev. = periods where the servo evaluated the model '
        'itself; terms age = mean/max age of the terms used [ms]'
    )
    print()
    print(fmt_table(headers, table, title))
    elapsed = time.perf_counter() - t0
    n_per = sorted({r['periods'] for r in results})
    timeouts = sum(r['stats']['lockstep_timeouts'] for r in results)
    print(
        f'\n{len(results)} runs, {elapsed:.0f} s wall. Lockstep: the numbers do not depend '
        f"on the machine's speed or load; periods per run {n_per} (6000), lockstep timeouts "
        f'{timeouts} (0: no command came later than the arm waits).'
    )

    OUT.mkdir(parents=True, exist_ok=True)
    stem = 'control_quality_quick' if args.quick else 'control_quality'
    if args.mujoco:
        stem = 'control_quality_mujoco'
    report = {'machine': info, 'loadavg_end': machine_info()['loadavg'], 'elapsed_s': elapsed,
              'units': 'rad, s', 'rows': results,
              'markdown': fmt_markdown(headers, table)}  # fmt: skip
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1))
    plot(results, OUT / f'{stem}.png')
    print(f'Wrote {OUT / (stem + ".json")} and {OUT / (stem + ".png")}')
    return 0


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    div = sorted((r for r in results if r['divider'] is not None), key=lambda r: r['divider'])
    x = [r['divider'] for r in div]
    rms = np.array([r['rms_rad'] for r in div]) * 1e3
    fig, ax = plt.subplots(figsize=(9.5, 5))
    for j in range(6):
        ax.plot(x, rms[:, j], 'o-', label=f'joint {j + 1}')
    ax.plot(x, [r['overall_rms_rad'] * 1e3 for r in div], 'k--', lw=2, label='all joints')
    local = next((r for r in results if r['servo'] and r['servo'].get('local_model')), None)
    if local is not None:
        ax.axhline(local['overall_rms_rad'] * 1e3, color='gray', ls=':',
                   label='all joints, terms in the servo every period')  # fmt: skip
    ax.set_xscale('log', base=2)
    ax.set_xticks(x, [f'{d}\n{1000 / d:g} Hz' for d in x])
    ax.set_yscale('log')
    ax.set_xlabel('dynamics update divider (configuration-terms rate)')
    ax.set_ylabel('RMS tracking error [mrad] (log)')
    ax.set_title(
        'Computed torque, 1 kHz servo: error vs configuration-terms rate\n'
        '(standard motion, lockstep; baseline = divider 4, 250 Hz)',
        fontsize=10,
    )
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8, loc='upper left', bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == '__main__':
    sys.exit(main())
