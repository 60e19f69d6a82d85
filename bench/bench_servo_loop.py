"""
The servo loop over ROS 2 in real time: arm_sim, dynamics_node and servo_node as three
processes on loopback (the console scripts with config/puma560.yaml), measured by a fourth
(:mod:`loopmon`), for several servo rates with the dynamics at a quarter of it.

    .venv/bin/python bench/bench_servo_loop.py [--rates 500 1000 2000 ...] [--duration S]
                                               [--executor single|events|both] [--quick]

Per rate: arm_sim ``publish_rate_hz`` = servo ``rate_hz`` = R, dynamics_node ``rate_hz`` =
R / 4; a fresh ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; the monitor waits
until the loop runs, then send_goal starts a 10 s motion (the standard target and back,
twice) and the window of ``--duration`` s (default 10) begins. Before each rate the script
waits (up to 10 s) for the machine to be at most 25 % busy. Reported: achieved servo rate,
period deviation from nominal (p50/p99/max, % of the period), missed deadlines (periods >
1.5x nominal), latency from the joint state's stamp to the receipt of the error message
computed from it (p50/p99), the dynamics update rate and the terms' age at receipt, CPU per
process (% of one core; for the servo also per period), what the rest of the machine used
meanwhile (other users), and how busy the whole machine was (% of all cores).

Rates: 500, 1000 and 2000 Hz, then a search for the highest sustained rate (p99 period
deviation under 10 % and achieved rate within 1 % of nominal) on the grid
100, 250, 500, 750, 1000, 1500, 2000, 2500, 3000, 4000, 5000 Hz: upward from the highest
rate that held, or downward from 500 Hz if none did (at most three more runs each).

Executors: ``events`` runs the console scripts as shipped (``runner.run``: EventsExecutor);
``single`` runs the same node classes on a SingleThreadedExecutor (bench/single_runner.py),
the executor the scripts used before. Default: both,
interleaved per rate. First, the "floor": the jitter this machine allows before any project
code runs, from a plain Python loop sleeping to 1 ms deadlines and an empty 1 kHz rclpy timer
alone in a process (per executor).

These are one run's distributions on a shared machine: nothing here passes or fails on time.
Writes ``bench/out/servo_loop.json`` and ``bench/out/servo_loop.png`` (period histogram per
rate); the nodes' logs and the monitor's raw arrays go to ``bench/out/servo_loop_logs/``.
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

import loopmon  # noqa: E402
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

DEFAULT_RATES = (500, 1000, 2000)
# The search grid beyond the defaults: up from the highest sustained rate, down from 500 Hz
# when nothing holds (at most three more runs per executor).
SEARCH = (100, 250, 500, 750, 1000, 1500, 2000, 2500, 3000, 4000, 5000)
GOAL_HZ = 1000.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument(
        '--rates',
        type=float,
        nargs='+',
        default=None,
        help=f'servo rates [Hz] (default {" ".join(map(str, DEFAULT_RATES))})',
    )
    ap.add_argument('--duration', type=float, default=None, help='window per rate [s] (10)')
    ap.add_argument('--quick', action='store_true', help='500, 1000, 2000 Hz, 5 s each')
    ap.add_argument(
        '--executor',
        choices=('single', 'events', 'both'),
        default='both',
        help="'events': the console scripts as shipped (EventsExecutor); 'single': the "
        "same nodes on a SingleThreadedExecutor (bench/single_runner.py); 'both': each "
        'rate with both',
    )
    args = ap.parse_args(argv)
    rates = args.rates or ((500, 1000, 2000) if args.quick else DEFAULT_RATES)
    duration = args.duration or (5.0 if args.quick else 10.0)

    executors = ('single', 'events') if args.executor == 'both' else (args.executor,)
    if args.quick and args.executor == 'both':
        executors = ('events',)

    # Ctrl-C stops the nodes (run_loop's finally), also when a shell started this in the
    # background with SIGINT ignored; SIGTERM likewise.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    domain = isolate_ros(localhost=True)
    env = dict(os.environ)
    info = machine_info()
    print(machine_line(info))
    print(f'ROS_DOMAIN_ID={domain}, discovery LOCALHOST; window {duration:g} s per rate; '
          f'executors {", ".join(executors)}')  # fmt: skip
    stem = 'servo_loop_quick' if args.quick else 'servo_loop'
    logs = OUT / f'{stem}_logs'
    t_start = time.perf_counter()
    results = {ex: [] for ex in executors}

    def measure(rate: float, ex: str) -> dict:
        t = time.perf_counter()
        m = loopmon.run_loop(rate, duration, env=env, config=CONFIG, bin_dir=BIN, logs=logs,
                             tag=f'{ex}_{rate:g}Hz', executor=ex)  # fmt: skip
        m['loadavg_after'] = machine_info()['loadavg']
        results[ex].append(m)
        T = 1.0 / rate
        print(f'  [{ex}] {rate:g} Hz: achieved {m["servo_rate_hz"]:.1f} Hz, p99 dev '
              f'{100 * m["period_dev_p99_s"] / T:.1f} %, missed {m["missed_deadlines"]}, '
              f'dynamics {m["dynamics_rate_hz"]:.1f} Hz, busy {m["machine_busy_pct"]:.0f} % '
              f'({time.perf_counter() - t:.0f} s)', flush=True)  # fmt: skip
        return m

    floors = {ex: loopmon.timer_floor(GOAL_HZ, ex, env) for ex in ('sleep', *executors)}
    for ex, f in floors.items():
        what = ('a plain Python loop sleeping to 1 ms deadlines' if ex == 'sleep'
                else f'an empty {GOAL_HZ:g} Hz rclpy timer alone ({ex})')  # fmt: skip
        print(f'  floor: {what}: period dev p50 {f["dev_p50_pct"]:.1f} %, p99 '
              f'{f["dev_p99_pct"]:.1f} %, missed {f["missed"]} of {f["periods"]} (machine '
              f'{f["machine_busy_pct"]:.0f} % busy)')  # fmt: skip

    for rate in rates:  # interleaved, so that both executors see similar machine noise
        for ex in executors:
            measure(rate, ex)
    if not args.rates:  # search: up while the highest holds, down while the lowest fails
        for ex in executors:
            for _ in range(3):
                done = {m['rate_hz']: loopmon.sustains(m) for m in results[ex]}
                ok = [r for r, good in done.items() if good]
                top = max(ok, default=None)
                if top is None:
                    nxt = next((r for r in reversed(SEARCH) if r < min(done)), None)
                else:
                    nxt = next((r for r in SEARCH if r > top and r not in done), None)
                    if nxt is not None and any(r < nxt and not g for r, g in done.items()
                                               if r > top):  # fmt: skip
                        nxt = None  # a rate between top and nxt already failed
                if nxt is None:
                    break
                measure(float(nxt), ex)

    report = {'machine': info, 'duration_s': duration, 'ros_domain_id': domain,
              'timer_floor': floors, 'executors': {}}  # fmt: skip
    for ex in executors:
        res = sorted(results[ex], key=_rate)
        label = EXECUTOR_LABEL[ex]
        headers, rows = loopmon.loop_table(res)
        print()
        print(fmt_table(headers, rows, f'Servo loop over ROS 2, three processes on loopback, '
                        f'{label} (dev = |period - nominal| in % of the period; missed = '
                        'periods > 1.5x; lat = joint-state stamp -> receipt of the error '
                        'message; CPU in % of one core; others = the rest of the machine, % of '
                        'one core; busy = whole machine, % of all cores; busy before = the '
                        'same in the 1 s before the nodes started)'))  # fmt: skip
        extra_h, extra = detail_table(res)
        print()
        print(
            fmt_table(
                extra_h,
                extra,
                'Details (stamp->servo pub: joint-state stamp to the '
                "servo's write of the error message; same state: periods that reused "
                'the previous joint state; local ev.: last servo status line; mon. '
                'lost: messages the monitor missed, error/joint_states/terms)',
            )
        )
        best = max((m['rate_hz'] for m in res if loopmon.sustains(m)), default=None)
        failed_below = [
            m['rate_hz']
            for m in res
            if best is not None and m['rate_hz'] < best and not loopmon.sustains(m)
        ]
        at_goal = next((m for m in res if m['rate_hz'] == GOAL_HZ), None)
        goal_met = None
        print()
        if best is None:
            print(f'[{ex}] highest sustained servo rate: none of the measured rates')
        else:
            note = f' (but not at {failed_below} Hz)' if failed_below else ''
            print(f'[{ex}] highest sustained servo rate (p99 period deviation < 10 %, rate '
                  f'within 1 %): {best:g} Hz{note}')  # fmt: skip
        if at_goal is not None:
            dyn_ok = at_goal['dynamics_rate_hz'] > 0.99 * GOAL_HZ / 4
            goal_met = bool(loopmon.sustains(at_goal) and dyn_ok)
            print(f'[{ex}] goal (>= 1 kHz servo with 250 Hz configuration updates on '
                  f'{info["cores"]} cores): {"MET" if goal_met else "NOT MET"} in this run '
                  f'(1 kHz: p99 dev {100 * at_goal["period_dev_p99_s"] * GOAL_HZ:.1f} %, '
                  f'achieved {at_goal["servo_rate_hz"]:.1f} Hz, dynamics '
                  f'{at_goal["dynamics_rate_hz"]:.1f} Hz)')  # fmt: skip
        report['executors'][ex] = {
            'label': label, 'highest_sustained_hz': best, 'goal_met': goal_met,
            'results': res, 'markdown': fmt_markdown(headers, rows),
            'markdown_details': fmt_markdown(extra_h, extra)}  # fmt: skip
    elapsed = time.perf_counter() - t_start
    print(
        f'\n{sum(len(r) for r in results.values())} runs, {elapsed:.0f} s. '
        f'{machine_line()} (at the end)'
    )
    report['elapsed_s'] = elapsed
    report['loadavg_end'] = machine_info()['loadavg']
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1))
    for ex in executors:
        suffix = '' if ex == 'single' else f'_{ex}'
        loopmon.plot_histograms(sorted(results[ex], key=_rate), OUT / f'{stem}{suffix}.png',
                                f'servo period histograms, three processes on loopback, '
                                f'{EXECUTOR_LABEL[ex]}, {duration:g} s per rate '
                                f'({info["cpu"]}, {info["cores"]} cores)')  # fmt: skip
        print(f'Wrote {OUT / (stem + suffix + ".png")}')
    print(f'Wrote {OUT / (stem + ".json")}')
    return 0


EXECUTOR_LABEL = {'events': 'console scripts as shipped (EventsExecutor)',
                  'single': 'what-if: same nodes on a SingleThreadedExecutor'}  # fmt: skip


def _rate(m: dict) -> float:
    return m['rate_hz']


def detail_table(res: list[dict]) -> tuple[list[str], list[list[str]]]:
    headers = ['servo Hz', 'stamp->servo pub p50 us', 'p99 us', 'same state %', 'arm Hz',
               'arm dev p99 %', 'dyn dev p99 %', 'stale warn.', 'local ev.',
               'mon. lost e/j/t', 'exit codes']  # fmt: skip
    rows = [[f'{m["rate_hz"]:g}', f'{m["servo_pub_p50_s"] * 1e6:.0f}',
             f'{m["servo_pub_p99_s"] * 1e6:.0f}', f'{100 * m["same_state_fraction"]:.1f}',
             f'{m["arm_rate_hz"]:.1f}', pct_of_period(m['arm_period_dev_p99_s'], m['rate_hz']),
             pct_of_period(m['dynamics_period_dev_p99_s'], m['dynamics_hz_nominal']),
             str(m['servo_log']['stale_warnings']),
             str(m['servo_log']['local_evaluations_last_status']),
             '/'.join(str(v) for v in m['monitor_lost'].values()),
             ' '.join(f'{k[0]}{v}' for k, v in m['exit_codes'].items())]
            for m in res]  # fmt: skip
    return headers, rows


def pct_of_period(x: float, hz: float) -> str:
    return f'{100 * x * hz:.1f}'


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print('interrupted (processes stopped)', file=sys.stderr)
        sys.exit(130)
