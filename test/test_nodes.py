"""
Node-level tests (rclpy, private Context, parameter_overrides): the shipped configuration,
parameter validation, the dynamics_terms message, and what the nodes publish.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from puma560_control.composition.harness import LockstepLoop
from puma560_control.nodes import arm_sim, dynamics_node, servo_node
from puma560_control.wire.terms_msg import pack_terms, unpack_terms
from puma560_dynamics import ExplicitModel

CONFIG = yaml.safe_load((Path(__file__).resolve().parents[1] / 'config' / 'puma560.yaml')
                        .read_text())  # fmt: skip
NODES = {'arm_sim': arm_sim.ArmSim, 'dynamics_node': dynamics_node.DynamicsNode,
         'servo_node': servo_node.ServoNode}  # fmt: skip
DECLARED = {'arm_sim': arm_sim.PARAMS, 'dynamics_node': dynamics_node.PARAMS,
            'servo_node': servo_node.PARAMS}  # fmt: skip


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('name', NODES)
def test_config_lists_every_declared_parameter(name):
    assert set(CONFIG[name]['ros__parameters']) == {p.name for p in DECLARED[name]}


@pytest.mark.parametrize('name', NODES)
def test_nodes_start_with_the_shipped_config(context, name):
    values = CONFIG[name]['ros__parameters']
    node = NODES[name](context=context,
                       parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
    try:
        for p in DECLARED[name]:
            assert node.describe_parameter(p.name).description == p.description
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name, key, value, reason', [
    ('servo_node', 'rate_hz', -1.0, 'must be > 0'),
    ('servo_node', 'natural_frequency', [10.0] * 5,
     r'needs 6 values, has 5, got \[10\.0, 10\.0, 10\.0, 10\.0, 10\.0\]$'),  # the value once
    ('servo_node', 'dac_bits', 1, r'must be an integer >= 2 \(a sign bit and at least one '
     r'magnitude bit\), got 1$'),  # refused here, not later by the D/A
    ('servo_node', 'damping', [1.0, 1.0, 1.0, 1.0, 1.0, -1.0], 'must be > 0'),
    ('servo_node', 'mode', 'fast', 'must be one of'),
    ('servo_node', 'max_torque', 'lots', 'expected a list of numbers'),
    ('dynamics_node', 'variant', 'quick', 'must be one of'),
    ('dynamics_node', 'rate_hz', 0.0, 'must be > 0'),
    ('arm_sim', 'publish_rate_hz', 'fast', 'expected a number'),
    ('arm_sim', 'viscous_friction', [1.0] * 7, 'needs 6 values'),
    ('arm_sim', 'payload_mass', -2.0, 'must be >= 0'),
    ('arm_sim', 'plant', 'bullet', r"must be one of \('explicit', 'mujoco'\)"),
    ('servo_node', 'cartesian_tracking', 'fast', 'must be one of'),
    ('servo_node', 'tool_offset', [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 2.0], 'tool_offset quaternion'),
    ('servo_node', 'tool_offset', [0.0] * 6, 'tool_offset must have 7 values, got 6$'),
    ('servo_node', 'cartesian_max_velocity', 0.0, 'must be > 0'),
    ('servo_node', 'singularity_reject', [0.1, 0.1], 'needs 3 values'),
    ('servo_node', 'target_frames', [''], 'needs at least one non-empty name'),
    ('servo_node', 'target_frames', ['base_link', 'world'],
     r"only 'base_link' \(frame 0 of Table A1\), got \['world'\]: target poses are not "
     'transformed'),
    ('servo_node', 'max_replans', -1, 'must be >= 0'),
    ('dynamics_node', 'damping_onset', [0.17, 0.0, 0.1], 'must be > 0'),
    ('dynamics_node', 'max_damping', -0.1, 'must be >= 0'),
    ('dynamics_node', 'tool_offset', [0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0], 'tool_offset quat'),
])  # fmt: skip
def test_bad_parameters_are_named(context, name, key, value, reason):
    with pytest.raises(ValueError, match=rf'{name}\.{key}: {reason}'):
        NODES[name](context=context, parameter_overrides=[Parameter(key, value=value)])


def test_terms_message_round_trip():
    m = ExplicitModel()
    q = np.array([0.1, -0.4, 0.7, 0.2, -0.3, 0.5])
    A, B, C, g = m.terms(q)
    t = unpack_terms(pack_terms(A, B, C, g, q, 12.345))
    assert t.stamp == 12.345
    for got, want in ((t.A, A), (t.B, B), (t.C, C), (t.g, g), (t.q, q)):
        np.testing.assert_array_equal(got, want)


def test_terms_wire_is_the_message_pack_terms_builds():
    """dynamics_node publishes dynamics_terms serialized once (LabelledArrayWire) with
    terms_data: the same message as pack_terms, so unpack_terms reads it unchanged."""
    from rclpy.serialization import deserialize_message, serialize_message

    from puma560_control.wire.contract import BLOCKS, LabelledArrayWire, terms_data

    m = ExplicitModel()
    q = np.array([0.1, -0.4, 0.7, 0.2, -0.3, 0.5])
    A, B, C, g = m.terms(q)
    raw = LabelledArrayWire(BLOCKS).encode(terms_data(A, B, C, g, q, 12.345))
    got = deserialize_message(raw, Float64MultiArray)
    want = deserialize_message(serialize_message(pack_terms(A, B, C, g, q, 12.345)),
                               Float64MultiArray)  # fmt: skip
    assert got.layout == want.layout
    np.testing.assert_array_equal(got.data, want.data)
    t = unpack_terms(got)
    for a, b in ((t.A, A), (t.B, B), (t.C, C), (t.g, g), (t.q, q)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('state_qos, depth', [('best_effort', 1), ('reliable', 10)])
def test_terms_are_subscribed_reliable_whatever_state_qos_says(context, state_qos, depth):
    """dynamics_terms (the task blocks ride in it): reliable (as the contract, README and
    STYLE say), depth 1 in real time and 10 in lockstep; joint_states as state_qos says. The
    publisher (dynamics_node, STREAM_PUB_QOS) is reliable, so both match."""
    from rclpy.qos import ReliabilityPolicy

    from puma560_control.wire.contract import STREAM_PUB_QOS

    servo = servo_node.ServoNode(context=context, parameter_overrides=[
        Parameter('state_qos', value=state_qos),
        Parameter('task_terms_on_demand', value=False)])  # fmt: skip
    try:
        sub = servo.terms_sub
        assert sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        assert sub.qos_profile.depth == depth
        want = (ReliabilityPolicy.BEST_EFFORT if state_qos == 'best_effort'
                else ReliabilityPolicy.RELIABLE)  # fmt: skip
        assert servo.state_sub.qos_profile.reliability == want
        assert STREAM_PUB_QOS.reliability == ReliabilityPolicy.RELIABLE
    finally:
        servo.destroy_node()


def test_one_set_of_names():
    """wire.names is the one home of the names in puma560_control (everyone imports it);
    the URDF writer below the package names the same joints and frame 0."""
    from puma560_control.servo import cartesian_trajectory
    from puma560_control.sim import cartesian_loop
    from puma560_control.tools import identify_core
    from puma560_control.wire import contract, names
    from puma560_dynamics import urdf

    assert names.JOINT_NAMES == urdf.JOINT_NAMES and names.BASE_FRAME == urdf.LINK_NAMES[0]
    for module in (contract, cartesian_loop, identify_core):
        assert module.JOINT_NAMES is names.JOINT_NAMES, module.__name__
    for module in (contract, cartesian_trajectory):
        assert module.BASE_FRAME is names.BASE_FRAME, module.__name__


@pytest.mark.parametrize('module', ['tools.send_goal', 'tools.record', 'wire.contract'])
def test_command_line_tools_do_not_import_the_models(module):
    """The contract and the tools on it stay light: no numba, no puma560_dynamics at import
    (the models cost ~0.6 s to import; send_goal needs them only for --pose)."""
    code = (f'import sys, puma560_control.{module}; '
            "print(sorted(m for m in ('numba', 'puma560_dynamics') if m in sys.modules))")
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=60, cwd=Path(__file__).resolve().parents[1])  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == '[]', r.stdout


def _corrupt(change):
    m = ExplicitModel()
    q = np.zeros(6)
    A, B, C, g = m.terms(q)
    args = {'A': A.copy(), 'B': B, 'C': C, 'g': g.copy(), 'q': q}
    change(args)
    return pack_terms(args['A'], args['B'], args['C'], args['g'], args['q'], 1.0)


@pytest.mark.parametrize('change, reason', [
    (lambda a: a['A'].__setitem__((0, 1), a['A'][0, 1] + 0.1), 'not symmetric'),
    (lambda a: a['A'].__setitem__((2, 2), -5.0), 'not positive definite'),
    (lambda a: a['g'].__setitem__(3, np.nan), 'g contains NaN'),
])  # fmt: skip
def test_terms_message_rejects_bad_contents(change, reason):
    with pytest.raises(ValueError, match=reason):
        unpack_terms(_corrupt(change))


def test_terms_message_rejects_bad_layout():
    msg = _corrupt(lambda a: None)
    msg.layout.dim[2].label = 'M'
    with pytest.raises(ValueError, match='unexpected layout'):
        unpack_terms(msg)
    short = Float64MultiArray(layout=_corrupt(lambda a: None).layout, data=[0.0] * 10)
    with pytest.raises(ValueError, match='expected 175 or 429 values'):
        unpack_terms(short)


def test_dynamics_node_publishes_the_model_at_the_measured_state():
    with LockstepLoop() as loop:
        loop.run_until(0.05)
        t = loop.servo.core.terms
        assert t is not None
        assert t.stamp <= loop.time
        A, B, C, g = ExplicitModel('full', 'table_a3').terms(t.q)
        for got, want in ((t.A, A), (t.B, B), (t.C, C), (t.g, g)):
            np.testing.assert_array_equal(got, want)
        # 250 Hz on a 1000 Hz state stream: every fourth state
        assert loop.dynamics.published == pytest.approx(loop.time * 250, abs=2)


def test_arm_sim_refuses_a_model_mujoco_refuses(context, tmp_path, monkeypatch):
    """A plant MuJoCo cannot load (a perturbation 50x the tolerances leaves link 5 with a
    negative moment): the node does not start, and the error names arm_sim.plant, the
    model and MuJoCo's reason. The explicit plant of the same parameters starts."""
    monkeypatch.chdir(tmp_path)  # MuJoCo may write MUJOCO_LOG.TXT into the working directory
    bad = {'perturbation_seed': 4, 'perturbation_scale': 50.0}
    with pytest.raises(ValueError, match=r'(?s)arm_sim\.plant = mujoco: MuJoCo refuses the plant '
                                         r"model: .*mass and inertia.*'link_5'"):
        arm_sim.ArmSim(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in {**bad, 'plant': 'mujoco'}.items()])  # fmt: skip
    node = arm_sim.ArmSim(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in bad.items()])  # fmt: skip
    node.destroy_node()


