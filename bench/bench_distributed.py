"""
Distributed servo loop (issue 6, part 4; the paper's section 3: the decomposition suits
multiprocessing): dynamics_node on one "host", arm_sim and servo_node on another, DDS between
them over a real network link: two Linux network namespaces joined by a veth pair, created
(and always removed) by this script. Needs root.

    sudo .venv/bin/python bench/bench_distributed.py [--rate 1000] [--duration 10]
        [--discovery auto|multicast|peers] [--quick]

Layout: namespace A (10.56.0.1/24) runs arm_sim and servo_node (as two processes, or in the
container with direct links) and the monitor (:mod:`loopmon`); namespace B (10.56.0.2/24)
runs dynamics_node. Every
process is ``ip netns exec <ns> <venv console script or venv python>`` with this process's
environment (the venv), a fresh ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, and
Fast DDS restricted to UDPv4: both namespaces share /dev/shm and the host name, so with its
default transports Fast DDS would carry the samples through shared memory and never touch
the veth.

Discovery. First a probe (a publisher in B, a subscriber in A) for each way of discovering:

- ``multicast, no route``: Fast DDS's default SIMPLE discovery, multicast 239.255.0.1, with
  only the /24 route on the veth;
- ``multicast + route``: the same after ``ip route add 224.0.0.0/4 dev <veth>`` in both
  namespaces;
- ``static peers``: ``bench/fastdds_veth_peers.xml`` (FASTRTPS_DEFAULT_PROFILES_FILE and
  FASTDDS_DEFAULT_PROFILES_FILE): UDPv4 only, unicast initial peers 10.56.0.1 and 10.56.0.2.

``--discovery auto`` (default) measures with the first that worked, in that order (the least
configuration first); ``multicast``, ``multicast-route`` or ``peers`` force one.

Measured, at ``--rate`` (1 kHz; dynamics at a quarter), for the three-process layout and the
container: the loop numbers of bench_servo_loop.py, plus the age of the dynamics terms the
servo used (its /diagnostics: the state's stamp minus the stamp of the state the terms were
computed from, which itself crossed the veth to B first) and, as a reference, the same
layout all in namespace A with the same transport (so the difference is the veth hop and
the split). A UDP round trip over the veth (64-byte datagrams, Python echo) gives the link's
own latency.

Writes ``bench/out/distributed.json``; logs in ``bench/out/distributed_logs/``. Without root
(or without ``ip``) it says why and exits 0.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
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

HERE = Path(__file__).resolve()
PROFILE = HERE.parent / 'fastdds_veth_peers.xml'
ADDR = {'a': '10.56.0.1', 'b': '10.56.0.2'}
PREFIX = 'p560'  # namespaces p560a_<pid>, p560b_<pid>; veth p560va<pid%1e5>, p560vb...


# -- network namespaces ---------------------------------------------------------------------
def sh(*cmd: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f'{" ".join(cmd)}: exit {r.returncode}: {r.stderr.strip()}')
    return r


class Netns:
    """Two namespaces joined by a veth pair (module docstring). ``close`` removes them (and
    so the veth); safe to call twice."""

    def __init__(self):
        pid = os.getpid()
        self.ns = {'a': f'{PREFIX}a_{pid}', 'b': f'{PREFIX}b_{pid}'}
        self.dev = {'a': f'{PREFIX}va{pid % 100000}', 'b': f'{PREFIX}vb{pid % 100000}'}
        self.created = []
        self.mcast_route = False

    def open(self) -> None:
        for k in ('a', 'b'):
            sh('ip', 'netns', 'add', self.ns[k])
            self.created.append(self.ns[k])
        sh('ip', 'link', 'add', self.dev['a'], 'type', 'veth', 'peer', 'name', self.dev['b'])
        for k in ('a', 'b'):
            ns, dev = self.ns[k], self.dev[k]
            sh('ip', 'link', 'set', dev, 'netns', ns)
            sh('ip', '-n', ns, 'addr', 'add', f'{ADDR[k]}/24', 'dev', dev)
            sh('ip', '-n', ns, 'link', 'set', dev, 'up')
            sh('ip', '-n', ns, 'link', 'set', 'lo', 'up')

    def add_multicast_route(self) -> None:
        for k in ('a', 'b'):
            sh('ip', '-n', self.ns[k], 'route', 'add', '224.0.0.0/4', 'dev', self.dev[k])
        self.mcast_route = True

    def del_multicast_route(self) -> None:
        for k in ('a', 'b'):
            sh('ip', '-n', self.ns[k], 'route', 'del', '224.0.0.0/4', 'dev', self.dev[k],
               check=False)  # fmt: skip
        self.mcast_route = False

    def prefix(self, k: str) -> tuple[str, ...]:
        return ('ip', 'netns', 'exec', self.ns[k])

    def counters(self, phase: str = '') -> dict:
        """(time, tx bytes, tx packets) of the veth end in A: the traffic A -> B."""
        out = {'t': time.monotonic()}
        for k in ('a', 'b'):
            stats = {}
            for name in ('tx_bytes', 'tx_packets'):
                r = sh(*self.prefix(k), 'cat', f'/sys/class/net/{self.dev[k]}/statistics/{name}',
                       check=False)  # fmt: skip
                stats[name] = int(r.stdout.strip() or 0)
            out[k] = stats
        return out

    def describe(self) -> dict:
        out = {}
        for k in ('a', 'b'):
            out[k] = {
                'ns': self.ns[k],
                'dev': self.dev[k],
                'addr': ADDR[k],
                'routes': sh('ip', '-n', self.ns[k], 'route', check=False).stdout.strip(),
            }
        return out  # fmt: skip

    def close(self) -> None:
        for ns in reversed(self.created):
            sh('ip', 'netns', 'del', ns, check=False)
        self.created = []


def remove_stale_namespaces() -> list[str]:
    """Namespaces this script left behind in a run that was killed (its pid is gone)."""
    removed = []
    r = sh('ip', 'netns', 'list', check=False)
    for line in r.stdout.splitlines():
        m = re.match(rf'^({PREFIX}[ab]_(\d+))\b', line.strip())
        if m and not Path(f'/proc/{m.group(2)}').exists():
            sh('ip', 'netns', 'del', m.group(1), check=False)
            removed.append(m.group(1))
    return removed


# -- probes ---------------------------------------------------------------------------------
PROBE_PUB = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
n = rclpy.create_node('probe_pub')
p = n.create_publisher(String, 'probe', 10)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    p.publish(String(data='x'))
    rclpy.spin_once(n, timeout_sec=0.1)
"""
PROBE_SUB = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
n = rclpy.create_node('probe_sub')
got = []
n.create_subscription(String, 'probe', got.append, 10)
t0 = time.monotonic()
while not got and time.monotonic() - t0 < float(sys.argv[1]):
    rclpy.spin_once(n, timeout_sec=0.1)
