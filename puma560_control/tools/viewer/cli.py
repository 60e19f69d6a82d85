"""
``viewer``: the arm live in a browser (issue 16), or a recording replayed.

    viewer [--port 8080] [--host 127.0.0.1]      # follows the running nodes; prints the URL
    viewer --play demo.mcap                       # a recording: time slider, play/pause

Live, it joins the ROS graph of its environment (ROS_DOMAIN_ID) as node ``viewer`` and
reads the topics listed in :mod:`.ros`. ``--play`` needs no ROS graph (nor rclpy): the
recording's joint states, the servo's reference and error, its robot_description (else the
shipped URDF), targets and diagnostics, through :mod:`puma560_control.tools.recording`.

Errors: a port in use, an unreadable recording or one without joint states end the
program with a message saying so (exit status 2 for a port, 1 for a recording), no
traceback. A bad robot_description is shown on the page; the last arm stays.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import socket
import sys
import threading
import time

import numpy as np

from puma560_control.wire.contract import IDENTITY_TOOL

__all__ = ['main', 'check_port', 'start_server', 'PortInUse']


class PortInUse(RuntimeError):
    """The page's port is taken; the message names it."""


def check_port(host: str, port: int) -> None:
    """PortInUse naming ``host:port`` if a socket listens there (viser would silently move
    to the next free port, and the printed URL would be wrong)."""
    if not 0 < port < 65536:
        raise PortInUse(f'port {port} is not a TCP port (1..65535)')
    family = socket.AF_INET6 if ':' in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            why = 'in use' if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
            raise PortInUse(f'port {port} on {host} is {why}: choose another with '
                            '--port') from None


def start_server(host: str, port: int):
    """A viser server on exactly host:port (PortInUse otherwise), its page already
    compressed (:func:`warm_page`)."""
    import viser

    check_port(host, port)
    server = viser.ViserServer(host=host, port=port, verbose=False)
    if server.get_port() != port:  # taken between the check and the bind
        server.stop()
        raise PortInUse(f'port {port} on {host} is in use: choose another with --port')
    warm_page(host, port)
    return server


def warm_page(host: str, port: int, timeout: float = 10.0) -> bool:
    """Ask the server for its page once, gzip accepted, and drop the answer: viser gzips its
    819 kB client page on the first request (40-80 ms here, more with the CPUs busy) and
    keeps it, so the first browser gets it at once. False if the request failed (nothing
    else depends on it)."""
    import urllib.request

    try:
        req = urllib.request.Request(f'{_url(host, port)}/', headers={'Accept-Encoding': 'gzip'})
        with urllib.request.urlopen(req, timeout=timeout) as r:
            r.read()
        return True
    except OSError:
        return False


def _tool(values) -> np.ndarray:
    from puma560_dynamics.rotations import matrix_from_quat

    T = np.eye(4)
    T[:3, :3] = matrix_from_quat(values[3:])
    T[:3, 3] = values[:3]
    return T


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='viewer', description=__doc__.split('\n\n')[0].strip(
        '` ').split(': ', 1)[-1], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--port', type=int, default=8080, help="the page's TCP port")
    ap.add_argument('--host', default='127.0.0.1', help='address to serve on')
    ap.add_argument('--play', metavar='MCAP', help='replay a recording instead (no ROS)')
    ap.add_argument('--draw-hz', type=float, default=30.0, help='drawing rate, at most 60 [Hz]')
    ap.add_argument('--servo', default='servo_node', help="the servo node's name")
    ap.add_argument('--tool-offset', nargs=7, type=float, default=list(IDENTITY_TOOL),
                    metavar='V', help="the servo's tool_offset: X Y Z QX QY QZ QW")
    ap.add_argument('--hold-time', type=float, default=0.5,
                    help="hold without the servo's hold service: goal duration [s]")
    args, ros_args = ap.parse_known_args(argv)
    if not 0 < args.draw_hz <= 60:
        ap.error(f'--draw-hz must be in (0, 60], got {args.draw_hz:g}')
    if not args.hold_time > 0:
        ap.error('--hold-time must be > 0')
    if not np.isfinite(args.tool_offset).all():
        ap.error('--tool-offset values must be finite')
    return args, ros_args


def _url(host: str, port: int) -> str:
    """The page's URL on ``host``: a wildcard address as its loopback, IPv6 in brackets."""
    if ':' in host:  # IPv6
        return f'http://[{"::1" if host == "::" else host}]:{port}'
    return f'http://{"127.0.0.1" if host in ("0.0.0.0", "") else host}:{port}'


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    if args.play:
        return _replay(args)
    return _live(args, ros_args)


def _warm_up() -> None:
    """Parse the shipped URDF once before the page is served: the first robot_description
    otherwise pulls in yourdfpy, trimesh and its mesh loaders (~1 s here) while the first
    page loads on the same CPU, and the page waits for the arm."""
    from puma560_control.tools.viewer.model import parse_description
    from puma560_dynamics.urdf import urdf_xml

    parse_description(urdf_xml())


