"""
The viewer's page (viser: the scene and the GUI built here, a bundled web client), ROS-free:
whoever owns it (:mod:`.ros` live, :mod:`.cli` for a replay) feeds it measurements and calls
:meth:`ViewerScene.draw` at the drawing rate; the user's actions leave through the callbacks.

Scene (world = ``base_link``, Z up): the arm from the URDF, the servo's reference as a
translucent ghost, the wrist centre's trail of the last ``trail_s`` seconds, the active
target (axes) and, live, a transform gizmo on the tool frame. GUI: a status line (bad
description, rejected targets, replay errors), the loops' health, the last 5 s of tracking
error per joint [deg] and commanded torque as a fraction of Table 7's maximum, and the
controls (live: joint sliders, send, hold, :mod:`.controls`; replay: time slider,
play/pause).
"""

from __future__ import annotations

import html
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from puma560_control.tools.viewer.controls import LiveControls, wxyz_to_xyzw, xyzw_to_wxyz
from puma560_control.tools.viewer.model import (
    HealthTable,
    TimeWindow,
    camera_framing,
    joint_limits,
    parse_description,
)
from puma560_control.wire.contract import JOINT_NAMES
from puma560_dynamics.parameters import MAX_TORQUE
from puma560_dynamics.rotations import quat_from_matrix
from puma560_dynamics.tool_kinematics import ToolKinematics

__all__ = ['ViewerScene', 'PLOT_SPAN_S', 'xyzw_to_wxyz', 'wxyz_to_xyzw', 'orientation_setter']

PLOT_SPAN_S = 5.0  # the plots' window [s]
COLORS = ('#e6194b', '#3cb44b', '#4363d8', '#f58231', '#911eb4', '#42d4f4')
GHOST_RGBA = (0.25, 0.55, 1.0, 0.35)
GIZMO_PERIOD_S = 0.1  # the gizmo follows the moving tool frame at <= 10 Hz


def _series(name: str) -> list[dict]:
    return [{'label': 't [s]'}] + [
        {'label': f'{name}{k + 1}', 'stroke': c, 'width': 1.5} for k, c in enumerate(COLORS)]


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    return xyzw_to_wxyz(quat_from_matrix(R))


