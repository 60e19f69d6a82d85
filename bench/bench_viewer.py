"""
Does the live view disturb the servo loop? The container layout (arm_sim + servo_node, and
dynamics_node separate; as ``make demo`` and ``make view`` run it, our own equations as the
plant, the shipped config/puma560.yaml) in real time with the motion of
:data:`loopmon.MOTION` (the arm moving), alternately without and with the viewer plus a
headless Chromium showing its page (ABAB...). The two runs differ only by those two: the
same processes, pinned as the demo pins them (:func:`cpu_plan`: the loop's process alone on
the last CPU, dynamics_node, the monitor, the viewer and the browser on the others), the
browser not started at all in the baseline.

Measured as bench_recorder measures: the servo's own rate and missed periods (its
/diagnostics, read by a monitor that subscribes nothing else), the loop's CPU and the
viewer's CPU (its process, utime + stime from /proc over the window). The browser (Debian's
chromium, software WebGL) runs as chromedriver's children: its CPU is in the machine's busy
share, not in the viewer's. The machine's floor beside it, in the same run: an empty 1 kHz
rclpy timer alone on the loop's CPU (loopmon.floor 'timer'); and, in each round, a third run
with a plain busy loop (one process spinning, ``--no-control`` leaves it out) where the
viewer and the browser run: what any load on those CPUs costs the loop on this machine,
beside what the viewer and the browser cost it.

    .venv/bin/python bench/bench_viewer.py [--rounds 3] [--duration 8] [--no-pin] [--no-browser]
        [--no-control] [--play MCAP] [--pages-only]

The page's time to the arm (the issue's "page shows the arm after it opens"), by the page's
own clock from the navigation's start, two marks per opening: the status line saying the arm
is built (``arm``, the bench's mark from the start), and the arm drawn (``drawn``): the end of
the first animation frame whose WebGL draw calls include every mesh of the arm, recognised by
their index counts (one indexed draw per URDF visual, faces x 3, from the bench's own parse of
config/puma560.urdf: :func:`arm_index_counts`, nine cylinders of 384 and four boxes of 36).
The status line comes first: the meshes are built, and their shaders compiled, in later
frames. The empty viser page has no arm: its first frame that draws anything instead, said so.
Before the rounds, with no loop running, the viewer's page (replaying a recording:
``--play``, else a 2 s one) alternated with its floor, an empty viser page with only that
status line; and live, in each run with the browser, opened once the viewer has drawn the
arm. Every browser runs on the CPUs the live one has (the rest, as the demo pins), so that
the three compare like for like. ``--pages-only`` (quick): only the openings with no loop
running, written to ``bench/out/viewer_pages.json``.

One run's numbers on a shared machine: nothing passes or fails on time. Prints the medians
of each side and their ratio, and a table of the pages' two marks; writes
``bench/out/viewer.json`` (``pages_s``: the status line, ``pages_drawn_s``: the arm drawn,
``pages_marks``: each opening's marks). ``bench_viewer.py browser URL`` is the browser process
it starts (it prints READY once the page shows the arm and a frame has drawn it, with both
marks, and stays until SIGINT/SIGTERM).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import socket
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchutil import BIN, CONFIG, OUT, fmt_markdown, fmt_table, isolate_ros, machine_line  # noqa: E402, I001

LAYOUT = 'container (arm_sim + servo_node), dynamics_node separate'
CHROMIUM, CHROMEDRIVER = '/usr/bin/chromium', '/usr/bin/chromedriver'
PAGE_TIMEOUT_S = 300.0
DRAWN_TIMEOUT_S = 60.0  # after the status line, for the frame that draws the arm
BUSY_LOOP = [sys.executable, '-c', 'while True: pass']  # the control: a load, nothing else
SIDES = ('off', 'on', 'busy loop')
VIEWER_HAS_ARM = 'arm from robot_description'  # the viewer's log line once it drew the arm


# Installed before the page's own scripts (CDP Page.addScriptToEvaluateOnNewDocument): the
# page's clock (performance.now(), ms from the navigation's start) when the viewer's status line
# first says the arm is built ("arm from ...") and when the 3D canvas first exists. The page's own
# timestamps, not a poll from outside (a 0.5 s poll added up to half a second to each reading).
_PAGE_MARKS = """
window.__puma560 = {};
const mark = (k) => { if (!(k in window.__puma560)) window.__puma560[k] = performance.now(); };
const watch = new MutationObserver(() => {
  const s = document.getElementById('puma560-status');
  if (s && (s.dataset.arm || s.textContent.includes('arm from'))) mark('arm');
  if (document.querySelector('canvas')) mark('canvas');
});
const begin = () => watch.observe(document.documentElement,
                                  {childList: true, subtree: true, characterData: true});