def _announce(args, what: str) -> None:
    print(f'viewer: {what} at {_url(args.host, args.port)} (Ctrl-C to stop)', flush=True)


def _live(args, ros_args) -> int:
    from puma560_control.nodes.runner import run_nodes
    from puma560_control.tools.viewer.ros import ViewerNode
    from puma560_control.tools.viewer.scene import ViewerScene

    _warm_up()
    try:
        server = start_server(args.host, args.port)
    except PortInUse as exc:
        print(f'viewer: {exc}', file=sys.stderr)
        return 2
    try:
        scene = ViewerScene(server, 'live', tool=_tool(args.tool_offset))
        # the nodes' entry: signals end the spin loop cleanly, a ValueError exits 2
        return run_nodes([lambda: ViewerNode(scene, servo=args.servo, draw_hz=args.draw_hz,
                                             hold_time_s=args.hold_time)],
                         ['viewer', *ros_args], wire=lambda _n: _announce(args, 'live view'))
    finally:
        server.stop()


class ReplayPlayer:
    """Drives a replay scene: the time slider shows the recording at its time; play
    advances it in real time (looping at the end), pause stops."""

    def __init__(self, scene, replay, draw_hz: float = 30.0):
        self.scene, self.replay, self.dt = scene, replay, 1.0 / draw_hz
        self.playing = False
        self.shown_t: float | None = None
        slider, self.button = scene.add_replay_controls(replay.duration, self.show)
        self.slider = slider
        self.button.on_click(lambda _e: self.toggle())

    def toggle(self) -> None:
        self.playing = not self.playing
        self.button.label = 'pause' if self.playing else 'play'

    def show(self, t: float) -> None:
        """Show the recording at t [s from its first joint state]."""
        from puma560_control.tools.viewer.scene import PLOT_SPAN_S

        r, sc = self.replay, self.scene
        i = r.state.at(t)
        sc.set_state(r.state.position[i], r.state.t[i])
        if r.reference is not None and r.reference.t.size:
            sc.set_reference(r.reference.position[r.reference.at(t)])
        win = r.state.window(t - sc.trail.span, t)
        obs = (r.error.window(t - PLOT_SPAN_S, t) if r.error is not None else slice(0, 0))
        e = r.error if r.error is not None else r.state
        sc.set_history(e.t[obs], e.position[obs], e.effort[obs], r.state.t[win],
                       r.state.position[win])  # fmt: skip
        target = r.target_at(t)
        if target is not None:
            sc.set_target(*target)
        for tt, name, level, message, values in r.diagnostics_until(t):
            sc.set_health(name, level, message, values, time.monotonic() - (t - tt))
        sc.time_text.content = (f'<span id="puma560-replay-time" data-t="{t:.3f}">t = {t:.3f} s '
                                f'of {r.duration:.3f} s; q [deg] '
                                + ' '.join(f'{x:.1f}' for x in np.rad2deg(r.state.position[i]))
                                + '</span>')  # fmt: skip
        self.shown_t = t

    def run(self, stop: threading.Event) -> None:
        self.show(0.0)
        while not stop.is_set():
            t0 = time.monotonic()
            if self.playing:
                t = float(self.slider.value) + self.dt
                self.slider.value = t if t <= self.replay.duration else 0.0  # -> show()
                if self.shown_t != float(self.slider.value):
                    self.show(float(self.slider.value))
            self.scene.draw()
            stop.wait(max(0.0, self.dt - (time.monotonic() - t0)))


def _replay(args) -> int:
    from puma560_control.tools.viewer.replay import load_replay
    from puma560_control.tools.viewer.scene import ViewerScene

    try:
        replay = load_replay(args.play)
    except ValueError as exc:
        print(f'viewer: cannot replay: {exc}', file=sys.stderr)
        return 1
    try:
        server = start_server(args.host, args.port)
    except PortInUse as exc:
        print(f'viewer: {exc}', file=sys.stderr)
        return 2
    stop = threading.Event()
    try:
        scene = ViewerScene(server, 'replay', tool=_tool(args.tool_offset))
        source = "the recording's robot_description"
        if replay.description is None or scene.set_description(replay.description):
            from puma560_dynamics.urdf import urdf_xml

            scene.set_description(urdf_xml())
            source = 'the shipped URDF (the recording has no usable robot_description)'
        player = ReplayPlayer(scene, replay, args.draw_hz)
        scene.message(f'replay of {os.path.basename(replay.path)}: {replay.duration:.2f} s of '
                      f'{replay.state_topic}; the arm from {source}', 'ok')
        _announce(args, f'replay of {args.play} ({replay.duration:.2f} s)')
        player.run(stop)
    except KeyboardInterrupt:
        pass
    finally:
        stop.set()
        server.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())
