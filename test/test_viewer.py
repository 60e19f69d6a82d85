"""
The live view (issue 16): its ROS-free parts (the trail and plot windows, the health table,
the arm model against the kinematics, the gizmo's target, the replay's errors, the port
check), then the page in headless Chromium against real nodes on this test's private domain
(conftest): the arm drawn, the health panel read from the DOM, the gizmo dragged through the
page and the target_pose it publishes, and a recording's time slider scrubbed.

The browser tests are skipped, with the reason, when Debian's chromium and chromedriver are
not installed (.ci/run installs them).
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from puma560_control.tools.viewer.model import (
    HealthTable,
    TimeWindow,
    camera_framing,
    parse_description,
)
from puma560_control.wire.contract import JOINT_NAMES

ROOT = Path(__file__).resolve().parents[1]
URDF = (ROOT / 'config' / 'puma560.urdf').read_text()
CHROMIUM, CHROMEDRIVER = '/usr/bin/chromium', '/usr/bin/chromedriver'
PAGE_TIMEOUT_S = 600.0  # the page on a loaded 2-core machine (software WebGL): minutes, not seconds


# -- ROS-free ------------------------------------------------------------------------------
def test_time_window_keeps_the_span_and_thins_samples():
    w = TimeWindow(2, span_s=1.0, min_dt_s=0.1)
    for k in range(100):  # every 0.025 s for 2.5 s
        w.add(0.025 * k, (k, -k))
    t, v = w.arrays()
    assert t[-1] >= 2.4 and t[0] >= t[-1] - 1.0 - 1e-12
    assert np.all(np.diff(t) >= 0.1 - 1e-12)
    np.testing.assert_array_equal(v[:, 0], -v[:, 1])
    assert not w.add(t[-1] + 0.05, (0, 0))  # closer than min_dt: dropped
    w.add(0.0, (7, 7))  # the clock went back (a restart): only the new sample
    assert len(w) == 1 and w.arrays()[1].tolist() == [[7.0, 7.0]]
    with pytest.raises(ValueError):
        TimeWindow(0)


def test_health_table_from_loop_status_values():
    pytest.importorskip('rclpy')
    from puma560_control.wire.contract import loop_status

    summary = {'window_s': 1.0, 'periods': 990, 'rate_hz': 990.0, 'missed': 3,
               'missed_total': 12, 'period_mean_s': 1e-3, 'terms_age_mean_s': 2.5e-3,
               'terms_age_max_s': 4.0e-3, 'dropped': 0}  # fmt: skip
    st = loop_status('servo_node: loop', summary, 1000.0)
    h = HealthTable(stale_s=3.0)
    assert h.update(st.name, st.level[0] if isinstance(st.level, bytes) else st.level,
                    st.message, {kv.key: kv.value for kv in st.values}, t=10.0)
    assert not h.update('something else', 0, '', {}, 10.0)
    rows = {r['loop']: r for r in h.rows(now=11.0)}
    s = rows['servo_node']
    assert s['state'] == 'OK' and s['rate_hz'] == 990.0 and s['nominal_hz'] == 1000.0
    assert s['missed'] == 3 and s['missed_total'] == 12
    assert s['terms_age_ms'] == pytest.approx(2.5) and s['terms_age_max_ms'] == pytest.approx(4)
    assert rows['arm_sim']['state'] == 'no status'
    assert {r['loop']: r for r in h.rows(now=20.0)}['servo_node']['state'] == 'STALE'
    page = h.html(11.0)
    assert 'data-loop="servo_node" data-state="OK"' in page and '990.0 of 1000' in page


@pytest.mark.parametrize('xml, match', [
    ('', 'empty'),
    ('<robot', 'does not parse'),
    ('<robot name="r"><link name="a"/></robot>', 'no actuated joint'),
])  # fmt: skip
def test_bad_description_is_a_clear_error(xml, match):
    with pytest.raises(ValueError, match=f'robot_description.*{match}'):
        parse_description(xml)


def test_camera_sees_the_whole_arm():
    urdf = parse_description(URDF)
    bounds = np.asarray(urdf.scene.bounds)
    pos, look = camera_framing(bounds, fov_rad=math.radians(50))
    radius = 0.5 * np.linalg.norm(bounds[1] - bounds[0])
    dist = np.linalg.norm(pos - look)
    # the bounding sphere fits the field of view, the camera outside it
    assert dist > radius and math.asin(radius / dist) <= math.radians(25) + 1e-9
    np.testing.assert_allclose(look, bounds.mean(axis=0))


class _FakeHandle(SimpleNamespace):
    def remove(self):
        pass


class _FakeScene:
    """The part of viser's scene API that ArmModel uses, recording the frames."""

    def __init__(self):
        self.nodes = {}

    def add_frame(self, name, show_axes=True, position=(0, 0, 0), wxyz=(1, 0, 0, 0), **kw):
        h = self.nodes[name] = _FakeHandle(position=position, wxyz=wxyz, visible=True)
        return h

    def add_mesh_trimesh(self, name, mesh):
        self.nodes[name] = _FakeHandle(kind='glb')
        return self.nodes[name]

    def add_mesh_simple(self, name, vertices, faces, **kw):
        self.nodes[name] = _FakeHandle(kind='simple', vertices=vertices, faces=faces, **kw)
        return self.nodes[name]


