"""
The servo loop over ROS 2 in real time, per process layout: CPU, servo rate, tracking
against lockstep and stamp -> command latency, with this machine's floors measured in the
same run.

    .venv/bin/python bench/bench_servo_loop.py [--quick] [--layouts N ...] [--no-search]

Layouts (:data:`loopmon.LAYOUTS`): the three console scripts as separate processes; the
container with arm_sim and servo_node (direct in-process links) and dynamics_node as its
own process, the configuration terms crossing at 250 Hz (the paper's split); the same
container with topics inside instead of direct links (what the direct links save); all
three in one container. Each with the shipped config/puma560.yaml (servo and arm at the rate,
dynamics at a quarter), a fresh ROS domain on loopback, the motion of :data:`loopmon.MOTION`
(the standard target and back, twice, 10 s) sent once by the monitor, and a 10 s window
from the goal. Before each run the script waits (up to 10 s) for the machine to be at most
25 % busy.

Reported per layout at 1 kHz: CPU of the layout's processes [% of one core] over the window
(/proc, all threads) beside its floor (below) and the ratio; the servo's achieved rate
(its periods per second, from its /diagnostics) and the effort commands arm_sim received
per second; missed periods (> 1.5 x nominal); the servo's period and execution time p99;
the latency at arm_sim from publishing a state to receiving the command computed from it
(p50, p99); the real-time tracking RMS over the motion against the same motion in lockstep
(:func:`loopmon.lockstep_rms`); the dynamics rate; what the rest of the machine used.

Floors (same run; :func:`loopmon.floor`): an empty 1 kHz timer alone (the least any
real-time loop here costs), a JointState and a 6-value answer exchanged each period between
two processes (what a process boundary in the loop costs, reliable and best effort), the
same two nodes in one process, and a plain Python loop sleeping to 1 ms deadlines (the
jitter this VM allows). The floor of a layout: two processes for "three processes" (the
loop crosses a process boundary twice per period), the timer for the containers (the loop
is a timer and function calls).

Every configuration runs ``--repeats`` times (3), the configurations interleaved round by
round so that each sees the same noise; the tables give the medians, every run is listed,
and each goal says in how many runs it was met. Besides the four layouts: the three
processes with reliable stream subscriptions (against the shipped best effort), and the
container with SCHED_FIFO 50 or with CPU pinning (optional scheduling). Then each layout
once at 1.5, 2 and 3 kHz (with an empty timer's floor at each rate): the highest servo rate
at which it still achieves >= 99 % with its CPU under one core.

These are one run's numbers on a shared machine: nothing here passes or fails on time.
Writes ``bench/out/servo_loop.json`` (``servo_loop_quick.json`` with ``--quick``); logs in
``bench/out/servo_loop_logs/``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import (  # noqa: E402
    BIN,
    CONFIG,
    OUT,
    fmt_markdown,
    fmt_table,
    isolate_ros,
    machine_info,
    machine_line,
)

domain = isolate_ros(localhost=True)  # before rclpy is imported (loopmon.lockstep_rms)

import loopmon  # noqa: E402

GOAL_HZ = 1000.0
SEARCH_HZ = (1500.0, 2000.0, 3000.0)
# The goals per layout: CPU [% of one core], rate [Hz], RMS ratio, latency p50 [us]
GOALS = {'three processes': (80.0, 990.0, 2.0, 500.0),
         'container (arm_sim + servo_node), dynamics_node separate': (50.0, 990.0, 2.0, 200.0)}
FLOOR_OF = {'three processes': 'two processes'}  # others: the timer


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help='5 s windows, no search, no extras')
    ap.add_argument('--layouts', type=int, nargs='+', help='indices into loopmon.LAYOUTS')
    ap.add_argument('--no-search', action='store_true', help='skip the highest-rate search')
    ap.add_argument('--duration', type=float, help='window per run [s] (10)')
    ap.add_argument('--repeats', type=int, default=3, help='runs per configuration (3)')
    ap.add_argument('--mujoco', action='store_true',
                    help='also each layout with arm_sim on the MuJoCo plant, interleaved')
    ap.add_argument('--pin', action='store_true',
                    help="every configuration pinned as make demo pins: the loop's nodes "
                         '(arm_sim, servo_node) on the last CPU, dynamics_node on the others '
                         '(their cpu_affinity parameters)')
    args = ap.parse_args(argv)
    duration = args.duration or (5.0 if args.quick else loopmon.MOTION_S)
    names = list(loopmon.LAYOUTS)
    layouts = [names[i] for i in args.layouts] if args.layouts else names
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    env = dict(os.environ)
    info = machine_info()
    print(machine_line(info))
    print(f'ROS_DOMAIN_ID={domain}, discovery LOCALHOST; {duration:g} s windows', flush=True)
    stem = 'servo_loop_quick' if args.quick else 'servo_loop'
    logs = OUT / f'{stem}_logs'
    t_start = time.perf_counter()
    report = {'machine': info, 'duration_s': duration, 'ros_domain_id': domain}

    # -- floors
    floors = {}
    for kind, rel in (('timer', 'reliable'), ('two processes', 'reliable'),
                      ('two processes', 'best_effort'), ('one process', 'reliable'),
                      ('sleep', 'reliable')):  # fmt: skip
        loopmon.wait_quiet()
        f = loopmon.floor(kind, env, GOAL_HZ, reliability=rel)
        key = kind if kind in ('timer', 'sleep', 'one process') else f'{kind}, {rel}'
        floors[key] = f
        print(f'  floor {key}: CPU {f["cpu_pct"]:.1f} %, period dev p99 '
              f'{f["dev_p99_pct"]:.0f} %, missed {f["missed"]} of {f["periods"]} (machine '
              f'{f["machine_busy_pct"]:.0f} % busy)', flush=True)  # fmt: skip
    report['floors'] = floors

    def floor_cpu(layout: str) -> float:
        kind = FLOOR_OF.get(layout, 'timer')
        return floors[f'{kind}, best_effort' if kind == 'two processes' else kind]['cpu_pct']

    lock = loopmon.lockstep_rms(GOAL_HZ, duration)
    report['lockstep_rms_rad'] = lock
    print(f'  lockstep, same motion: tracking RMS {lock * 1e3:.4f} mrad', flush=True)

    if args.pin:
        pins = loopmon.pinned_params()[0]
        print('  pinned: ' + (', '.join(f'{n} on CPU {v["cpu_affinity"]}' for n, v in
                                        pins.items()) or 'no (one CPU)'), flush=True)

    def measure(layout, rate, tag, extra=None):
        if args.pin:
            extra = loopmon.pinned_params(extra)[0]
        m = loopmon.run_layout(layout, rate, duration, env=env, config=CONFIG, bin_dir=BIN,
                               logs=logs, tag=tag, extra_params=extra)  # fmt: skip
        m['floor_pct'] = floor_cpu(layout)
        m['rms_ratio'] = m['tracking_rms_rad'] / lock if rate == GOAL_HZ else float('nan')
        print(f'  [{loopmon.SHORT[layout]} @ {rate:g} Hz{", " + tag if extra else ""}] CPU '
              f'{m["cpu_loop_pct"]:.0f} %, servo {m["servo_rate_hz"]:.1f} Hz, commands '
              f'{m["commands_hz"]:.1f} Hz, latency p50 {m["latency_p50_us"]:.0f} us, RMS x'
              f'{m["rms_ratio"]:.2f}, others {m["others_pct"]:.0f} %', flush=True)  # fmt: skip
        return m

    # -- the configurations at 1 kHz, in interleaved rounds (each sees the same noise)
    configs = [(loopmon.SHORT[layout], layout, None) for layout in layouts]
    if args.mujoco:  # the same layouts with MuJoCo as the arm (issue 15), in the same rounds
        configs += [(f'{loopmon.SHORT[layout]}, MuJoCo plant', layout,
                     {'arm_sim': {'plant': 'mujoco'}}) for layout in layouts]  # fmt: skip
    if not args.quick:
        configs += [
            ('three processes, reliable streams', 'three processes',
             {'arm_sim': {'command_qos': 'reliable'}, 'servo_node': {'state_qos': 'reliable'},
              'dynamics_node': {'state_qos': 'reliable'}}),
            ('container + dynamics, SCHED_FIFO 50', names[1],
             {n: {'thread_priority': 50} for n in ('arm_sim', 'servo_node', 'dynamics_node')}),
            ('container + dynamics, pinned (loop CPU 1, dynamics CPU 0)', names[1],
             {'arm_sim': {'cpu_affinity': [1]}, 'servo_node': {'cpu_affinity': [1]},
              'dynamics_node': {'cpu_affinity': [0]}}),
        ]  # fmt: skip
    samples = {label: [] for label, _, _ in configs}
    for r in range(args.repeats):
        for k, (label, layout, extra) in enumerate(configs):
            if extra is not None and layout not in layouts:
                continue
            samples[label].append(measure(layout, GOAL_HZ, f'{k}_{r}', extra))
    med = {label: loopmon.median_run(rs) for label, rs in samples.items() if rs}
    report['runs'] = samples
    report['median'] = med

    def table(labels, title):
        rs = [med[x] for x in labels if x in med]
        headers, rows = loopmon.layout_table(rs, [x for x in labels if x in med])
        print()
        print(fmt_table(headers, rows, title))
        return fmt_markdown(headers, rows)

    report['layouts_markdown'] = table(
        [loopmon.SHORT[x] for x in layouts],
        f"Layouts at 1 kHz, median of {args.repeats} interleaved runs (CPU of the layout's "
        'processes in % of one core; floor: the least such a layout costs here; servo Hz from '
        'its /diagnostics, commands Hz received by arm_sim; lat = state published -> its '
        'command received, at arm_sim; RMS x = real-time tracking RMS / lockstep; others = '
        'the rest of the machine, % of one core)')
    if args.mujoco:
        report['mujoco_markdown'] = table(
            [x for layout in layouts
             for x in (loopmon.SHORT[layout], f'{loopmon.SHORT[layout]}, MuJoCo plant')],
            'Our equations vs MuJoCo as the arm (arm_sim plant:=mujoco), same rounds (median)')
    spread = []
    for label, rs in samples.items():
        hz = ', '.join(f'{m["servo_rate_hz"]:.1f}' for m in rs)
        cpu = ', '.join(f'{m["cpu_loop_pct"]:.0f}' for m in rs)
        spread.append(f'  {label}: servo Hz {hz}; CPU % {cpu}')
    print('every run:')
    print('\n'.join(spread))
    report['spread'] = spread
    verdicts = goal_lines(samples)
    print('\n'.join(verdicts))
    report['goals'] = verdicts
    if not args.quick:
        report['qos_markdown'] = table(['three processes', 'three processes, reliable streams'],
                                       'Three processes: the stream subscriptions best effort '
                                       '(shipped) or reliable (median)')
        report['scheduling_markdown'] = table(
            [loopmon.SHORT[names[1]], 'container + dynamics, SCHED_FIFO 50',
             'container + dynamics, pinned (loop CPU 1, dynamics CPU 0)'],
            'Container + dynamics: optional scheduling (median)')

    # -- higher rates: each layout once per rate (dynamics at a quarter), the timer's floor
    if not (args.quick or args.no_search):
        best, search = {}, []
        for rate in SEARCH_HZ:
            loopmon.wait_quiet()
            f = loopmon.floor('timer', env, rate)
            print(f'  floor timer at {rate:g} Hz: CPU {f["cpu_pct"]:.1f} %, missed '
                  f'{f["missed"]} of {f["periods"]}', flush=True)  # fmt: skip
            search.append({'rate_hz': rate, 'timer_floor': f})
        for i, layout in enumerate(layouts):
            m1 = med[loopmon.SHORT[layout]]
            best[layout] = GOAL_HZ if loopmon.sustains(m1) else None
            for rate in SEARCH_HZ:
                m = measure(layout, rate, f'{i}_{rate:g}')
                search.append(m)
                if loopmon.sustains(m):
                    best[layout] = rate
                elif m['cpu_loop_pct'] >= 100.0 or m['servo_rate_hz'] < 0.9 * rate:
                    break  # clearly past what this layout holds here
        report['search'] = search
        report['highest_rate_hz'] = best
        print()
        print('Highest servo rate with >= 99 % achieved and the CPU under one core (1 kHz: '
              f'the median; tried {", ".join(f"{r / 1e3:g}" for r in SEARCH_HZ)} kHz once):')
        for layout, r in best.items():
            print(f'  {layout}: ' + (f'{r:g} Hz' if r else 'none of the tried rates'))
        for m in search:
            if 'layout' in m:
                print(f'  {loopmon.SHORT[m["layout"]]} at {m["rate_hz"]:g} Hz: '
                      f'{100 * m["servo_rate_hz"] / m["rate_hz"]:.1f} % achieved, CPU '
                      f'{m["cpu_loop_pct"]:.0f} %')  # fmt: skip
    elapsed = time.perf_counter() - t_start
    report['elapsed_s'] = elapsed
    print(f'\n{elapsed:.0f} s. {machine_line()} (at the end)')
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1, default=float))
    print(f'Wrote {OUT / (stem + ".json")}')
    return 0


def goal_lines(samples: dict[str, list[dict]]) -> list[str]:
    """The issue's goals against the median of each layout's runs, and in how many runs each
    was met."""
    out = []
    for layout, goal in GOALS.items():
        rs = samples.get(loopmon.SHORT[layout])
        if not rs:
            continue
        m = loopmon.median_run(rs)
        cpu, hz, ratio, lat = goal
        checks = [(f'CPU {m["cpu_loop_pct"]:.0f} % <= {cpu:g}', 'cpu_loop_pct', cpu, -1),
                  (f'servo {m["servo_rate_hz"]:.1f} Hz >= {hz:g}', 'servo_rate_hz', hz, 1),
                  (f'RMS x{m["rms_ratio"]:.2f} <= {ratio:g}', 'rms_ratio', ratio, -1),
                  (f'latency p50 {m["latency_p50_us"]:.0f} us <= {lat:g}', 'latency_p50_us',
                   lat, -1)]  # fmt: skip
        parts = []
        for text, key, bound, sign in checks:
            n = sum(1 for r in rs if sign * (r[key] - bound) >= 0)
            ok = sign * (m[key] - bound) >= 0
            parts.append(f'{text} {"MET" if ok else "NOT MET"} ({n}/{len(rs)} runs)')
        out.append(f'goal, {loopmon.SHORT[layout]} (median): ' + ', '.join(parts))
    return out


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print('interrupted (processes stopped)', file=sys.stderr)
        sys.exit(130)