@pytest.mark.parametrize('plant', ['explicit', 'mujoco'])
def test_a_late_subscriber_receives_the_plants_robot_description(context, plant):
    """arm_sim latches the URDF of its own plant on robot_description: a subscriber created
    after the publish (transient local, as robot_state_publisher's) still gets it, and it is
    the URDF of the perturbed, loaded parameters the arm simulates (for MuJoCo: made
    consistent, so link 1 has its 5.9 kg; the payload body folded into link 6)."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    from puma560_control.sim.plant import plant_parameters
    from puma560_control.wire.contract import LATCHED_QOS, ROBOT_DESCRIPTION
    from puma560_dynamics.parameters import make_consistent

    overrides = {'clock_mode': 'lockstep', 'perturbation_seed': 3, 'payload_mass': 1.5,
                 'plant': plant}
    arm = arm_sim.ArmSim(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])  # fmt: skip
    late = rclpy.create_node('late_viewer', context=context)
    got = []
    try:
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(arm)
        ex.add_node(late)
        for _ in range(20):  # the publish happened in the constructor, before this existed
            ex.spin_once(timeout_sec=0.01)
        late.create_subscription(String, ROBOT_DESCRIPTION, got.append, LATCHED_QOS)
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        ex.shutdown()
    finally:
        late.destroy_node()
        arm.destroy_node()
    assert len(got) == 1
    xml = got[0].data
    assert 'perturbation seed 3' in xml and 'payload 1.5 kg' in xml
    import pinocchio as pin

    model = pin.buildModelFromXML(xml)
    masses = [model.inertias[i].mass for i in range(1, model.njoints)]
    expected = plant_parameters(3, 1.0, 1.5, 0.05)
    if plant == 'mujoco':
        expected = make_consistent(plant_parameters(3, 1.0)).with_payload(1.5, r_z=0.05)
        assert expected.masses()[0] > 5.0  # link 1's consistent mass
    np.testing.assert_allclose(masses, expected.masses(), rtol=0,
                               atol=1e-12)  # the plant's own (perturbed, loaded) arm


def test_constants_from_a_file_and_bad_ones_named(context, tmp_path):
    """``constants`` takes a constants file (identification's YAML) beside the two named
    sets; a missing or malformed file is a bad parameter naming the reason."""
    from puma560_dynamics import lumped_constants
    from puma560_dynamics.identification import save_constants

    k = lumped_constants(arm_sim.plant_parameters(2, 1.0, 0.0, 0.0))
    path = tmp_path / 'identified.yaml'
    save_constants(path, k, {'source': 'test'})
    for cls in (dynamics_node.DynamicsNode, servo_node.ServoNode):
        node = cls(context=context, parameter_overrides=[Parameter('constants',
                                                                   value=str(path))])
        try:
            model = node.model if cls is dynamics_node.DynamicsNode else node.core.model
            np.testing.assert_array_equal(np.array(model.k), np.array(k))
        finally:
            node.destroy_node()
    bad = tmp_path / 'bad.yaml'
    bad.write_text('constants: {I1: 1.0}\n')
    # the servo's start-up reads a file once (its check, its ModelSource, its model)
    from puma560_control.servo import model_source

    reads = []
    real = model_source.load_constants
    once = tmp_path / 'once.yaml'
    save_constants(once, k, {'source': 'test'})
    model_source.load_constants = lambda path: reads.append(path) or real(path)
    try:
        servo_node.ServoNode(context=context, parameter_overrides=[
            Parameter('constants', value=str(once))]).destroy_node()  # fmt: skip
    finally:
        model_source.load_constants = real
    assert reads == [str(once.resolve())]
    for value, reason in ((str(tmp_path / 'none.yaml'), 'no constants file'),
                          (str(bad), '')):  # fmt: skip
        with pytest.raises(ValueError, match=rf'dynamics_node\.constants: .*{reason}'):
            dynamics_node.DynamicsNode(context=context,
                                       parameter_overrides=[Parameter('constants', value=value)])


def test_payload_announced_at_run_time_reaches_both_models():
    """A payload on ``payload`` (geometry_msgs/Inertia, latched) is added to the start-up
    constants in dynamics_node and the servo (exactly payload_constants of Table A3); one
    the model cannot represent (centre off the z6 axis) is rejected with its reason and
    changes nothing; mass 0 restores the start-up model."""
    from geometry_msgs.msg import Inertia, Vector3

    from puma560_control.wire.contract import LATCHED_QOS, PAYLOAD
    from puma560_dynamics import table_a3_constants
    from puma560_dynamics.identification import payload_constants

    with LockstepLoop(servo={'state_timeout_s': 10.0}) as loop:
        pub = loop.client.create_publisher(Inertia, PAYLOAD, LATCHED_QOS)  # as identify does
        loop.run_until(0.01)
        want = np.array(payload_constants(table_a3_constants(), 2.0, 0.05))
        pub.publish(Inertia(m=2.0, com=Vector3(z=0.05)))
        loop.spin_until(lambda: np.array_equal(np.array(loop.dynamics.model.k), want)
                        and np.array_equal(np.array(loop.servo.core.model.k), want), 10.0)
        pub.publish(Inertia(m=1.0, com=Vector3(x=0.01, z=0.05)))
        loop.spin_until(lambda: loop.servo.core.rejections.total('payload') == 1
                        and loop.dynamics.rejections.total('payload') == 1, 10.0)
        assert 'on the z6 axis' in loop.servo.core.rejections.last_reason['payload']
        np.testing.assert_array_equal(np.array(loop.dynamics.model.k), want)
        loop.run_until(loop.time + 0.05)  # the loop ran on with the new terms
        t = loop.servo.core.terms
        np.testing.assert_array_equal(t.g, ExplicitModel('full', payload_constants(
            table_a3_constants(), 2.0, 0.05)).g(t.q))  # fmt: skip
        pub.publish(Inertia(m=0.0))
        start = np.array(table_a3_constants())
        loop.spin_until(lambda: np.array_equal(np.array(loop.dynamics.model.k), start), 10.0)


def test_task_terms_message_and_in_process_link(context):
    """The task blocks ride in dynamics_terms (layout terms_msg.TASK_LAYOUT) once the servo
    requests them: the terms of the same explicit model's A at the same q and stamp, read by
    the servo's fast path; in one process (container.wire) they go by one direct call."""
    import time

    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import deserialize_message

    from puma560_control.composition import container
    from puma560_control.wire.terms_msg import TASK_LAYOUT, TermsReader, unpack_terms
    from puma560_dynamics.operational import task_terms as compute_task_terms
    from puma560_dynamics.tool_kinematics import ToolKinematics

    dyn = dynamics_node.DynamicsNode(context=context)
    servo = servo_node.ServoNode(context=context, parameter_overrides=[
        Parameter('task_terms_on_demand', value=False)])  # requested from the start
    ex = EventsExecutor(context=context)
    try:
        ex.add_node(dyn)
        ex.add_node(servo)
        deadline = time.monotonic() + 10.0  # the latched task_terms_request arrives
        while not dyn.task_requested and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert dyn.task_requested
        sent = []
        dyn.pub.publish = sent.append  # the topic path: what would go out
        q = np.deg2rad([10.0, -40.0, 70.0, 5.0, 30.0, -5.0])
        dyn.on_state_in_process(q, np.zeros(6), 2_000_000_000)
        assert len(sent) == 1  # one message: the terms and the task blocks
        msg = deserialize_message(sent[0], Float64MultiArray)
        assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == TASK_LAYOUT
        got = unpack_terms(msg)
        assert got.stamp == 2.0
        want = compute_task_terms(ToolKinematics(), ExplicitModel('full', 'table_a3').A(q), q)
        for name in ('q', 'J', 'Jbar', 'Lambda', 'D', 'E', 'measures'):
            np.testing.assert_array_equal(getattr(got.task, name), getattr(want, name))
        data = TermsReader().read(sent[0])  # the servo's fast path reads the same values
        np.testing.assert_array_equal(data, np.asarray(msg.data))
        assert servo.core.accept_terms_data(data) and servo.core.task_stamp == 2.0

        container.wire([dyn, servo])  # the in-process link: no subscription, a direct call
        assert servo.terms_sub is None
        dyn.on_state_in_process(q, np.zeros(6), 2_004_000_000)
        assert servo.core.terms.stamp == servo.core.task_stamp == 2.004
        np.testing.assert_array_equal(servo.core.task.Lambda, want.Lambda)
        np.testing.assert_array_equal(servo.core.terms.source, servo.core.terms_policy.source)
    finally:
        ex.shutdown()
        servo.destroy_node()
        dyn.destroy_node()


def test_task_terms_only_from_the_first_cartesian_target(context):
    """task_terms_on_demand (the default): the servo neither subscribes task_terms nor has
    them computed in process until it accepts its first Cartesian target; joint-space
    control pays nothing for them."""
    from puma560_control.composition import container

    dyn = dynamics_node.DynamicsNode(context=context)
    servo = servo_node.ServoNode(context=context)
    try:
        assert not servo.wants_task_terms() and not dyn.task_requested
        container.wire([dyn, servo])
        q = np.deg2rad([0.0, -30.0, 60.0, 0.0, 45.0, 0.0])
        dyn.on_state_in_process(q, np.zeros(6), 1_000_000_000)
        assert servo.core.terms is not None and servo.core.terms.task is None
        servo.task_always = True  # as if a Cartesian target were active
        dyn.on_state_in_process(q, np.zeros(6), 1_004_000_000)
        assert servo.core.terms.task is not None and servo.core.task_stamp == 1.004
    finally:
        servo.destroy_node()
        dyn.destroy_node()