print(f'{time.monotonic() - t0:.2f}' if got else 'NONE', flush=True)
"""


def probe(net: Netns, env: dict, timeout: float = 15.0) -> float | None:
    """Seconds until a subscriber in A hears a publisher in B, or None."""
    pub = subprocess.Popen([*net.prefix('b'), sys.executable, '-c', PROBE_PUB,
                            str(timeout + 5)], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        r = subprocess.run(
            [*net.prefix('a'), sys.executable, '-c', PROBE_SUB, str(timeout)],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout + 30,
        )
    finally:
        pub.send_signal(signal.SIGINT)
        try:
            pub.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pub.kill()
            pub.wait()
    out = r.stdout.strip().splitlines()
    return float(out[-1]) if out and out[-1] != 'NONE' else None


UDP_ECHO = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind((sys.argv[1], 45600)); s.settimeout(30)
try:
    while True:
        d, a = s.recvfrom(2048)
        if d == b'quit': break
        s.sendto(d, a)
except socket.timeout:
    pass
"""
UDP_PING = """
import socket, sys, time, statistics
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.settimeout(1.0)
dst = (sys.argv[1], 45600); rtt = []
for k in range(int(sys.argv[2])):
    t = time.perf_counter_ns(); s.sendto(b'p' * 64, dst)
    try:
        s.recvfrom(2048); rtt.append((time.perf_counter_ns() - t) * 1e-3)
    except socket.timeout:
        pass
    time.sleep(0.002)
s.sendto(b'quit', dst)
rtt.sort()
print(len(rtt), rtt[len(rtt) // 2], rtt[int(len(rtt) * 0.99) - 1] if rtt else 0)
"""


def udp_rtt(net: Netns, n: int = 500) -> dict:
    srv = subprocess.Popen([*net.prefix('b'), sys.executable, '-c', UDP_ECHO, ADDR['b']])
    try:
        time.sleep(0.5)
        r = subprocess.run([*net.prefix('a'), sys.executable, '-c', UDP_PING, ADDR['b'], str(n)],
                           capture_output=True, text=True, timeout=60)  # fmt: skip
    finally:
        try:
            srv.wait(timeout=5)
        except subprocess.TimeoutExpired:
            srv.kill()
            srv.wait()
    got, p50, p99 = r.stdout.split()
    return {'sent': n, 'received': int(got), 'p50_us': float(p50), 'p99_us': float(p99)}