def _pose(position, wxyz) -> np.ndarray:
    from puma560_dynamics.rotations import matrix_from_quat

    w, x, y, z = wxyz
    T = np.eye(4)
    T[:3, :3] = matrix_from_quat([x, y, z, w])
    T[:3, 3] = position
    return T


def test_arm_model_poses_the_links_as_the_kinematics():
    """The six joint frames the page draws compose to the tool pose of ToolKinematics
    (Table A1) at random configurations: the drawn arm is the modelled arm."""
    from puma560_control.tools.viewer.scene import ArmModel
    from puma560_dynamics.tool_kinematics import ToolKinematics

    urdf = parse_description(URDF)
    fake = _FakeScene()
    arm = ArmModel(SimpleNamespace(scene=fake), urdf, '/arm')
    kin = ToolKinematics()
    rng = np.random.default_rng(16)
    for _ in range(20):
        q = rng.uniform(-2.5, 2.5, 6)
        arm.show(q)
        T = np.eye(4)
        path = '/arm'
        for k in range(1, 7):
            path += f'/link_{k}'
            h = fake.nodes[path]
            T = T @ _pose(h.position, h.wxyz)
        np.testing.assert_allclose(T, kin.fk(q), atol=1e-9)  # float round-off only


def test_arm_meshes_of_one_colour_go_as_vertices_and_faces():
    """The URDF's primitives (one colour each) reach the page as vertices and faces in their
    own colour, flat shaded (drawn in the frame that builds them, no glTF to parse); the
    ghost in its colour, translucent; a mesh of several colours stays glTF."""
    import trimesh

    from puma560_control.tools.viewer.scene import GHOST_RGBA, ArmModel, _one_color

    urdf = parse_description(URDF)
    fake = _FakeScene()
    ArmModel(SimpleNamespace(scene=fake), urdf, '/arm')
    ArmModel(SimpleNamespace(scene=fake), urdf, '/ghost', GHOST_RGBA)
    meshes = {k: h for k, h in fake.nodes.items() if hasattr(h, 'kind')}
    arm = [h for k, h in meshes.items() if k.startswith('/arm/')]
    ghost = [h for k, h in meshes.items() if k.startswith('/ghost/')]
    assert len(arm) == len(ghost) == len(urdf.scene.geometry)
    colours = {tuple(np.asarray(m.visual.face_colors[0][:3]) / 255.0)
               for m in urdf.scene.geometry.values()}  # fmt: skip
    assert all(h.kind == 'simple' and h.flat_shading and h.opacity is None for h in arm)
    assert {h.color for h in arm} == colours
    assert all(h.kind == 'simple' and not h.flat_shading and h.opacity == GHOST_RGBA[3]
               and h.color == GHOST_RGBA[:3] for h in ghost)  # fmt: skip
    two = trimesh.creation.box()
    two.visual.face_colors[:6] = (255, 0, 0, 255)
    assert _one_color(two) is None
    assert _one_color(trimesh.creation.box()) is None  # no colour given: glTF's default
    one = trimesh.creation.box()
    one.visual.face_colors = (51, 102, 153, 255)
    assert _one_color(one) == (0.2, 0.4, 0.6, 1.0)


