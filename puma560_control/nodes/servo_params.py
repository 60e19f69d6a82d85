"""servo_node's parameters: their declarations (``PARAMS``, the tables of docs/PARAMETERS.md)
and :func:`servo_config`, the :class:`ServoConfig` of their values. The node
(:mod:`puma560_control.nodes.servo_node`, which re-exports ``PARAMS``) declares them and
builds its core from them; the descriptions and checks are in one place for both."""

from __future__ import annotations

import numpy as np

from puma560_control.nodes.node_params import (
    CONSTANTS,
    DAMPING_ONSET_PARAM,
    DIAGNOSTICS_PERIOD,
    JOINT_NAMES_PARAM,
    MAX_DAMPING_PARAM,
    MAX_PAYLOAD,
    STATE_QOS,
    TOOL_OFFSET,
    VARIANT,
    Param,
    length,
    non_negative,
    one_of,
    positive,
    scheduling_params,
)
from puma560_control.servo import trajectory as T
from puma560_control.servo.cartesian_law import CARTESIAN_DAMPING, CARTESIAN_WN
from puma560_control.servo.cartesian_trajectory import (
    BASE_FRAME,
    CARTESIAN_LIMITS,
    CartesianLimits,
    tool_transform,
)
from puma560_control.servo.control_law import MODES
from puma560_control.servo.dac import check_bits
from puma560_control.servo.model_source import ModelSource
from puma560_control.servo.servo_core import PLANNING, TRACKING, ServoConfig
from puma560_dynamics.friction import BREAKAWAY_TORQUE, STICTION_VELOCITY, VISCOUS_FRICTION
from puma560_dynamics.operational import REJECT_THRESHOLDS
from puma560_dynamics.parameters import MAX_TORQUE

__all__ = ['PARAMS', 'servo_config', 'planning']


def _base_frame_only(values) -> str | None:
    if not (len(values) and all(values)):
        return 'needs at least one non-empty name'
    others = [v for v in values if v != BASE_FRAME]
    if others:
        return (f'only {BASE_FRAME!r} (frame 0 of Table A1), got {others}: target poses are '
                f'not transformed, so a pose in another frame would be read as {BASE_FRAME}')
    return None


_CL = CARTESIAN_LIMITS