if (document.documentElement) begin(); else document.addEventListener('readystatechange', begin);
"""

# The status line comes before the arm is on screen (the meshes are built and their shaders
# compiled in later frames: 0.6-2.2 s later on the software renderer, docs/VISUALIZE.md). So a
# second mark, 'drawn': the end of the first animation frame whose WebGL draw calls draw every
# mesh of the arm. The page's drawElements/drawArrays(+Instanced) are wrapped and, per
# requestAnimationFrame callback, the index counts of its indexed draws are tallied; the frame
# draws the arm once they hold ARM_INDICES as a multiset (one indexed draw per URDF visual, its
# faces x 3: :func:`arm_index_counts`, the same meshes ArmModel sends). 'first_frame': the
# first frame that draws anything (the empty viser page's only frame mark: it has no arm).
# The ghost (the reference, translucent) is the same meshes: a frame with both has each count
# twice (drawn_arm_counts); either alone would pass, and both come in the same first batch.
# window.__puma560_gl: the drawn frame's draw calls and indices, the frames counted to it, and
# (log) the first 40 frames' [ms, draw calls, indices, how many of the arm's meshes they drew].
# Once drawn, the wrappers only pass the calls on.
_GL_MARKS = """
(() => {
  const need = new Map();
  for (const n of ARM_INDICES) need.set(n, (need.get(n) || 0) + 1);
  const G = window.__puma560_gl = {frames: 0, drawn_calls: null, drawn_indices: null, log: []};
  let cur = null, done = false;
  const hook = (proto) => { if (!proto) return;
    for (const f of ['drawElements', 'drawArrays', 'drawElementsInstanced',
                     'drawArraysInstanced']) {
      const g = proto[f]; if (!g) continue;
      const indexed = f.startsWith('drawElements'), inst = f.endsWith('Instanced');
      proto[f] = function (...a) {
        if (!done) {
          if (!cur) cur = {calls: 0, indices: 0, counts: new Map()};
          const times = inst ? a[a.length - 1] : 1, n = indexed ? a[1] : a[2];
          cur.calls += 1; cur.indices += n * times;
          if (indexed) cur.counts.set(n, (cur.counts.get(n) || 0) + times);
        }
        return g.apply(this, a);
      };
    }
  };
  hook(window.WebGL2RenderingContext && WebGL2RenderingContext.prototype);
  hook(window.WebGLRenderingContext && WebGLRenderingContext.prototype);
  const raf = window.requestAnimationFrame;
  window.requestAnimationFrame = function (cb) {
    return raf.call(window, (t) => {
      cur = null;
      try { return cb(t); } finally {
        if (cur && !done) {
          G.frames += 1; mark('first_frame');
          let found = 0;
          for (const [n, k] of need) found += Math.min(cur.counts.get(n) || 0, k);
          const all = need.size > 0 && found === ARM_INDICES.length;
          if (G.log.length < 40) G.log.push([performance.now(), cur.calls, cur.indices, found]);
          if (all) {
            mark('drawn'); G.drawn_calls = cur.calls; G.drawn_indices = cur.indices; done = true;
            G.drawn_arm_counts = {};  // how often each of the arm's counts was drawn (the ghost)
            for (const n of need.keys()) G.drawn_arm_counts[n] = cur.counts.get(n);
          }
        }
      }
    });
  };
})();
"""


def arm_index_counts(urdf_xml: str | None = None) -> list[int]:
    """The index count of each mesh the viewer draws for the arm (ArmModel: one mesh per URDF
    visual attached to the base, indexed triangles, faces x 3), sorted; from the shipped
    config/puma560.urdf unless given (the live robot_description is that file)."""
    from puma560_control.tools.viewer.model import parse_description

    if urdf_xml is None:
        urdf_xml = (Path(__file__).resolve().parents[1] / 'config' / 'puma560.urdf').read_text()
    urdf = parse_description(urdf_xml)
    graph, reached, todo = urdf.scene.graph, {urdf.base_link}, list(urdf.robot.joints)
    while (j := next((j for j in todo if j.parent in reached), None)) is not None:
        todo.remove(j)
        reached.add(j.child)
    return sorted(3 * len(m.faces) for g, m in urdf.scene.geometry.items()
                  if graph.transforms.parents[g] in reached)  # fmt: skip


def _chromium(arm: list[int] | tuple = ()):
    """Headless Chromium with the page marks installed; ``arm``: the arm's meshes' index
    counts (:func:`arm_index_counts`) for the 'drawn' mark, none for a page without the arm."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ('--headless=new', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
              '--no-sandbox', '--disable-dev-shm-usage', '--window-size=1000,640'):
        opts.add_argument(a)
    d = webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))
    d.set_page_load_timeout(PAGE_TIMEOUT_S)
    d.execute_cdp_cmd('Page.addScriptToEvaluateOnNewDocument', {
        'source': _PAGE_MARKS + _GL_MARKS.replace('ARM_INDICES', json.dumps(list(arm)))})
    return d