def test_the_page_url_opens_in_a_browser():
    """The URL the viewer announces and warms: a wildcard address as its loopback, an IPv6
    host in brackets."""
    from puma560_control.tools.viewer.cli import _url

    assert _url('127.0.0.1', 8080) == 'http://127.0.0.1:8080'
    assert _url('0.0.0.0', 8080) == 'http://127.0.0.1:8080'
    assert _url('::', 8080) == 'http://[::1]:8080'
    assert _url('fe80::1', 81) == 'http://[fe80::1]:81'


def test_warm_page_is_best_effort():
    from puma560_control.tools.viewer.cli import warm_page

    with socket.socket() as s:  # a port nobody serves
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    assert warm_page('127.0.0.1', port, timeout=2.0) is False


def test_direct_orientation_is_what_the_public_setter_sends():
    """The arm's fast orientation path (viser's own message, without the public setter's
    checks) is taken on the pinned viser, leaves the node's state as the public setter
    does, queues one SetOrientationMessage per assignment, and sends nothing for a
    removed node."""
    viser = pytest.importorskip('viser')
    from viser import _messages

    from puma560_control.tools.viewer.scene import orientation_setter

    server = viser.ViserServer(host='127.0.0.1', port=_free_port(), verbose=False)
    try:
        a, b = server.scene.add_frame('/a'), server.scene.add_frame('/b')
        sent = []
        queue = a._impl.api._queue_scene_message
        a._impl.api._queue_scene_message = lambda m: (sent.append(m), queue(m))
        try:
            fast = orientation_setter(a)
            assert getattr(fast, 'direct', False), 'viser changed: the fast path is not taken'
            w = (math.cos(0.3), 0.0, 0.0, math.sin(0.3))
            fast(w)
            b.wxyz = w  # the public setter, for comparison
            np.testing.assert_array_equal(a.wxyz, b.wxyz)
            assert [type(m) for m in sent] == [_messages.SetOrientationMessage] * 2
            assert [m.name for m in sent] == ['/a', '/b']
            assert tuple(sent[0].wxyz) == tuple(sent[1].wxyz) == w
            a.remove()
            n = len(sent)
            fast((1.0, 0.0, 0.0, 0.0))
            assert not [m for m in sent[n:] if isinstance(m, _messages.SetOrientationMessage)]
        finally:
            a._impl.api._queue_scene_message = queue
        # a stand-in handle without viser's internals: the public setter
        h = _FakeHandle(wxyz=(1.0, 0, 0, 0))
        orientation_setter(h)(w)
        assert h.wxyz == w
    finally:
        server.stop()