def _qmul(a, b) -> tuple[float, float, float, float]:
    """Hamilton product of quaternions w x y z (floats: numpy costs more on 4 numbers)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def orientation_setter(handle) -> Callable:
    """
    ``set(wxyz)``: ``handle.wxyz = wxyz`` for a scene node of the pinned viser (1.1) by its
    own message, without the public setter's per-assignment cast and ``np.allclose`` (0.1 ms
    each, seven times the message itself; the arm sends twelve per draw, the caller has
    checked the change already). Any other handle (another viser, a test's stand-in): the
    public setter. A removed node is left alone, as the public setter refuses it.
    """
    impl = getattr(handle, '_impl', None)
    queue = getattr(getattr(impl, 'api', None), '_queue_scene_message', None)
    try:
        from viser._messages import SetOrientationMessage
    except ImportError:
        SetOrientationMessage = None
    if queue is None or SetOrientationMessage is None or not hasattr(impl, 'removed'):

        def public(wxyz) -> None:
            handle.wxyz = wxyz

        return public
    current, name = impl.wxyz, impl.name

    def direct(wxyz) -> None:
        if not impl.removed:
            current[:] = wxyz
            queue(SetOrientationMessage(name, wxyz))

    direct.direct = True
    return direct


def _one_color(mesh) -> tuple[float, float, float, float] | None:
    """The mesh's colour (r, g, b, a in 0..1) if it has one colour throughout (a URDF
    visual's ``<material>``), else None."""
    visual = getattr(mesh, 'visual', None)
    if getattr(visual, 'kind', None) not in ('face', 'vertex'):
        return None
    colors = visual.face_colors if visual.kind == 'face' else visual.vertex_colors
    colors = np.asarray(colors)
    if colors.size == 0 or not (colors == colors[0]).all():
        return None
    return tuple(float(c) / 255.0 for c in colors[0])


class ArmModel:
    """
    One arm drawn from a parsed URDF (yourdfpy, :func:`model.parse_description`) under the
    scene node ``root``: a frame per link nested along the chain, the visual meshes in them
    (their own colours, or ``rgba`` for all). A mesh of one colour (every URDF primitive
    with a ``<material>``) goes to the page as vertices and faces, flat shaded as the glTF
    it replaces: the browser draws it in the frame that builds it, where a glTF is parsed
    asynchronously and its own shader compiled first (~1 s later on a software renderer);
    any other mesh as glTF. :meth:`show` poses it: a revolute or
    continuous joint's frame is its origin rotated about its axis, so a configuration moves
    only the six joint frames' orientations (viser's URDF helper recomputes and resends
    every frame's full pose through the URDF's scene graph, ten times the cost).
    """

    def __init__(self, server, urdf, root: str, rgba=None):
        scene = server.scene
        self.root = scene.add_frame(root, show_axes=False)
        paths = {urdf.base_link: root}
        pending = list(urdf.robot.joints)
        self._joints = []  # (index in joint_names, orientation setter, origin wxyz, axis)
        names = list(JOINT_NAMES)
        while pending:
            joint = next((j for j in pending if j.parent in paths), None)
            if joint is None:
                break  # links not attached to the base: not drawn
            pending.remove(joint)
            path = paths[joint.child] = f'{paths[joint.parent]}/{joint.child}'
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin)
            q0 = _quat_wxyz(origin[:3, :3])
            handle = scene.add_frame(path, show_axes=False, position=tuple(origin[:3, 3]),
                                     wxyz=tuple(q0))  # fmt: skip
            if joint.type in ('revolute', 'continuous') and joint.name in names:
                axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0, 0), float)
                self._joints.append((names.index(joint.name), orientation_setter(handle),
                                     tuple(float(x) for x in q0),
                                     tuple(float(x) for x in axis / np.linalg.norm(axis))))
        graph = urdf.scene.graph
        self._meshes = []
        for geom, mesh in urdf.scene.geometry.items():
            link = graph.transforms.parents[geom]
            if link not in paths:
                continue
            m = mesh.copy()
            m.apply_transform(urdf.get_transform(geom, link))
            name = f'{paths[link]}/{geom}'
            color = rgba if rgba is not None else _one_color(m)
            if color is None:  # textured, or colours per face: glTF keeps them
                self._meshes.append(scene.add_mesh_trimesh(name, m))
            else:
                self._meshes.append(scene.add_mesh_simple(
                    name, m.vertices, m.faces, color=tuple(color[:3]),
                    opacity=None if color[3] >= 1.0 else float(color[3]),
                    flat_shading=rgba is None))  # fmt: skip
        self._last = None

    def show(self, q, resolution: float = 1e-4) -> bool:
        """Pose the arm at q (6,) [rad]; nothing is sent unless a joint moved by more than
        ``resolution`` [rad] since the last pose sent (0.1 mm at the PUMA's reach: an arm at
        rest costs the page nothing). True if sent."""
        q = [float(x) for x in q]
        last = self._last
        if last is not None and max(abs(a - b) for a, b in zip(q, last, strict=True)) <= resolution:
            return False
        self._last = q
        # only the joints that moved (viser checks and queues each assignment: ~0.1 ms)
        for k, set_wxyz, q0, axis in self._joints:
            if last is None or abs(q[k] - last[k]) > resolution:
                h = 0.5 * q[k]
                set_wxyz(_qmul(q0, (math.cos(h), *(math.sin(h) * a for a in axis))))
        return True

    @property
    def visible(self) -> bool:
        return bool(self.root.visible)

    @visible.setter
    def visible(self, v: bool) -> None:
        self.root.visible = bool(v)

    def remove(self) -> None:
        self.root.remove()