def page_seconds(d, url: str, stop=(), drawn: bool = True) -> dict:
    """Open ``url`` in the browser ``d`` and wait until the status line says the arm is built
    and (``drawn``) a frame has drawn the arm, else the first frame that draws anything:
    {'arm': s, 'canvas': s, 'first_frame': s, 'drawn': s} by the page's clock from the
    navigation's start, and 'gl' (the drawn frame's draw calls and indices). A page that shows
    the status line but draws no such frame within DRAWN_TIMEOUT_S more: 'drawn' is NaN."""
    frame = 'drawn' if drawn else 'first_frame'
    t0 = time.monotonic()
    d.get(url)
    marks, t_arm = {}, None
    while not stop and time.monotonic() - t0 < PAGE_TIMEOUT_S:
        marks = d.execute_script('return window.__puma560') or {}
        if 'arm' in marks:
            t_arm = t_arm or time.monotonic()
            if frame in marks or time.monotonic() - t_arm > DRAWN_TIMEOUT_S:
                out = {k: v / 1e3 for k, v in marks.items()}
                out.setdefault('drawn', float('nan'))
                out['gl'] = d.execute_script('return window.__puma560_gl') or {}
                if frame not in marks:
                    print(f'{url}: no frame drew {"the arm" if drawn else "anything"} within '
                          f'{DRAWN_TIMEOUT_S:g} s of the status line', flush=True)
                return out
        time.sleep(0.05)
    if stop:  # asked to end before the page showed the arm
        return {}
    raise RuntimeError(f'{url}: the arm was not shown within {PAGE_TIMEOUT_S:g} s')


def browser_main(url: str, after: tuple[str, str] | None = None) -> int:
    """Open ``url`` in headless Chromium, print READY (with the page's time to the arm) when
    the arm is shown, stay. ``after`` (log file, text): open it only once the file holds the
    text (the viewer's "arm from" line: a page opened on a running viewer, not one waiting
    for the viewer's own start-up)."""
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    from urllib.parse import urlparse

    where = urlparse(url)
    while not stop:  # the page's server may still be starting (a soak starts both at once)
        with socket.socket() as s:
            if s.connect_ex((where.hostname, where.port or 80)) == 0:
                break
        time.sleep(0.2)
    while after is not None and not stop:
        log = Path(after[0])
        if log.exists() and after[1] in log.read_text(errors='replace'):
            break
        time.sleep(0.1)
    d = _chromium(arm_index_counts())
    try:
        marks = page_seconds(d, url, stop)
        if not marks:
            print(f'ended before the page showed the arm ({url})', flush=True)
            return 0
        print(f'READY page {marks["arm"]:.3f} s canvas {marks.get("canvas", float("nan")):.3f} s '
              f'drawn {marks["drawn"]:.3f} s', flush=True)  # fmt: skip
        while not stop:
            time.sleep(0.2)
    finally:
        d.quit()
    return 0


_EMPTY_VISER = """
import sys, time, viser
s = viser.ViserServer(host='127.0.0.1', port=int(sys.argv[1]), verbose=False)
s.gui.add_html('<div id="puma560-status">arm from nothing</div>')
print('serving', flush=True)
while True:
    time.sleep(1)
"""