@pytest.mark.processes
def test_viewer_node_polls_the_streams_at_its_draw_rate():
    """The 250 Hz streams reach the scene without callbacks of their own (their node has no
    executor): the draw timer takes the newest state and reference, and every queued error
    sample the plots keep (at most one per their resolution)."""
    viser = pytest.importorskip('viser')
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from puma560_control.tools.viewer.ros import ViewerNode
    from puma560_control.tools.viewer.scene import ViewerScene
    from puma560_control.wire.contract import JOINT_STATES_DECIMATED, JointStateWire, stream_qos

    ctx = Context()
    rclpy.init(context=ctx)
    server = viser.ViserServer(host='127.0.0.1', port=_free_port(), verbose=False)
    ex = SingleThreadedExecutor(context=ctx)
    try:
        scene = ViewerScene(server, 'live')
        viewer = ViewerNode(scene, draw_hz=20.0, context=ctx)
        pub_node = rclpy.create_node('streams_source', context=ctx)
        qos = stream_qos('reliable')
        pubs = {k: pub_node.create_publisher(JointState, topic, qos) for k, topic in (
            ('state', JOINT_STATES_DECIMATED), ('reference', '/servo_node/reference'),
            ('error', '/servo_node/error'))}  # fmt: skip
        ex.add_node(viewer)
        ex.add_node(pub_node)
        assert viewer.streams.executor is None
        deadline = time.monotonic() + 30
        while min(p.get_subscription_count() for p in pubs.values()) == 0:
            ex.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, 'the viewer did not subscribe'
        wire = JointStateWire(JOINT_NAMES)
        ns0 = 100 * 10**9

        def burst(stamps_ms, q0=0.0):
            """Publish one message per stamp on each stream between two draws, then spin
            until the viewer has taken them (its draw timer)."""
            before = dict(viewer.received)
            for k, ms in enumerate(stamps_ms):
                q = np.full(6, q0 + 1e-3 * k)
                for p in pubs.values():
                    p.publish(wire.encode(ns0 + ms * 10**6, q, q, np.full(6, 10.0)))
            deadline = time.monotonic() + 20
            while viewer.received['state'] == before['state'] or (
                    viewer.received['error'] == before['error']):
                ex.spin_once(timeout_sec=0.05)
                assert time.monotonic() < deadline, 'the viewer took nothing'
            for _ in range(10):  # a few more draws: nothing else arrives
                ex.spin_once(timeout_sec=0.06)
            return {k: viewer.received[k] - before[k] for k in before}

        # ten samples 30 ms apart (coarser than the plots' 20 ms): every one is plotted, the
        # arm and the ghost get the newest only
        got = burst([30 * k for k in range(10)])
        assert got['error'] == 10 and got['state'] <= 2 and got['reference'] <= 2, got
        np.testing.assert_allclose(scene.measured(), 9e-3)
        np.testing.assert_allclose(scene._q_ref, 9e-3)
        te, e = scene.errors.arrays()
        np.testing.assert_allclose(te - 100.0, 0.03 * np.arange(10), atol=1e-9)
        np.testing.assert_allclose(e[:, 0], np.rad2deg(1e-3 * np.arange(10)))
        # ten 6 ms apart (finer than the plots): the samples 24 ms apart are kept, as the
        # plots' window would keep them; the others are not parsed
        got = burst([1000 + 6 * k for k in range(10)], q0=1.0)
        assert got['error'] == 3, got
        np.testing.assert_allclose(scene.errors.arrays()[0][-3:] - 100.0, (1.0, 1.024, 1.048),
                                   atol=1e-9)  # fmt: skip
        assert scene.draws > 0
        viewer.destroy_node()
        pub_node.destroy_node()
    finally:
        ex.shutdown()
        server.stop()
        rclpy.try_shutdown(context=ctx)


class _Recorder:
    def __init__(self):
        self.calls = []

    def __call__(self, *a):
        self.calls.append(a)


def test_gizmo_release_sends_one_target_in_base_link_at_the_tool_pose():
    """ROS-free: a drag's start and updates send nothing; its release sends the gizmo's
    pose once; while not dragged the gizmo sits on the tool frame (FK of the measured q)."""
    viser = pytest.importorskip('viser')
    from puma560_control.tools.viewer.scene import ViewerScene, xyzw_to_wxyz
    from puma560_dynamics.rotations import quat_from_matrix
    from puma560_dynamics.tool_kinematics import ToolKinematics

    port = _free_port()
    server = viser.ViserServer(host='127.0.0.1', port=port, verbose=False)
    try:
        sent = _Recorder()
        scene = ViewerScene(server, 'live', on_target=sent)
        assert 'data-arm=""' in scene.status.content  # no arm yet
        assert scene.set_description(URDF) is None
        drawn = 'data-arm="robot_description, '
        assert drawn in scene.status.content
        scene.message('goal accepted', 'ok')  # a later line keeps saying which arm is drawn
        assert drawn in scene.status.content and 'goal accepted' in scene.status.content
        q = np.deg2rad([10.0, -30.0, 60.0, 20.0, 45.0, 30.0])
        scene.set_state(q, 1.0)
        scene.draw()
        T = ToolKinematics().fk(q)
        np.testing.assert_allclose(scene.gizmo.position, T[:3, 3], atol=1e-6)
        np.testing.assert_allclose(np.abs(np.dot(scene.gizmo.wxyz, xyzw_to_wxyz(
            quat_from_matrix(T[:3, :3])))), 1.0, atol=1e-6)  # fmt: skip
        scene._on_gizmo(SimpleNamespace(phase='start'))
        moved = np.asarray(scene.gizmo.position) + (0.0, 0.05, 0.0)
        scene.gizmo.position = tuple(moved)
        scene._on_gizmo(SimpleNamespace(phase='update'))
        scene.set_state(q + 0.01, 1.1)
        scene.draw()  # the arm moves while dragged: the gizmo stays where the user put it
        np.testing.assert_allclose(scene.gizmo.position, moved, atol=1e-6)
        assert not sent.calls
        scene._on_gizmo(SimpleNamespace(phase='end'))
        assert len(sent.calls) == 1
        position, xyzw = sent.calls[0]
        np.testing.assert_allclose(position, moved, atol=1e-6)
        assert abs(abs(np.dot(xyzw, quat_from_matrix(T[:3, :3]))) - 1.0) < 1e-6
        # a bad description afterwards: said on the page, the arm kept
        assert 'does not parse' in scene.set_description('<robot')
        assert scene.arm is not None and 'keeping the last arm' in scene.status_text
        assert drawn in scene.status.content
    finally:
        server.stop()