PARAMS = [
    Param('rate_hz', 1000.0, 'servo rate [Hz]', 'float', positive),
    Param('trigger', 'joint_state', "'joint_state' (a period per arriving state, at most "
          "rate_hz) or 'timer' (module docstring)", 'str', one_of('joint_state', 'timer')),
    Param('mode', 'computed_torque', f'control law of joint references: one of {MODES}', 'str',
          one_of(*MODES), dynamic=True),
    Param('local_model', False, 'evaluate A, B, C, g here every period instead of using '
          'dynamics_terms', 'bool'),
    VARIANT,
    CONSTANTS,
    Param('stale_terms_s', 0.02, 'dynamics_terms older than this (5 periods at 250 Hz) are '
          'stale: evaluate locally [s]', 'float', positive, dynamic=True),
    Param('state_timeout_s', 0.5, 'no valid joint_states for this long (steady clock): '
          'states lost, hold gravity then zero [s]', 'float', positive, dynamic=True),
    Param('hold_gravity_s', 1.0, 'states lost: command the last gravity torque this long, '
          'then zero [s]', 'float', non_negative, dynamic=True),
    Param('natural_frequency', [25.0, 25.0, 25.0, 40.0, 40.0, 40.0], 'closed-loop natural '
          'frequency per joint [rad/s]', 'floats', length(6, positive), dynamic=True),
    Param('damping', [1.0] * 6, 'closed-loop damping ratio per joint', 'floats',
          length(6, positive), dynamic=True),
    Param('max_torque', list(MAX_TORQUE), 'saturation and D/A full scale [N m] (Table 7)',
          'floats', length(6, positive)),
    Param('dac_bits', 12, 'D/A converter width [bits], >= 2', 'int', check_bits),
    Param('dac_enabled', True, 'quantize the command (false: saturate only)', 'bool'),
    Param('friction_compensation', True, 'add the friction feedforward (all modes)', 'bool',
          dynamic=True),
    Param('coulomb_friction', list(BREAKAWAY_TORQUE), "controller's breakaway torques [N m] "
          '(Table 7)', 'floats', length(6, non_negative), dynamic=True),
    Param('viscous_friction', list(VISCOUS_FRICTION), "controller's viscous "
          'coefficients [N m s/rad]', 'floats', length(6, non_negative), dynamic=True),
    Param('stiction_velocity', STICTION_VELOCITY, 'velocity scale of the Coulomb feedforward '
          'tanh(qd_ref / v) [rad/s]', 'float', positive, dynamic=True),
    JOINT_NAMES_PARAM,
    Param('position_min_deg', list(T.POSITION_MIN_DEG),
          'lower joint limits [deg]', 'floats', length(6), dynamic=True),
    Param('position_max_deg', list(T.POSITION_MAX_DEG),
          'upper joint limits [deg]', 'floats', length(6), dynamic=True),
    Param('max_velocity', list(T.MAX_VELOCITY), 'trajectory velocity limits [rad/s]',
          'floats', length(6, positive), dynamic=True),
    Param('max_acceleration', list(T.MAX_ACCELERATION), 'trajectory acceleration '
          'limits [rad/s^2]', 'floats', length(6, positive), dynamic=True),
    Param('max_jerk', list(T.MAX_JERK), 'trajectory jerk limits '
          '[rad/s^3]', 'floats', length(6, positive), dynamic=True),
    Param('max_points', 1000, 'largest accepted goal [points]', 'int', positive, dynamic=True),
    Param('nominal_configuration', [0.0] * 6, 'q [rad] whose A diagonal sets the PD '
          "baselines' joint gains", 'floats', length(6), dynamic=True),
    STATE_QOS,
    Param('observation_rate_hz', 250.0, 'most ~/reference and ~/error messages per second, '
          'sent only while subscribed [Hz]; 0: never', 'float', non_negative, dynamic=True),
    DIAGNOSTICS_PERIOD,
    Param('log_period_s', 1.0, 'period of the status log line [s] (0: never)', 'float',
          non_negative, dynamic=True),
    Param('cartesian_tracking', 'operational', "how target_pose motions are tracked: "
          "'operational' (Khatib's law on the task blocks of dynamics_terms) or 'joint' (IK "
          'every period, then the joint law of mode)', 'str', one_of(*TRACKING)),
    Param('cartesian_natural_frequency', list(CARTESIAN_WN), 'closed-loop natural frequency '
          'per task axis x y z rx ry rz [rad/s]', 'floats', length(6, positive), dynamic=True),
    Param('cartesian_damping', list(CARTESIAN_DAMPING), 'closed-loop damping ratio per task '
          'axis', 'floats', length(6, positive), dynamic=True),
    Param('cartesian_max_velocity', _CL.velocity, 'tool point speed limit per path axis '
          '[m/s]', 'float', positive, dynamic=True),
    Param('cartesian_max_acceleration', _CL.acceleration, 'tool point acceleration limit '
          '[m/s^2]', 'float', positive, dynamic=True),
    Param('cartesian_max_jerk', _CL.jerk, 'tool point jerk limit [m/s^3]', 'float', positive,
          dynamic=True),
    Param('cartesian_max_angular_velocity', _CL.angular_velocity, 'tool frame angular '
          'velocity limit [rad/s]', 'float', positive, dynamic=True),
    Param('cartesian_max_angular_acceleration', _CL.angular_acceleration, 'angular '
          'acceleration limit [rad/s^2]', 'float', positive, dynamic=True),
    Param('cartesian_max_angular_jerk', _CL.angular_jerk, 'angular jerk limit [rad/s^3]',
          'float', positive, dynamic=True),
    Param('singularity_reject', list(REJECT_THRESHOLDS), 'singularity measures a planned '
          'path must stay above: wrist abs(sin q5), elbow abs(cos(q3 + psi)), shoulder '
          'abs(r) [m]',
          'floats', length(3, non_negative), dynamic=True),
    DAMPING_ONSET_PARAM,
    MAX_DAMPING_PARAM,
    Param('path_check_dt', 0.01, 'sampling of the path checks of a target [s]', 'float',
          positive, dynamic=True),
    Param('max_replans', 4, 'slow-downs allowed to bring a path within the joint rate '
          'limits', 'int', non_negative, dynamic=True),
    Param('target_frames', [BASE_FRAME], 'accepted target_pose header.frame_id values: '
          'base_link (frame 0 of Table A1) only, poses are not transformed', 'strs',
          _base_frame_only, dynamic=True),
    Param('quaternion_tolerance', 0.001, 'allowed abs(norm(q) - 1) of a target orientation',
          'float', positive, dynamic=True),
    Param('task_terms_on_demand', True, 'request the task blocks of dynamics_terms '
          '(task_terms_request) only while a Cartesian target is pending or active: '
          'joint-space control pays nothing for them; false: always', 'bool'),
    Param('planning', 'auto', "where targets and long joint goals are planned: 'process' "
          "(a planning thread, the targets' path checks in a planning process; swapped in "
          "plan_lead_s later), 'thread' (all in a planning thread), 'inline' (in the "
          "callback, at once: lockstep) or 'auto' (inline with use_sim_time, else "
          'process)', 'str', one_of('auto', 'process', *PLANNING)),
    Param('plan_lead_s', 0.02, "planning: thread: from a target's arrival to the period its "
          'plan starts at [s]', 'float', positive),
    Param('plan_inline_points', 4, 'planning: thread: joint goals up to this many points '
          'are planned in the callback', 'int', non_negative),
    TOOL_OFFSET,
    MAX_PAYLOAD,
    *scheduling_params(),
]  # fmt: skip


