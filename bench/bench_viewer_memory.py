"""
The viewer's memory over a long run (issue 18: what grows in the soak), with no ROS and no
browser: the soak's first 40 minutes of drawing in well under a minute.

    .venv/bin/python bench/bench_viewer_memory.py [--minutes 40] [--draw-hz 30] [--seed 18]
        [--out bench/out/viewer_memory.json]

The viewer's own page (:class:`~puma560_control.tools.viewer.scene.ViewerScene`, live mode,
on a real viser server on a free loopback port, no client connected: as in the soak) is fed
what the viewer node hands it there, on a simulated clock, as fast as it goes: the measured
and reference joint angles at every draw (``--draw-hz``, the viewer's default 30), the
servo's ``~/error`` at the plots' resolution (50 Hz), the three nodes' diagnostics once a
second, a new goal every 1.5 s (the 30-minute soak's pace; every third a Cartesian target,
shown as the target frame) with its verdict on the status line, and the arm moving towards
each goal. Each draw pushes what changed, as the viewer's timer does. This process's RSS
(VmRSS) is read every simulated minute.

CPython keeps freed tuples of 1 to 20 items on free lists, at most 2000 a size, which fill
over the first thousands of draws and then stay full (:func:`benchutil.tuple_free_lists`): a
bounded rise, not a leak. The report puts the lists' bytes at the start and at the end beside
the RSS rise, and names the minute after which RSS no longer rose.

Report (printed, and the JSON): the RSS series; its growth over each tenth of the run
from minute 1 (least squares, kB per simulated hour; minute 0 builds the page and the arm);
the last minute RSS rose; the tuple free lists at the start and at the end, by size. Not a
test.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import (  # noqa: E402
    OUT,
    free_list_change,
    machine_line,
    rss_kb,
    tuple_free_lists,
)

GOAL_EVERY_S = 1.5  # the 30-minute soak's pace: 1201 goals, 400 of them Cartesian targets
OBS_DT_S = 0.02  # the plots' resolution: the viewer drops ~/error samples closer than it
NODES = ('servo_node', 'arm_sim', 'dynamics_node')


def per_hour(series: list[tuple[float, int]]) -> float | None:
    """Least-squares growth [kB per simulated hour] of (minute, rss [kB])."""
    if len(series) < 3:
        return None
    m, r = np.array(series, dtype=float).T
    return float(np.polyfit(m, r, 1)[0] * 60.0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def drive(scene, minutes: float, draw_hz: float, rng, on_minute) -> int:
    """Feed ``scene`` as the viewer node does, on a simulated clock (module docstring);
    ``on_minute(minute)`` after each simulated minute's last draw. Goals are drawn within
    80 % of the URDF's joint limits. Returns the draws."""
    from puma560_control.tools.viewer.model import joint_limits

    lo, hi = joint_limits(scene.urdf).T * 0.8
    dt = 1.0 / draw_hz
    q = np.zeros(6)
    goal = q.copy()
    next_goal = next_obs = next_health = 0.0
    goals = 0
    n = int(round(minutes * 60.0 * draw_hz))
    per_minute = int(round(60.0 * draw_hz))
    for k in range(1, n + 1):
        t = k * dt
        if t >= next_goal:
            if goals:
                verdict = 'rejected: out of reach' if rng.random() < 0.1 else 'reached'
                scene.message(f'servo_node: goal {goals} {verdict}',
                              'error' if verdict != 'reached' else 'ok')  # fmt: skip
            goals += 1
            goal = rng.uniform(lo, hi)
            if goals % 3 == 0:
                scene.set_target(rng.uniform(-0.3, 0.3, 3) + (0.4, 0.0, 0.3),
                                 (0.0, 0.0, 0.0, 1.0))  # fmt: skip
            next_goal += GOAL_EVERY_S
        q_ref = q + (goal - q) * min(1.0, 2.0 * dt)
        q = q + (q_ref - q) * 0.98
        scene.set_state(q, t)
        scene.set_reference(q_ref)
        while next_obs <= t:
            scene.add_observation(next_obs, (q_ref - q) + rng.normal(size=6) * 1e-6,
                                  rng.normal(size=6) * 5.0)  # fmt: skip
            next_obs += OBS_DT_S
        if t >= next_health:
            for name in NODES:
                scene.set_health(name, 0, 'ok', {'rate [Hz]': f'{990 + rng.normal():.1f}',
                                                 'missed': str(int(rng.integers(0, 9)))}, t)
            next_health += 1.0
        scene.draw(now=t)
        if k % per_minute == 0:
            on_minute(k // per_minute)
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--minutes', type=float, default=40.0, help='simulated minutes')
    ap.add_argument('--draw-hz', type=float, default=30.0)
    ap.add_argument('--seed', type=int, default=18)
    ap.add_argument('--out', type=Path, default=OUT / 'viewer_memory.json')
    args = ap.parse_args(argv)
    if args.minutes < 31:
        ap.error('--minutes must be >= 31 (three samples in each tenth from minute 1, for its '
                 'growth)')
    if not 0 < args.draw_hz <= 60:
        ap.error(f'--draw-hz must be in (0, 60], got {args.draw_hz:g}')

    import viser

    from puma560_control.tools.viewer.scene import ViewerScene
    from puma560_dynamics.urdf import urdf_xml

    rng = np.random.default_rng(args.seed)
    server = viser.ViserServer(host='127.0.0.1', port=_free_port(), verbose=False)
    try:
        scene = ViewerScene(server, 'live')
        err = scene.set_description(urdf_xml())
        if err:
            raise RuntimeError(f'the viewer refused the URDF: {err}')
        series = [(0, rss_kb(os.getpid()))]
        free_start = tuple_free_lists()
        t0 = time.perf_counter()
        draws = drive(scene, args.minutes, args.draw_hz, rng,
                      lambda m: series.append((m, rss_kb(os.getpid()))))  # fmt: skip
        wall = time.perf_counter() - t0
        free_end = tuple_free_lists()
    finally:
        with contextlib.suppress(Exception):
            server.stop()

    minutes = series[-1][0]
    tenth = (minutes - 1) / 10  # from minute 1, as bench_soak: minute 0 builds the page
    parts = [per_hour([(m, r) for m, r in series
                       if 1 + i * tenth <= m <= 1 + (i + 1) * tenth]) for i in range(10)]
    rose = [m for (m, r), (_, r0) in zip(series[1:], series[:-1], strict=True) if r > r0]
    last_rise = rose[-1] if rose else 0
    by_size, free_kb, free_line = free_list_change(free_start, free_end)
    report = {'machine': machine_line(), 'minutes': minutes, 'draw_hz': args.draw_hz,
              'draws': draws, 'wall_s': wall, 'rss_kb': series,
              'growth_kb_per_h_by_tenth': parts, 'last_minute_rss_rose': last_rise,
              'rss_rise_from_minute_1_kb': series[-1][1] - series[1][1],
              'tuple_free_lists': by_size, 'tuple_free_list_kb': free_kb}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(report['machine'])
    print(f'{minutes} simulated minutes, {draws} draws at {args.draw_hz:g} Hz, in '
          f'{wall:.1f} s')
    print('viewer scene RSS by minute [kB]: '
          + ', '.join(f'{m}:{r}' for m, r in series[::max(1, len(series) // 20)]))
    print(f'RSS {series[1][1]} kB at minute 1, {series[-1][1]} at the end '
          f'(+{report["rss_rise_from_minute_1_kb"]} kB); last rose in minute {last_rise}')
    print('growth by tenth [kB per simulated hour]: '
          + ', '.join('n/a' if g is None else f'{g:.0f}' for g in parts))
    print(free_line)
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