# -- recordings --------------------------------------------------------------------------
REPLAY_S = 4.0


def _q_at(t):
    """The synthetic recording's joint angles at t [s]: a ramp on every joint [rad]."""
    return np.deg2rad([10.0, -20.0, 30.0, 15.0, 25.0, 35.0]) * (t / REPLAY_S)


def write_recording(path: Path, with_states: bool = True, n: int = 201) -> Path:
    """A small MCAP as the recorder writes it: joint_states/decimated, the servo's
    reference and error, robot_description, at 50 Hz over REPLAY_S seconds."""
    from mcap_ros2.writer import Writer

    from puma560_control.wire.ros2msg import message_definition

    t0 = 1_700_000_000_000_000_000
    with open(path, 'wb') as f:
        w = Writer(f)
        js = w.register_msgdef('sensor_msgs/msg/JointState',
                               message_definition('sensor_msgs/msg/JointState'))
        desc = w.register_msgdef('std_msgs/msg/String', message_definition('std_msgs/msg/String'))
        w.write_message('/robot_description', desc, {'data': URDF}, log_time=t0,
                        publish_time=t0)  # fmt: skip
        for k in range(n):
            t = REPLAY_S * k / (n - 1)
            ns = t0 + int(round(t * 1e9))
            header = {'stamp': {'sec': ns // 10**9, 'nanosec': ns % 10**9}, 'frame_id': ''}
            q = _q_at(t)
            if with_states:
                w.write_message('/joint_states/decimated', js, {
                    'header': header, 'name': list(JOINT_NAMES), 'position': q.tolist(),
                    'velocity': [0.0] * 6, 'effort': [0.0] * 6}, log_time=ns, publish_time=ns)
            w.write_message('/servo_node/error', js, {
                'header': header, 'name': list(JOINT_NAMES), 'position': [1e-3 * t] * 6,
                'velocity': [0.0] * 6, 'effort': [5.0 * t] * 6}, log_time=ns, publish_time=ns)
        w.finish()
    return path


def test_replay_loads_and_bad_recordings_are_clear_errors(tmp_path):
    from puma560_control.tools.viewer.replay import load_replay

    good = write_recording(tmp_path / 'good.mcap')
    r = load_replay(good)
    assert r.state_topic == '/joint_states/decimated' and r.duration == pytest.approx(REPLAY_S)
    i = r.state.at(3.0)
    np.testing.assert_allclose(r.state.position[i], _q_at(3.0), atol=1e-12)
    assert r.description == URDF and r.error is not None
    truncated = tmp_path / 'truncated.mcap'
    truncated.write_bytes(good.read_bytes()[:-300])
    with pytest.raises(ValueError, match='truncated'):
        load_replay(truncated)
    with pytest.raises(ValueError, match='no joint states'):
        load_replay(write_recording(tmp_path / 'nostates.mcap', with_states=False))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _viewer(*args, timeout=60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'puma560_control.viewer', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_cli_bad_recording_and_port_in_use_are_messages_not_tracebacks(tmp_path):
    good = write_recording(tmp_path / 'good.mcap')
    truncated = tmp_path / 'cut.mcap'
    truncated.write_bytes(good.read_bytes()[:-300])
    nostates = write_recording(tmp_path / 'nostates.mcap', with_states=False)
    for path, what in ((truncated, 'truncated'), (nostates, 'no joint states'),
                       (tmp_path / 'missing.mcap', 'cannot open')):  # fmt: skip
        out = _viewer('--play', str(path), '--port', str(_free_port()))
        assert out.returncode == 1, out.stderr
        assert what in out.stderr and str(path) in out.stderr
        assert 'Traceback' not in out.stderr + out.stdout
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        out = _viewer('--play', str(good), '--port', str(port))
    assert out.returncode == 2 and f'port {port} on 127.0.0.1 is in use' in out.stderr
    assert 'Traceback' not in out.stderr + out.stdout


# -- in a browser --------------------------------------------------------------------------
def _browser_missing() -> str | None:
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.access(path, os.X_OK):
            return f'{path} is not installed (apt-get install chromium chromium-driver)'
    try:
        import selenium  # noqa: F401
    except ImportError:
        return 'selenium is not installed'
    return None


browser = pytest.mark.skipif(_browser_missing() is not None, reason=str(_browser_missing()))


def _driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ('--headless=new', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
              '--no-sandbox', '--disable-dev-shm-usage', '--window-size=1000,640'):
        opts.add_argument(a)
    d = webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))
    d.set_page_load_timeout(PAGE_TIMEOUT_S)
    return d


def _slow_browser_errors() -> tuple:
    """What a browser starved of CPU raises for one call, and what a read of a panel the
    page re-rendered between find and read raises (the call is retried)."""
    from selenium.common.exceptions import StaleElementReferenceException, TimeoutException
    from urllib3.exceptions import ReadTimeoutError

    return TimeoutException, ReadTimeoutError, TimeoutError, StaleElementReferenceException


def _wait(pred, timeout: float, what: str, poll: float = 0.5):
    """pred()'s first true value within timeout [s]; a call the browser was too slow to
    answer counts as not yet."""
    deadline = time.monotonic() + timeout
    slow = _slow_browser_errors()
    while time.monotonic() < deadline:
        try:
            v = pred()
        except slow:
            v = None
        if v:
            return v
        time.sleep(poll)
    raise AssertionError(f'timed out after {timeout:g} s: {what}')


def _text(d, element_id: str) -> str:
    els = d.find_elements('id', element_id)
    return els[0].text if els else ''


def _screenshot(d, tries: int = 5) -> np.ndarray:
    """The page as an (H, W, 3) uint8 image (retried: on a loaded machine the software
    renderer can miss chromedriver's 10 s answer)."""
    import io

    from PIL import Image

    for k in range(tries):
        try:
            png = d.get_screenshot_as_png()
            break
        except _slow_browser_errors():
            if k == tries - 1:
                raise
            time.sleep(2.0)
    return np.asarray(Image.open(io.BytesIO(png)).convert('RGB'))


def _scene_pixels(img: np.ndarray) -> np.ndarray:
    """The 3D view's pixels left of the control panel, without the orientation widget."""
    h, w, _ = img.shape
    view = img[:, : w - 340].astype(int)  # viser's panel: ~335 px wide on the right
    view[int(0.85 * h):, : int(0.08 * w)] = 255
    return view


def _dark_pixels(img: np.ndarray) -> int:
    """Pixels of the arm's shaded surfaces (the background and the grid are light)."""
    return int(np.count_nonzero(_scene_pixels(img).sum(axis=2) < 3 * 130))


def _click_label(d, text: str) -> None:
    d.find_element('xpath', f"//label[normalize-space()='{text}']").click()


def _close_notifications(d) -> None:
    """Close viser's notices (software WebGL) if the browser answers; cosmetic only."""
    from selenium.common.exceptions import WebDriverException

    try:
        buttons = d.find_elements('css selector', '.mantine-Notification-closeButton')
        for b in buttons:
            b.click()
    except (*_slow_browser_errors(), WebDriverException):  # slow, or already gone
        pass


class _Nodes:
    """container (arm_sim + servo_node) and dynamics_node on this test's domain, the viewer
    as a process, and a listener node on target_pose here."""

    def __init__(self, tmp: Path):
        from puma560_control.tools.viewer.session import start_nodes

        self.procs, self.domain, _ = start_nodes(
            pin=False, log_dir=tmp, domain=int(os.environ['ROS_DOMAIN_ID']), plant='explicit')
        self.port = _free_port()
        self.viewer_log = open(tmp / 'viewer.log', 'w')
        self.viewer = subprocess.Popen(
            [sys.executable, '-m', 'puma560_control.viewer', '--port', str(self.port)],
            stdout=self.viewer_log, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from puma560_control.wire.contract import POSE_QOS, TARGET_POSE

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('viewer_test', context=self.context)
        self.poses = []
        self.node.create_subscription(PoseStamped, TARGET_POSE, self.poses.append, POSE_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self._spin_loop, daemon=True)
        self._stop = threading.Event()
        self._spin.start()

    def _spin_loop(self):
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.1)

    def url(self) -> str:
        return f'http://127.0.0.1:{self.port}'

    def stop(self) -> None:
        self._stop.set()
        self._spin.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        import rclpy

        rclpy.try_shutdown(context=self.context)
        if self.viewer.poll() is None:
            os.killpg(self.viewer.pid, 2)  # SIGINT: the viewer's clean exit
            try:
                self.viewer.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(self.viewer.pid, 9)
                self.viewer.wait()
        self.viewer_log.close()
        self.procs.stop()


@browser
@pytest.mark.processes
def test_live_page_in_a_browser(tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains

    from puma560_dynamics.rotations import matrix_from_quat
    from puma560_dynamics.tool_kinematics import ToolKinematics

    nodes = _Nodes(tmp_path)
    d = None
    try:
        _wait(lambda: b'live view at' in (tmp_path / 'viewer.log').read_bytes(), 120,
              'the viewer prints its URL')  # fmt: skip
        d = _driver()
        t_open = time.monotonic()
        d.get(nodes.url())
        _wait(lambda: 'arm from robot_description' in _text(d, 'puma560-status'),
              PAGE_TIMEOUT_S, 'the page shows the arm from robot_description')
        print(f'page: arm after {time.monotonic() - t_open:.1f} s (goal <= 2 s on an idle '
              'machine; this one is shared)')  # fmt: skip
        _close_notifications(d)
        # the health panel, from /diagnostics, read from the DOM
        row = "//tr[@data-loop='{}']"

        def health_ok():
            cells = {}
            for loop, nominal in (('servo_node', 1000), ('dynamics_node', 250)):
                r = d.find_elements('xpath', row.format(loop))
                if not r or r[0].get_attribute('data-state') not in ('OK', 'WARN'):
                    return None
                rate = r[0].find_element('class name', 'rate').text
                if f'of {nominal}' not in rate:
                    return None
                cells[loop] = (rate, r[0].find_element('class name', 'missed').text)
            return cells

        cells = _wait(health_ok, PAGE_TIMEOUT_S, 'servo and dynamics rates in the health panel')
        rate = float(cells['servo_node'][0].split(' of ')[0])
        assert 0 < rate <= 1100, cells
        time.sleep(2.0)
        shot = _screenshot(d)
        from PIL import Image

        Image.fromarray(shot).save(tmp_path / 'viewer.png')
        # the arm is drawn: its dark shaded pixels go when the arm and its ghost are hidden
        with_arm = _dark_pixels(shot)
        _click_label(d, 'arm')
        _click_label(d, 'reference ghost')
        time.sleep(2.0)
        without = _dark_pixels(_screenshot(d))
        # measured margin: the arm and its ghost cover ~1600 dark pixels of the 1000 x 500
        # screenshot at the framing camera (1610 on the first CI-like run); a third of that,
        # and hiding them must remove at least 80 % (130 left: the base plate's shadow)
        assert with_arm > 500 and without < 0.2 * with_arm, (with_arm, without)
        _click_label(d, 'arm')
        _click_label(d, 'reference ghost')
        time.sleep(2.0)
        shutil.copy(tmp_path / 'viewer.png', ROOT / 'docs' / 'viewer.png')
        # the gizmo: grab the tip of its x arrow (pink-red) and drag it to the right
        img = _scene_pixels(_screenshot(d))
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        ys, xs = np.nonzero((r > 220) & (g < 90) & (b > 80) & (b < 150))
        assert xs.size > 20, 'no gizmo arrow on the page'
        tip = xs >= np.percentile(xs, 93)
        x, y = float(np.median(xs[tip])) - 4, float(np.median(ys[tip]))
        canvas = d.find_element('tag name', 'canvas')
        cw, ch = canvas.size['width'], canvas.size['height']
        n_before = len(nodes.poses)
        chain = ActionChains(d, duration=50)
        chain.move_to_element_with_offset(canvas, int(x - cw / 2), int(y - ch / 2))
        chain.click_and_hold().pause(0.3)
        for _ in range(8):
            chain.move_by_offset(6, 0).pause(0.1)
        chain.release().perform()
        _wait(lambda: len(nodes.poses) > n_before, 60, 'a target_pose after the release')
        time.sleep(2.0)
        assert len(nodes.poses) == n_before + 1  # one message per release
        msg = nodes.poses[-1]
        assert msg.header.frame_id == 'base_link'
        p = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])
        o = msg.pose.orientation
        R = matrix_from_quat([o.x, o.y, o.z, o.w])
        T0 = ToolKinematics().fk(np.zeros(6))  # the arm rests near zero (nobody moved it)
        dp = p - T0[:3, 3]
        # moved along the tool frame's x axis, orientation that of the tool frame
        assert np.linalg.norm(dp) > 0.005, dp
        assert abs(dp @ R[:, 0]) > 0.95 * np.linalg.norm(dp), (dp, R)
        np.testing.assert_allclose(R, T0[:3, :3], atol=0.02)
        # the servo's verdict (the zero pose is wrist-singular: rejected, reason shown)
        verdict = _wait(lambda: 'servo_node: target_pose' in _text(d, 'puma560-status')
                        and _text(d, 'puma560-status'), 60, "the servo's verdict on the page")
        print('page:', verdict)
    finally:
        if d is not None:
            d.quit()
        nodes.stop()