def page_floor(rounds: int, prefix=(), play: Path | None = None) -> dict[str, list[dict]]:
    """The page's time to the arm with no loop running, against its floor: an empty viser page
    (one status line, no scene) and the viewer replaying a recording (``play``, else a 2 s one
    written here; the same page as live, without a ROS graph), alternated ``rounds`` times,
    one fresh browser each; each opening's marks by the page's clock (:func:`page_seconds`:
    the status line 'arm', the frame that draws the arm 'drawn'; the empty page has no arm,
    its 'first_frame' instead). The browser runs on the CPUs of ``prefix`` (a
    ``taskset -c CPUS`` prefix), as the live page's browser does: a browser on both CPUs of
    this machine loads the empty viser page in 2.0 s, on one in 3.2-3.4 s."""
    import subprocess
    import tempfile

    rec = play
    if rec is None:
        rec = Path(tempfile.mkdtemp(prefix='viewer_floor_')) / 'rec.mcap'
        _replay_recording(rec)
    arm = arm_index_counts()
    out = {'empty viser page': [], 'viewer page (replay)': []}
    for _ in range(rounds):
        for name in out:
            port = _free_port()
            cmd = ([sys.executable, '-c', _EMPTY_VISER, str(port)] if name.startswith('empty')
                   else [sys.executable, '-m', 'puma560_control.viewer', '--play', str(rec),
                         '--port', str(port)])  # fmt: skip
            p = subprocess.Popen([*prefix, *cmd], stdout=subprocess.DEVNULL,
                                 stderr=subprocess.DEVNULL, start_new_session=True)
            try:
                _wait_port(port, p)
                empty = name.startswith('empty')
                with _on_cpus_of(prefix):  # chromedriver and chromium inherit our CPUs
                    d = _chromium(() if empty else arm)
                try:
                    out[name].append(page_seconds(d, f'http://127.0.0.1:{port}',
                                                  drawn=not empty))
                finally:
                    d.quit()
            finally:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    return out


@contextlib.contextmanager
def _on_cpus_of(prefix):
    """This process on the CPUs of a ``taskset -c CPUS`` prefix for the block (unchanged for
    an empty prefix), then back where it was."""
    before = os.sched_getaffinity(0)
    if prefix:
        os.sched_setaffinity(0, [int(c) for c in prefix[-1].split(',')])
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def _wait_port(port: int, proc, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f'the page server ended ({proc.returncode}) before serving')
        with socket.socket() as s:
            if s.connect_ex(('127.0.0.1', port)) == 0:
                return
        time.sleep(0.1)
    raise RuntimeError(f'nothing serves on port {port} after {timeout:g} s')


def _replay_recording(path: Path) -> None:
    """A 2 s recording the viewer can replay: robot_description and joint states (mcap)."""
    from mcap_ros2.writer import Writer

    from puma560_control.wire.contract import JOINT_NAMES
    from puma560_control.wire.ros2msg import message_definition

    urdf = (Path(__file__).resolve().parents[1] / 'config' / 'puma560.urdf').read_text()
    names = list(JOINT_NAMES)
    with open(path, 'wb') as f:
        w = Writer(f)
        desc = w.register_msgdef('std_msgs/msg/String', message_definition('std_msgs/msg/String'))
        js = w.register_msgdef('sensor_msgs/msg/JointState',
                               message_definition('sensor_msgs/msg/JointState'))
        t0 = 1_700_000_000_000_000_000
        w.write_message('/robot_description', desc, {'data': urdf}, log_time=t0,
                        publish_time=t0)  # fmt: skip
        for k in range(100):
            ns = t0 + k * 20_000_000
            w.write_message('/joint_states/decimated', js, {
                'header': {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9},
                           'frame_id': ''},
                'name': names, 'position': [0.01 * k] * 6, 'velocity': [0.0] * 6,
                'effort': [0.0] * 6}, log_time=ns, publish_time=ns)  # fmt: skip
        w.finish()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def cpu_plan(pin: bool) -> dict[str, tuple]:
    """The command prefixes that pin each process as the demo does
    (:func:`puma560_control.tools.demo.processes.cpu_plan`): 'loop' for the container,
    'rest' for everything else; empty without ``pin`` or with fewer than two CPUs."""
    from puma560_control.tools.demo.processes import cpu_plan as demo_plan

    plan = demo_plan(pin)
    if plan['loop'] is None:
        return {'loop': (), 'rest': ()}
    return {k: ('taskset', '-c', ','.join(str(c) for c in v)) for k, v in plan.items()}


