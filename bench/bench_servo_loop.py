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

Then: the QoS of the streams in the three-process layout (best effort, the shipped choice,
against reliable); optional scheduling (SCHED_FIFO 50 and CPU pinning) for the container;
and per layout the highest servo rate (1.5, 2, 3, 4 kHz) at which it still achieves
>= 99 % with its CPU under one core.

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
SEARCH_HZ = (1500.0, 2000.0, 3000.0, 4000.0)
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

    def measure(layout, rate, tag, extra=None):
        m = loopmon.run_layout(layout, rate, duration, env=env, config=CONFIG, bin_dir=BIN,
                               logs=logs, tag=tag, extra_params=extra)  # fmt: skip
        m['floor_pct'] = floor_cpu(layout)
        m['rms_ratio'] = m['tracking_rms_rad'] / lock if rate == GOAL_HZ else float('nan')
        print(f'  [{loopmon.SHORT[layout]} @ {rate:g} Hz{", " + tag if extra else ""}] CPU '
              f'{m["cpu_loop_pct"]:.0f} %, servo {m["servo_rate_hz"]:.1f} Hz, commands '
              f'{m["commands_hz"]:.1f} Hz, latency p50 {m["latency_p50_us"]:.0f} us, RMS x'
              f'{m["rms_ratio"]:.2f}, others {m["others_pct"]:.0f} %', flush=True)  # fmt: skip
        return m

    # -- the layouts at 1 kHz
    runs = [measure(layout, GOAL_HZ, f'{i}_1000') for i, layout in enumerate(layouts)]
    report['layouts'] = runs
    headers, rows = loopmon.layout_table(runs)
    print()
    print(fmt_table(headers, rows, "Layouts at 1 kHz (CPU of the layout's processes in % of "
                    'one core; floor: the least such a layout costs here; servo Hz from its '
                    '/diagnostics, commands Hz received by arm_sim; lat = state published -> '
                    'its command received, at arm_sim; RMS x = real-time tracking RMS / '
                    'lockstep; others = the rest of the machine, % of one core)'))
    report['layouts_markdown'] = fmt_markdown(headers, rows)
    verdicts = goal_lines(runs)
    print('\n'.join(verdicts))
    report['goals'] = verdicts

    if not args.quick:
        # -- QoS of the streams, three processes
        three = next((m for m in runs if m['layout'] == 'three processes'), None)
        if three is not None:
            rel = {'arm_sim': {'command_qos': 'reliable'},
                   'servo_node': {'state_qos': 'reliable'},
                   'dynamics_node': {'state_qos': 'reliable'}}  # fmt: skip
            m = measure('three processes', GOAL_HZ, 'qos_reliable', rel)
            report['qos'] = {'best_effort': three, 'reliable': m}
            headers, rows = loopmon.layout_table([three, m], ['best effort (shipped)', 'reliable'])
            print()
            print(fmt_table(headers, rows, 'Three processes: stream QoS of the subscribers'))
            report['qos_markdown'] = fmt_markdown(headers, rows)
        # -- scheduling, the container
        cont = next((m for m in runs if m['layout'].startswith('container (arm')), None)
        if cont is not None:
            fifo = {n: {'thread_priority': 50} for n in ('arm_sim', 'servo_node',
                                                         'dynamics_node')}  # fmt: skip
            pinned = {n: {'cpu_affinity': [1]} for n in ('arm_sim', 'servo_node')}
            pinned['dynamics_node'] = {'cpu_affinity': [0]}
            sched = [cont, measure(cont['layout'], GOAL_HZ, 'fifo', fifo),
                     measure(cont['layout'], GOAL_HZ, 'pinned', pinned)]  # fmt: skip
            report['scheduling'] = sched
            headers, rows = loopmon.layout_table(sched, ['normal (shipped)', 'SCHED_FIFO 50',
                                                 'pinned: loop CPU 1, dynamics CPU 0'])
            print()
            print(fmt_table(headers, rows, 'Container + dynamics: optional scheduling'))
            report['scheduling_markdown'] = fmt_markdown(headers, rows)
    # -- the highest rate per layout
    if not (args.quick or args.no_search):
        best = {}
        for i, layout in enumerate(layouts):
            base = next(m for m in runs if m['layout'] == layout)
            held = base if loopmon.sustains(base) else None
            for rate in SEARCH_HZ:
                if held is None:
                    break
                m = measure(layout, rate, f'{i}_{rate:g}')
                report.setdefault('search', []).append(m)
                if not loopmon.sustains(m):
                    break
                held = m
            best[layout] = None if held is None else held['rate_hz']
        report['highest_rate_hz'] = best
        print()
        print('Highest servo rate with >= 99 % achieved and the CPU under one core (tried '
              f'1, {", ".join(f"{r / 1e3:g}" for r in SEARCH_HZ)} kHz):')
        for layout, r in best.items():
            print(f'  {layout}: ' + (f'{r:g} Hz' if r else 'none of the tried rates'))
    elapsed = time.perf_counter() - t_start
    report['elapsed_s'] = elapsed
    print(f'\n{elapsed:.0f} s. {machine_line()} (at the end)')
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1, default=float))
    print(f'Wrote {OUT / (stem + ".json")}')
    return 0


def goal_lines(runs: list[dict]) -> list[str]:
    out = []
    for m in runs:
        goal = GOALS.get(m['layout'])
        if goal is None:
            continue
        cpu, hz, ratio, lat = goal
        checks = [(f'CPU {m["cpu_loop_pct"]:.0f} % <= {cpu:g}', m['cpu_loop_pct'] <= cpu),
                  (f'servo {m["servo_rate_hz"]:.1f} Hz >= {hz:g}', m['servo_rate_hz'] >= hz),
                  (f'RMS x{m["rms_ratio"]:.2f} <= {ratio:g}', m['rms_ratio'] <= ratio),
                  (f'latency p50 {m["latency_p50_us"]:.0f} us <= {lat:g}',
                   m['latency_p50_us'] <= lat)]  # fmt: skip
        out.append(f'goal, {loopmon.SHORT[m["layout"]]}: '
                   + ', '.join(f'{text} {"MET" if ok else "NOT MET"}' for text, ok in checks))
    return out


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print('interrupted (processes stopped)', file=sys.stderr)
        sys.exit(130)