def veth_rates(hooks: dict) -> dict:
    """Traffic over the veth during the window: kB/s and packets/s each way."""
    h0, h1 = hooks['start'], hooks['end']
    dt = h1['t'] - h0['t']
    return {f'{k}_to_{o}': {'kB_s': (h1[k]['tx_bytes'] - h0[k]['tx_bytes']) / dt / 1e3,
                           'pkt_s': (h1[k]['tx_packets'] - h0[k]['tx_packets']) / dt}
            for k, o in (('a', 'b'), ('b', 'a'))}  # fmt: skip


def dds_env(base: dict, discovery: str) -> dict:
    env = {
        k: v
        for k, v in base.items()
        if k
        not in (
            'ROS_STATIC_PEERS',
            'FASTRTPS_DEFAULT_PROFILES_FILE',
            'FASTDDS_DEFAULT_PROFILES_FILE',
            'FASTDDS_BUILTIN_TRANSPORTS',
        )
    }
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    if discovery == 'peers':
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
        env['FASTDDS_DEFAULT_PROFILES_FILE'] = str(PROFILE)
    else:
        env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'  # no shared memory (module docstring)
    return env  # fmt: skip


# -- main -----------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--rate', type=float, default=1000.0, help='servo rate [Hz] (1000)')
    ap.add_argument('--duration', type=float, default=None, help='window per run [s] (10)')
    ap.add_argument('--discovery', choices=('auto', 'multicast', 'multicast-route', 'peers'),
                    default='auto')  # fmt: skip
    ap.add_argument(
        '--no-reference', action='store_true', help='skip the all-in-one-namespace reference run'
    )
    ap.add_argument('--quick', action='store_true', help='5 s windows')
    args = ap.parse_args(argv)
    duration = args.duration or (5.0 if args.quick else 10.0)

    info = machine_info()
    print(machine_line(info))
    why = None
    if os.geteuid() != 0:
        why = f'needs root to create network namespaces (running as uid {os.geteuid()})'
    elif shutil.which('ip') is None:
        why = "the 'ip' command (iproute2) is not installed"
    if why:
        print(f'bench_distributed: skipped: {why}')
        return 0

    domain = isolate_ros(localhost=False)
    base_env = dict(os.environ)
    stale = remove_stale_namespaces()
    if stale:
        print(f'removed namespaces left by killed runs: {stale}')
    stem = 'distributed_quick' if args.quick else 'distributed'
    logs = OUT / f'{stem}_logs'
    logs.mkdir(parents=True, exist_ok=True)
    report = {
        'machine': info,
        'ros_domain_id': domain,
        'rate_hz': args.rate,
        'duration_s': duration,
        'profile': str(PROFILE.relative_to(HERE.parents[1])),
    }
    net = Netns()

    def on_term(signum, frame):
        raise SystemExit(128 + signum)

    old_term = signal.signal(signal.SIGTERM, on_term)
    # Ctrl-C cleans up too, also when started in the background by a shell (which starts it
    # with SIGINT ignored).
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    t_start = time.perf_counter()
    try:
        try:
            net.open()
        except RuntimeError as exc:
            print(f'bench_distributed: skipped: could not create the namespaces: {exc}')
            return 0
        print(f'namespaces {net.ns["a"]} ({ADDR["a"]}) and {net.ns["b"]} ({ADDR["b"]}) via '
              f'veth {net.dev["a"]}/{net.dev["b"]}; ROS_DOMAIN_ID={domain}')  # fmt: skip
        report['udp_rtt'] = rtt = udp_rtt(net)
        print(f'UDP round trip over the veth (Python echo, 64 B): p50 {rtt["p50_us"]:.0f} us, '
              f'p99 {rtt["p99_us"]:.0f} us ({rtt["received"]}/{rtt["sent"]})')  # fmt: skip

        names = {'multicast': 'multicast, no route',
                 'multicast-route': 'multicast + route 224.0.0.0/4',
                 'peers': 'static peers (XML), no multicast route'}  # fmt: skip
        probes = {}
        probes[names['multicast']] = probe(net, dds_env(base_env, 'multicast'))
        net.add_multicast_route()
        probes[names['multicast-route']] = probe(net, dds_env(base_env, 'multicast'))
        net.del_multicast_route()
        probes[names['peers']] = probe(net, dds_env(base_env, 'peers'))
        report['discovery_probes_s'] = probes
        for k, v in probes.items():
            print(
                f'  discovery probe, {k}: '
                + ('no contact in 15 s' if v is None else f'first message after {v:.2f} s')
            )
        if args.discovery == 'auto':
            discovery = next((k for k, n in names.items() if probes[n] is not None), None)
            if discovery is None:
                raise RuntimeError('no discovery configuration worked across the veth')
        else:
            discovery = args.discovery
        if discovery == 'multicast-route':
            net.add_multicast_route()
        env = dds_env(base_env, 'peers' if discovery == 'peers' else 'multicast')
        report['discovery'] = names[discovery]
        report['network'] = net.describe()
        print(f'measuring with discovery: {names[discovery]}')

        def prefix_split(name):
            return net.prefix('b' if name == 'dynamics_node' else 'a')

        def prefix_one(name):
            return net.prefix('a')

        lock = loopmon.lockstep_rms(args.rate, duration)
        runs = []
        for layout in ('three processes',
                       'container (arm_sim + servo_node), dynamics_node separate'):  # fmt: skip
            where = [('split', prefix_split)] + ([] if args.no_reference
                                                 else [('one ns', prefix_one)])  # fmt: skip
            for place, pref in where:
                t = time.perf_counter()
                tag = f'{layout.split()[0]}_{place.replace(" ", "")}'
                m = loopmon.run_layout(layout, args.rate, duration, env=env, config=CONFIG,
                                       bin_dir=BIN, logs=logs, tag=tag, prefix_for=pref,
                                       on_window=net.counters)  # fmt: skip
                m['place'] = place
                m['floor_pct'] = float('nan')
                m['rms_ratio'] = m['tracking_rms_rad'] / lock
                m['veth'] = veth_rates(m['window_hooks'])
                runs.append(m)
                print(f'  [{loopmon.SHORT[layout]}, {place}] servo {m["servo_rate_hz"]:.1f} Hz, '
                      f'CPU {m["cpu_loop_pct"]:.0f} %, dynamics {m["dynamics_rate_hz"]:.1f} '
                      f'Hz, terms age p50 {m["terms_age_p50_us"] / 1e3:.2f} ms '
                      f'({time.perf_counter() - t:.0f} s)', flush=True)  # fmt: skip
    finally:
        net.close()
        signal.signal(signal.SIGTERM, old_term)
        signal.signal(signal.SIGINT, old_int)
    left = [ln for ln in sh('ip', 'netns', 'list', check=False).stdout.splitlines()
            if ln.split()[0] in net.ns.values()]  # fmt: skip
    report['namespaces_left'] = left

    headers, rows = loopmon.layout_table(runs, [f'{loopmon.SHORT[m["layout"]]}, {m["place"]}'
                                                for m in runs])  # fmt: skip
    keep = [h for h in headers if h not in ('floor %', 'CPU / floor')]
    rows = [[r[headers.index(h)] for h in keep] for r in rows]
    headers = keep
    print()
    print(fmt_table(headers, rows, f'Servo loop at {args.rate:g} Hz across two network '
                    f'namespaces (split: dynamics_node in B, the rest in A; one ns: all in A), '
                    f'Fast DDS UDPv4, discovery {names[discovery]}; columns as in '
                    'bench_servo_loop'))  # fmt: skip
    age_h = ['layout', 'terms age p50 ms', 'p99 ms', 'dyn Hz', 'local ev.', 'veth A->B kB/s',
             'B->A kB/s', 'pkt/s A->B/B->A']  # fmt: skip
    age = [[f'{loopmon.SHORT[m["layout"]]}, {m["place"]}',
            f'{m["terms_age_p50_us"] / 1e3:.2f}', f'{m["terms_age_p99_us"] / 1e3:.2f}',
            f'{m["dynamics_rate_hz"]:.1f}', f'{m["local_evaluations"]:.0f}',
            f'{m["veth"]["a_to_b"]["kB_s"]:.1f}', f'{m["veth"]["b_to_a"]["kB_s"]:.1f}',
            f'{m["veth"]["a_to_b"]["pkt_s"]:.0f}/{m["veth"]["b_to_a"]["pkt_s"]:.0f}']
           for m in runs]  # fmt: skip
    print()
    print(fmt_table(age_h, age, 'Dynamics terms at the servo (age = state stamp minus the '
                    "stamp of the terms' state), and the traffic over the veth (one ns: only "
                    'what crosses to B, i.e. nothing but discovery)'))  # fmt: skip
    elapsed = time.perf_counter() - t_start
    print(f'\nnamespaces removed: {"yes" if not left else "NO: " + str(left)}; {elapsed:.0f} s. '
          f'{machine_line()} (at the end)')  # fmt: skip
    report.update({'runs': runs, 'elapsed_s': elapsed, 'loadavg_end': machine_info()['loadavg'],
                   'markdown': fmt_markdown(headers, rows),
                   'markdown_terms': fmt_markdown(age_h, age)})  # fmt: skip
    (OUT / f'{stem}.json').write_text(json.dumps(report, indent=1, default=float))
    print(f'Wrote {OUT / (stem + ".json")}')
    return 0


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print('interrupted (namespaces and processes removed)', file=sys.stderr)
        sys.exit(130)