LIVE_PAGE = 'viewer page (live, loop running, opened on a running viewer)'
DRAWN_NOTE = ("'drawn': the end of the first animation frame whose WebGL draws include every "
              "mesh of the arm (indexed draws with the index counts of arm_index_counts, as a "
              "multiset); the empty viser page has no arm: its first frame that draws anything")


def _drawn(name: str, m: dict) -> float:
    """The opening's drawn mark: the arm's frame, or for the empty page its first frame."""
    return m.get('first_frame' if name.startswith('empty') else 'drawn', float('nan'))


def _page_table(pages: dict[str, list[dict]]):
    """Headers and rows: per page, the status-line mark and the drawn mark (runs, medians)."""
    headers = ['page (s from the navigation start)', 'status line (runs)', 'median',
               'arm drawn (runs)', 'median', 'drawn - status, median']  # fmt: skip
    med = lambda xs: statistics.median(xs) if xs else float('nan')  # noqa: E731
    rows = []
    for name, ms in pages.items():
        if not ms:
            continue
        arm = [m['arm'] for m in ms]
        drawn = [_drawn(name, m) for m in ms]
        ok = [x for x in drawn if x == x]
        rows.append([name + (' [drawn: its first frame, no arm]' if name.startswith('empty')
                             else ''),
                     ', '.join(f'{x:.2f}' for x in arm), f'{med(arm):.2f}',
                     ', '.join(f'{x:.2f}' for x in drawn), f'{med(ok):.2f}',
                     f'{med([b - a for a, b in zip(arm, drawn, strict=True) if b == b]):+.2f}'])
    return headers, rows