class ViewerScene:
    """
    The page on ``server`` (a viser.ViserServer). ``mode``: 'live' (gizmo, sliders, hold)
    or 'replay' (time slider, play/pause). Callbacks (live): ``on_target(position (3,) [m],
    orientation (4,) x y z w)`` once per gizmo release, in base_link; ``on_joint_goal(q (6,)
    [rad], duration [s])``; ``on_hold()``. ``tool``: the tool offset T_6t (4, 4), as the
    servo's ``tool_offset``.

    Thread-safe: the ``set_*``/``add_*`` methods store, :meth:`draw` pushes to the page.
    """

    def __init__(self, server, mode: str = 'live', tool=None, trail_s: float = 5.0,
                 on_target: Callable | None = None, on_joint_goal: Callable | None = None,
                 on_hold: Callable | None = None):  # fmt: skip
        if mode not in ('live', 'replay'):
            raise ValueError(f"mode must be 'live' or 'replay', got {mode!r}")
        self.server, self.mode = server, mode
        self.kin = ToolKinematics(tool=tool)
        self.on_target, self.on_joint_goal, self.on_hold = on_target, on_joint_goal, on_hold
        self._lock = threading.Lock()
        self._q = self._q_ref = None
        self._q_t = 0.0
        self._q_new = self._ref_new = False
        self._target = None
        self._target_new = False
        self.trail = TimeWindow(3, trail_s, 0.04)
        self.errors = TimeWindow(6, PLOT_SPAN_S, 0.02)
        self.torques = TimeWindow(6, PLOT_SPAN_S, 0.02)
        self.health = HealthTable()
        self._plots_due = self._gizmo_due = 0.0
        self._gizmo_q = None  # a measured q the gizmo has not been moved to yet
        self._plotted_t = self._plotted_tau = None
        self._trail_t = None
        self.arm = self.ghost = None
        self.urdf = None
        self.description_error: str | None = None
        self.published_targets = 0
        self.draws = 0
        self.first_state_drawn_at: float | None = None
        self._build()

    # -- building ---------------------------------------------------------------------
    def _build(self) -> None:
        s, gui = self.server.scene, self.server.gui
        s.set_up_direction('+z')
        s.add_grid('/grid', width=2.0, height=2.0, cell_size=0.1, position=(0.0, 0.0, -0.67))
        s.add_frame('/base_link', axes_length=0.15, axes_radius=0.006)
        self._trail = None
        self._target_frame = s.add_frame('/target', axes_length=0.12, axes_radius=0.008,
                                         visible=False)  # fmt: skip
        self.arm_label = ''  # what arm is drawn, in the status line's data-arm (for scripts)
        self.status = gui.add_html(self._status_html('waiting for robot_description' if
                                   self.mode == 'live' else 'loading'), order=0)  # fmt: skip
        with gui.add_folder('Loop health', order=1):
            self.health_html = gui.add_html(self.health.html(time.monotonic()))
        with gui.add_folder('Last 5 s', order=2):
            empty = tuple(np.zeros(1) for _ in range(7))
            self.error_plot = gui.add_uplot(
                empty, tuple(_series('e')), title='tracking error q_ref - q [deg]',
                scales={'x': {'time': False}}, aspect=2.0)  # fmt: skip
            lim = (np.zeros(1),) * 9
            self.torque_plot = gui.add_uplot(
                lim, (*_series('tau'), {'label': '+max', 'stroke': '#888', 'dash': [4, 4]},
                      {'label': '-max', 'stroke': '#888', 'dash': [4, 4]}),
                title='commanded torque / Table 7 max',
                scales={'x': {'time': False}, 'y': {'range': [-1.1, 1.1]}}, aspect=2.0)
        with gui.add_folder('View', order=4):
            self.show_arm = gui.add_checkbox('arm', True)
            self.show_ghost = gui.add_checkbox('reference ghost', True)
            self.show_trail = gui.add_checkbox('wrist trail', True)
            for cb in (self.show_arm, self.show_ghost, self.show_trail):
                cb.on_update(lambda _e: self._apply_visibility())
        # live: the gizmo and the joint-goal panel (:class:`.controls.LiveControls`)
        self.controls = LiveControls(self) if self.mode == 'live' else None
        self.gizmo = self.controls.gizmo if self.controls is not None else None
        self.time_slider = self.play = None

    def add_replay_controls(self, duration: float, on_time: Callable[[float], None]):
        """The replay's time slider (0 .. duration [s]) and play/pause; ``on_time(t)`` when
        the slider moves (by the user or by playing)."""
        gui = self.server.gui
        with gui.add_folder('Replay', order=0.5):
            self.time_slider = gui.add_slider('time [s]', 0.0, max(duration, 1e-3), 0.01, 0.0)
            self.play = gui.add_button('play')
            self.time_text = gui.add_html('<span id="puma560-replay-time">t = 0.000 s</span>')
        self.time_slider.on_update(lambda _e: on_time(float(self.time_slider.value)))
        return self.time_slider, self.play

    # -- the page's text --------------------------------------------------------------
    def _status_html(self, text: str, kind: str = 'info') -> str:
        """The status line; its ``data-arm`` says which arm is drawn (empty before the first),
        whatever the line says now, so a script can tell when the page has the arm."""
        color = {'info': '#444', 'ok': '#1a7f37', 'error': '#cf222e'}[kind]
        return (f'<div id="puma560-status" data-kind="{kind}" '
                f'data-arm="{html.escape(self.arm_label)}" style="color:{color};'
                f'font-size:0.85em">{html.escape(text)}</div>')  # fmt: skip

    def message(self, text: str, kind: str = 'info') -> None:
        """The status line at the top of the panel: 'info', 'ok' or 'error'."""
        self.status_text = text
        self.status.content = self._status_html(text, kind)

    # -- the arm ------------------------------------------------------------------------
    def set_description(self, xml: str) -> str | None:
        """Build the arm and its ghost from a URDF text; on a bad one, say so on the page
        and keep the last arm. Returns the error text or None."""
        try:
            urdf = parse_description(xml)
        except ValueError as exc:
            self.description_error = str(exc)
            kept = 'keeping the last arm' if self.arm is not None else 'no arm to show'
            self.message(f'{exc} ({kept})', 'error')
            return str(exc)
        with self._lock:
            for old in (self.arm, self.ghost):
                if old is not None:
                    old.remove()
            self.urdf = urdf
            self.arm = ArmModel(self.server, urdf, '/arm')
            self.ghost = ArmModel(self.server, urdf, '/ghost', GHOST_RGBA)
            self._limits = joint_limits(urdf)
            self._q_new = self._ref_new = True
        self.description_error = None
        if self.controls is not None:
            self.controls.set_limits(self._limits)
        self._frame_camera(urdf)
        self._apply_visibility()
        self.arm_label = f'robot_description, {len(urdf.link_map)} links'
        self.message(f'arm from robot_description ({len(urdf.link_map)} links)', 'ok')
        return None

    def _frame_camera(self, urdf) -> None:
        urdf.update_cfg(np.zeros(len(urdf.actuated_joint_names)))
        bounds = np.asarray(urdf.scene.bounds, dtype=float)
        pos, look = camera_framing(bounds)
        cam = self.server.initial_camera
        cam.position, cam.look_at = tuple(pos), tuple(look)
        for client in self.server.get_clients().values():
            client.camera.position, client.camera.look_at = tuple(pos), tuple(look)

    def _apply_visibility(self) -> None:
        if self.arm is not None:
            self.arm.visible = bool(self.show_arm.value)
        if self.ghost is not None:
            self.ghost.visible = bool(self.show_ghost.value) and self._q_ref is not None
        if self._trail is not None:
            self._trail.visible = bool(self.show_trail.value)

    # -- measurements in ------------------------------------------------------------------
    def set_state(self, q, t: float) -> None:
        """The measured joint angles q (6,) [rad] at t [s]."""
        with self._lock:
            self._q = np.array(q, dtype=float)
            self._q_t = float(t)
            self._q_new = True

    def set_reference(self, q_ref) -> None:
        with self._lock:
            first = self._q_ref is None
            self._q_ref = np.array(q_ref, dtype=float)
            self._ref_new = True
        if first:
            self._apply_visibility()

    def add_observation(self, t: float, error, torque) -> None:
        """The servo's ~/error at t [s]: e = q_ref - q (6,) [rad], commanded torque (6,)
        [N m] (Table 7's maximum scales it)."""
        with self._lock:
            self.errors.add(t, np.rad2deg(error))
            self.torques.add(t, np.asarray(torque, dtype=float) / MAX_TORQUE)

    def set_history(self, t_obs, error, torque, t_states, q_states) -> None:
        """Replace the plots' and the trail's history (a replay's window): observations at
        t_obs (N,) [s] with error (N, 6) [rad] and torque (N, 6) [N m]; states q_states
        (M, 6) [rad] at t_states (M,) (the trail)."""
        wc = self.kin.wrist_centre(np.asarray(q_states, float)) if len(q_states) else ()
        with self._lock:
            self.errors.clear()
            self.torques.clear()
            self.trail.clear()
            for t, e, tau in zip(t_obs, error, torque, strict=True):
                self.errors.add(t, np.rad2deg(e))
                self.torques.add(t, tau / MAX_TORQUE)
            for t, p in zip(t_states, wc, strict=True):
                self.trail.add(t, p)
            self._plots_due = 0.0

    def clear_history(self) -> None:
        with self._lock:
            self.errors.clear()
            self.torques.clear()
            self.trail.clear()

    def set_target(self, position, orientation_xyzw) -> None:
        with self._lock:
            self._target = (np.array(position, dtype=float), np.array(orientation_xyzw))
            self._target_new = True

    def set_health(self, name: str, level: int, message: str, values: dict, t: float) -> None:
        with self._lock:
            self.health.update(name, level, message, values, t)

    # -- drawing --------------------------------------------------------------------------
    def draw(self, now: float | None = None, plots_period_s: float = 0.5) -> None:
        """Push what changed since the last call to the page (call at <= 60 Hz); the plots,
        the trail and the health panel every ``plots_period_s`` (2 Hz: a browser on a
        software renderer redraws the panel for each update)."""
        now = time.monotonic() if now is None else now
        with self._lock:
            q = self._q if self._q_new else None
            ref = self._q_ref if self._ref_new else None
            target = self._target if self._target_new else None
            self._q_new = self._ref_new = self._target_new = False
            q_t = self._q_t
            arm, ghost = self.arm, self.ghost
        with self.server.atomic():  # one wake-up of the server's loop per draw
            self._push(now, q, ref, target, q_t, arm, ghost, plots_period_s)

    def _push(self, now, q, ref, target, q_t, arm, ghost, plots_period_s) -> None:
        if arm is not None and q is not None:
            if arm.show(q):
                with self._lock:
                    self.trail.add(q_t, self.kin.wrist_centre(q))
            self._gizmo_q = q
            if self.first_state_drawn_at is None:
                self.first_state_drawn_at = now
        if self.controls is not None and self._gizmo_q is not None and now >= self._gizmo_due:
            # the gizmo on the tool frame: forward kinematics and two assignments, at most
            # every GIZMO_PERIOD_S while the arm moves (the last pose always follows)
            self.controls.follow(self._gizmo_q)
            self._gizmo_q, self._gizmo_due = None, now + GIZMO_PERIOD_S
        if ghost is not None and ref is not None:
            ghost.show(ref)
        if target is not None:
            self._target_frame.position = tuple(target[0])
            self._target_frame.wxyz = tuple(xyzw_to_wxyz(target[1]))
            self._target_frame.visible = True
        self.draws += 1
        if now >= self._plots_due:
            self._plots_due = now + plots_period_s
            self._draw_slow(now, q_t)

    def _draw_slow(self, now: float, t_end: float) -> None:
        with self._lock:
            te, e = self.errors.arrays()
            tt, tau = self.torques.arrays()
            tp, p = self.trail.arrays()
            health = self.health.html(now)
        if health != self.health_html.content:
            self.health_html.content = health
        if te.size and te[-1] != self._plotted_t:
            self._plotted_t = te[-1]
            self.error_plot.data = (te - t_end, *e.T)
        if tt.size and tt[-1] != self._plotted_tau:
            self._plotted_tau = tt[-1]
            one = np.ones(tt.size)
            self.torque_plot.data = (tt - t_end, *tau.T, one, -one)
        if p.shape[0] >= 2 and tp[-1] != self._trail_t:
            self._trail_t = tp[-1]
            seg = np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)
            age = np.clip((t_end - tp[1:]) / self.trail.span, 0.0, 1.0)
            c = (np.array([255, 120, 0]) * (1 - age[:, None]) + 200 * age[:, None])
            colors = np.repeat(c[:, None, :], 2, axis=1).astype(np.uint8)
            if self._trail is None:
                self._trail = self.server.scene.add_line_segments(
                    '/trail', seg, colors, line_width=3.0)
                self._apply_visibility()
            else:
                self._trail.points, self._trail.colors = seg, colors

    # -- controls ---------------------------------------------------------------------------
    def measured(self) -> np.ndarray | None:
        """The last measured q (6,) [rad], or None."""
        with self._lock:
            return None if self._q is None else self._q.copy()

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The tool frame's pose at the last measured q: position (3,) [m], x y z w (4,)."""
        with self._lock:
            q = None if self._q is None else self._q.copy()
        if q is None:
            return None
        T = self.kin.fk(q)
        return T[:3, 3].copy(), quat_from_matrix(T[:3, :3])

    def _on_gizmo(self, event) -> None:
        """The gizmo's update (:meth:`.controls.LiveControls.on_gizmo`)."""
        self.controls.on_gizmo(event)