@browser
def test_replay_slider_in_a_browser(tmp_path):
    from selenium.webdriver.common.action_chains import ActionChains

    rec = write_recording(tmp_path / 'demo.mcap')
    port = _free_port()
    log = open(tmp_path / 'viewer.log', 'w')
    viewer = subprocess.Popen([sys.executable, '-m', 'puma560_control.viewer', '--play',
                               str(rec), '--port', str(port)], stdout=log,
                              stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)
    d = None
    try:
        _wait(lambda: b'replay of' in (tmp_path / 'viewer.log').read_bytes(), 120,
              'the viewer prints its URL')  # fmt: skip
        d = _driver()
        d.get(f'http://127.0.0.1:{port}')
        _wait(lambda: d.find_elements('id', 'puma560-replay-time'), PAGE_TIMEOUT_S,
              'the replay controls')  # fmt: skip
        _close_notifications(d)

        def shown_t():
            el = d.find_elements('id', 'puma560-replay-time')
            return float(el[0].get_attribute('data-t')) if el else None

        assert shown_t() == pytest.approx(0.0)
        before = _scene_pixels(_screenshot(d))
        track = d.find_element('css selector', '.mantine-Slider-track')
        width = track.size['width']
        ActionChains(d).move_to_element_with_offset(track, int(0.25 * width), 0).click().perform()
        t = _wait(lambda: (v := shown_t()) is not None and v > 0.5 and v, 60,
                  'the replay at the scrubbed time')
        assert t == pytest.approx(0.75 * REPLAY_S, abs=0.15 * REPLAY_S)
        text = _text(d, 'puma560-replay-time')
        q_shown = np.array([float(x) for x in text.split('q [deg]')[1].split()])
        np.testing.assert_allclose(q_shown, np.rad2deg(_q_at(t)), atol=0.06)  # printed to 0.1
        time.sleep(2.0)
        after = _scene_pixels(_screenshot(d))
        assert np.count_nonzero(np.abs(after - before).sum(axis=2) > 60) > 500  # the arm moved
    finally:
        if d is not None:
            d.quit()
        if viewer.poll() is None:
            os.killpg(viewer.pid, 2)
            try:
                viewer.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(viewer.pid, 9)
                viewer.wait()
        log.close()