def planning(choice: str, sim_time: bool) -> str:
    """The ``planning`` parameter's choice resolved: 'auto' is 'inline' in simulated time
    (lockstep: deterministic), else 'process'."""
    if choice != 'auto':
        return choice
    return 'inline' if sim_time else 'process'


def _core_planning(resolved: str) -> str:
    """The core's ``planning`` (inline or thread) of a resolved choice: 'process' is a
    planning thread whose targets' path checks servo_node hands to a planning process."""
    return 'thread' if resolved == 'process' else resolved


def servo_config(p: dict, sim_time: bool = False) -> ServoConfig:
    """The :class:`ServoConfig` of servo_node's parameter values ``p`` (ValueError naming
    the parameter for a set that is wrong together, e.g. a lower limit above the upper);
    ``sim_time``: the node's use_sim_time (``planning: auto``)."""
    lo, hi = np.deg2rad(p['position_min_deg']), np.deg2rad(p['position_max_deg'])
    if np.any(lo >= hi):
        raise ValueError('servo_node.position_min_deg: must be below position_max_deg')
    limits = T.JointLimits(lo, hi, p['max_velocity'], p['max_acceleration'], p['max_jerk'])
    friction = ((p['coulomb_friction'], p['viscous_friction'], p['stiction_velocity'])
                if p['friction_compensation'] else None)  # fmt: skip
    return ServoConfig(
        names=p['joint_names'], limits=limits, mode=p['mode'],
        natural_frequency=p['natural_frequency'], damping=p['damping'],
        nominal_configuration=p['nominal_configuration'], variant=p['variant'],
        constants=_constants_arg(p['constants']), local_model=p['local_model'],
        stale_terms_s=p['stale_terms_s'], period_s=1.0 / p['rate_hz'],
        state_timeout_s=p['state_timeout_s'], hold_gravity_s=p['hold_gravity_s'],
        max_torque=p['max_torque'], dac_bits=p['dac_bits'], dac_enabled=p['dac_enabled'],
        friction=friction, max_points=p['max_points'],
        cartesian_tracking=p['cartesian_tracking'],
        cartesian_natural_frequency=p['cartesian_natural_frequency'],
        cartesian_damping=p['cartesian_damping'],
        cartesian_limits=CartesianLimits(
            p['cartesian_max_velocity'], p['cartesian_max_acceleration'],
            p['cartesian_max_jerk'], p['cartesian_max_angular_velocity'],
            p['cartesian_max_angular_acceleration'], p['cartesian_max_angular_jerk']),
        singularity_reject=p['singularity_reject'], damping_onset=p['damping_onset'],
        max_damping=p['max_damping'], path_check_dt=p['path_check_dt'],
        max_replans=p['max_replans'], target_frames=p['target_frames'],
        quaternion_tolerance=p['quaternion_tolerance'],
        tool=tool_transform(p['tool_offset']),
        planning=_core_planning(planning(p['planning'], sim_time)),
        plan_lead_s=p['plan_lead_s'], plan_inline_points=p['plan_inline_points'])  # fmt: skip


def _constants_arg(spec: str):
    """The named sets by name (the model says which), a file's constants as such."""
    return spec if spec in ('table_a3', 'measured') else ModelSource('full', spec).base