def _median(runs, key):
    xs = [m[key] for m in runs if m[key] == m[key]]
    return float(statistics.median(xs)) if xs else float('nan')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--duration', type=float, default=8.0, help='window per run [s]')
    ap.add_argument('--no-pin', action='store_true', help="don't pin (the demo pins)")
    ap.add_argument('--no-browser', action='store_true',
                    help='the viewer alone, no browser on its page (which of the two costs)')
    ap.add_argument('--no-control', action='store_true',
                    help='no third run with a busy loop in their place')
    ap.add_argument('--pages-only', action='store_true',
                    help='quick: only the page openings with no loop running (empty viser page '
                         'and the viewer replaying), writes bench/out/viewer_pages.json')
    ap.add_argument('--play', type=Path, default=None,
                    help='the recording the viewer replays for the page openings (an mcap; '
                         'default: a 2 s one written by the bench)')
    args = ap.parse_args(argv)
    if not (os.access(CHROMIUM, os.X_OK) and os.access(CHROMEDRIVER, os.X_OK)):
        print(f'bench_viewer: needs {CHROMIUM} and {CHROMEDRIVER} (apt-get install chromium '
              'chromium-driver)')
        return 0
    if args.pages_only:
        return _pages_only(args)
    domain = isolate_ros(localhost=True)
    import loopmon

    env = dict(os.environ)
    logs = OUT / 'viewer_logs'
    pins = cpu_plan(not args.no_pin)
    prefix_for = lambda name: pins['loop'] if name == 'container' else pins['rest']  # noqa: E731
    print(machine_line())
    print(f'ROS_DOMAIN_ID={domain}; {args.rounds} rounds, {args.duration:g} s windows; '
          + (f'loop process on CPU {pins["loop"][-1]}, the rest on {pins["rest"][-1]}'
             if pins['loop'] else 'not pinned'))  # fmt: skip
    runs = []
    t0 = time.perf_counter()
    floor = loopmon.floor('timer', env, 1000.0, prefix=pins['loop'])
    print(f'  floor: an empty 1 kHz timer alone on the loop CPU: {floor["missed"]} missed, '
          f'period p99 {floor["dev_p99_pct"]:.0f} % off 1 ms, {floor["cpu_pct"]:.0f} % CPU, '
          f'machine busy {floor["machine_busy_pct"]:.0f} %', flush=True)  # fmt: skip
    pages = {}
    if not args.no_browser:  # the page's time, no loop running, against an empty viser page
        pages = page_floor(args.rounds, prefix=pins['rest'], play=args.play)
        print('  page shows the arm, no loop running (s, by the page clock, status line / '
              'drawn): ' + '; '.join(k + ' ' + ', '.join(f'{m["arm"]:.2f}/{_drawn(k, m):.2f}'
                                                         for m in v)
                                     for k, v in pages.items()), flush=True)  # fmt: skip
    live_pages = []
    sides = SIDES[:2] if args.no_control else SIDES
    for k in range(args.rounds):
        for side in sides:
            on = side == 'on'
            tag = f'viewer_{k}_{side.replace(" ", "_")}'
            port = _free_port()
            extra, ready = ([('busy loop', BUSY_LOOP)] if side == 'busy loop' else []), None
            if on:
                extra = [('viewer', [sys.executable, '-m', 'puma560_control.viewer', '--port',
                                     str(port)]),
                         ('browser', [sys.executable, __file__, 'browser',
                                      f'http://127.0.0.1:{port}', '--after',
                                      str(logs / f'{tag}_viewer.log'), VIEWER_HAS_ARM])]
                # the page opened on a viewer that has the arm (its start-up is not the page's)
                if args.no_browser:
                    extra = extra[:1]
                log, word = ((logs / f'{tag}_viewer.log', 'live view at') if args.no_browser
                             else (logs / f'{tag}_browser.log', 'READY'))  # fmt: skip

                def ready(log=log, word=word):
                    deadline = time.monotonic() + PAGE_TIMEOUT_S
                    while time.monotonic() < deadline:
                        if log.exists() and word in log.read_text(errors='replace'):
                            return
                        time.sleep(0.5)
                    raise RuntimeError(f'no {word!r} in {log}')

            m = loopmon.run_layout(LAYOUT, 1000.0, args.duration, env=env, config=CONFIG,
                                   bin_dir=BIN, logs=logs, tag=tag, extra_processes=extra,
                                   extra_ready=ready, startup_timeout=180.0,
                                   prefix_for=prefix_for)  # fmt: skip
            m['viewer'] = on
            m['side'] = side
            runs.append(m)
            if on and not args.no_browser:
                found = re.search(r'READY page ([0-9.]+) s.*? drawn ([0-9.na]+) s',
                                  log.read_text(errors='replace'))  # fmt: skip
                if found:
                    live_pages.append({'arm': float(found.group(1)),
                                       'drawn': float(found.group(2))})
            cpu = m['cpu_pct'].get('viewer') or 0.0
            print(f'  [{side:9s}] servo {m["servo_rate_hz"]:.1f} Hz, '
                  f'missed {m["servo_missed"]:.0f}, loop CPU {m["cpu_loop_pct"]:.0f} %'
                  + (f', viewer CPU {cpu:.1f} %' if on else '')
                  + f', machine busy {m["machine_busy_pct"]:.0f} %', flush=True)  # fmt: skip
    what = 'the viewer alone' if args.no_browser else 'the viewer and a browser'
    headers = ['viewer alone' if args.no_browser else 'viewer + browser', 'servo Hz (runs)',
               'missed (runs)', 'loop CPU %', 'viewer CPU %', 'machine busy %']  # fmt: skip
    rows = []
    for side in sides:
        on = side == 'on'
        rs = [m for m in runs if m['side'] == side]
        rows.append([side,
                     ', '.join(f'{m["servo_rate_hz"]:.1f}' for m in rs),
                     ', '.join(f'{m["servo_missed"]:.0f}' for m in rs),
                     '/'.join(f'{m["cpu_loop_pct"]:.0f}' for m in rs),
                     '/'.join(f'{m["cpu_pct"].get("viewer") or 0:.1f}' for m in rs)
                     if on else '-',
                     '/'.join(f'{m["machine_busy_pct"]:.0f}' for m in rs)])  # fmt: skip
    on = [m for m in runs if m['side'] == 'on']
    med = {side: {k: _median([m for m in runs if m['side'] == side], k)
                  for k in ('servo_rate_hz', 'servo_missed', 'cpu_loop_pct', 'machine_busy_pct')}
           for side in sides}  # fmt: skip
    viewer_cpu = float(statistics.median([m['cpu_pct'].get('viewer') or 0.0 for m in on]))
    ratio = med['on']['servo_rate_hz'] / med['off']['servo_rate_hz']
    busy_ratio = (med['busy loop']['servo_rate_hz'] / med['off']['servo_rate_hz']
                  if 'busy loop' in med else float('nan'))  # fmt: skip
    print()
    print(fmt_table(headers, rows, f'The servo loop without and with {what} (1 kHz, arm '
                    'moving; runs alternated)'))
    print(f'\nmedians: servo {med["off"]["servo_rate_hz"]:.1f} Hz without, '
          f'{med["on"]["servo_rate_hz"]:.1f} Hz with {what}: ratio '
          f'{ratio:.4f} ({100 * (ratio - 1):+.2f} %; goal within 0.5 %); viewer CPU '
          f'{viewer_cpu:.1f} % of a core (goal <= 10 %)')  # fmt: skip
    if 'busy loop' in med:
        print(f'the control: a busy loop in their place, {med["busy loop"]["servo_rate_hz"]:.1f} '
              f'Hz: ratio {busy_ratio:.4f} ({100 * (busy_ratio - 1):+.2f} %), what any load '
              'there costs the loop on this machine')  # fmt: skip
    page_md = None
    if pages:
        pages[LIVE_PAGE] = live_pages
        page_md = _print_pages(pages)
    print(f'\n{time.perf_counter() - t0:.0f} s. {machine_line()} (at the end)')
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / 'viewer.json').write_text(json.dumps({
        'runs': runs, 'floor': floor, **_pages_json(pages, page_md), 'medians': med,
        'ratio': ratio,
        'busy_loop_ratio': busy_ratio,
        'viewer_cpu_pct': viewer_cpu, 'pinned': bool(pins['loop']),
        'browser': not args.no_browser, 'markdown': fmt_markdown(headers, rows)},
        indent=1, default=float))  # fmt: skip
    print(f'Wrote {OUT / "viewer.json"}')
    return 0


def _print_pages(pages: dict[str, list[dict]]) -> str:
    """Print the page marks (the status line's medians as before, then the table with the
    drawn mark beside it); the table as markdown."""
    print('page shows the arm after it opens (s from the navigation start, medians; goal '
          '<= 2 s): ' + '; '.join(f'{k} {statistics.median([m["arm"] for m in v]):.2f} (runs '
                                   + ', '.join(f'{m["arm"]:.2f}' for m in v) + ')'
                                   for k, v in pages.items() if v))  # fmt: skip
    headers, rows = _page_table(pages)
    print()
    print(fmt_table(headers, rows, 'The page: its status line says the arm is built, and the '
                    'arm drawn (a frame draws all its meshes)'))  # fmt: skip
    return fmt_markdown(headers, rows)


def _pages_json(pages: dict[str, list[dict]], markdown: str | None) -> dict:
    """The pages' keys of the JSON: 'pages_s' the status-line mark (as before), beside it
    'pages_drawn_s' (the drawn mark; the empty page's first frame) and each opening's marks."""
    return {'pages_s': {k: [m['arm'] for m in v] for k, v in pages.items()},
            'pages_drawn_s': {k: [_drawn(k, m) for m in v] for k, v in pages.items()},
            'pages_drawn_note': DRAWN_NOTE, 'arm_index_counts': arm_index_counts(),
            'pages_marks': pages, 'pages_markdown': markdown}  # fmt: skip


def _pages_only(args) -> int:
    """--pages-only: the page openings alone (no loop, no ROS graph), on the CPUs the live
    page's browser gets."""
    pins = cpu_plan(not args.no_pin)
    print(machine_line())
    print(f'{args.rounds} rounds of page openings, the browser '
          + (f'on CPU {pins["rest"][-1]}' if pins['rest'] else 'not pinned')
          + (f', replaying {args.play}' if args.play else ''), flush=True)  # fmt: skip
    t0 = time.perf_counter()
    pages = page_floor(args.rounds, prefix=pins['rest'], play=args.play)
    md = _print_pages(pages)
    print(f'\n{time.perf_counter() - t0:.0f} s. {machine_line()} (at the end)')
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / 'viewer_pages.json').write_text(json.dumps(
        {**_pages_json(pages, md), 'pinned': bool(pins['rest']), 'play': str(args.play or '')},
        indent=1, default=float))  # fmt: skip
    print(f'Wrote {OUT / "viewer_pages.json"}')
    return 0


if __name__ == '__main__':
    if len(sys.argv) == 3 and sys.argv[1] == 'browser':
        sys.exit(browser_main(sys.argv[2]))
    if len(sys.argv) == 6 and sys.argv[1] == 'browser' and sys.argv[3] == '--after':
        sys.exit(browser_main(sys.argv[2], (sys.argv[4], sys.argv[5])))
    sys.exit(main())
