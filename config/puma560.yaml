# Parameters of the puma560_control nodes (ros2 run ... --ros-args --params-file this file).
# Units are in the names or the comments; every parameter is declared with a description
# (the nodes refuse to start, naming the parameter, when a value is invalid).

arm_sim:
  ros__parameters:
    plant: explicit                  # explicit (our equations, RK4) | mujoco (mj_step on the MJCF)
    joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]
    publish_rate_hz: 1000.0          # state rate = 1 / integration period [Hz]
    decimation: 4                    # every 4th state on joint_states/decimated (Table 2)
    clock_mode: realtime             # realtime | lockstep (publishes /clock)
    lockstep_timeout_s: 0.2          # lockstep: wall time to wait for a command [s]
    command_qos: best_effort         # effort_commands subscription: best_effort | reliable
    initial_position: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # [rad]
    friction: true
    coulomb_friction: [6.3, 5.5, 2.6, 1.3, 1.0, 1.2]     # breakaway torque [N m], Table 7
    viscous_friction: [2.0, 2.0, 1.0, 0.3, 0.3, 0.3]     # [N m s/rad], assumed (not in the paper)
    stiction_velocity: 0.02          # regularisation of the Coulomb term [rad/s]
    substeps: 1                      # RK4 steps per period
    perturbation_seed: -1            # >= 0: perturb the plant within the paper's tolerances
    perturbation_scale: 1.0          # perturbation, in multiples of the tolerances
    payload_mass: 0.0                # payload on link 6, unknown to the controller [kg]
    payload_com_z: 0.05              # its centre of gravity on the z6 axis [m]
    max_payload_kg: 2.5              # rated payload of the PUMA 560 (Unimation) [kg]
    brake_timeout_s: 0.5             # no valid command for this long: brakes on [s]
    robot_description: true          # the plant's URDF on robot_description (latched)
    diagnostics_period_s: 1.0        # loop statistics on /diagnostics [s]
    thread_priority: 0               # 1..99: SCHED_FIFO (optional); 0: normal
    cpu_affinity: []                 # CPUs to pin the loop to (optional); []: any

dynamics_node:
  ros__parameters:
    rate_hz: 250.0                   # one update per four servo periods (Table 2)
    variant: full                    # full | abbreviated
    constants: table_a3              # table_a3 (printed) | measured (Table A2) | constants file
    trigger: joint_state             # joint_state (on each due state) | timer
    joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]
    state_qos: best_effort           # best_effort | reliable
    state_timeout_s: 0.5             # no valid state this long: a restarted stream is taken
    diagnostics_period_s: 1.0        # [s]
    task_terms: true                 # task blocks in dynamics_terms when the servo asks
    tool_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]   # tool in frame 6: x y z [m], qx qy qz qw
    damping_onset: [0.17364817766693033, 0.2, 0.1]    # wrist |sin q5| (10 deg), elbow, shoulder [m]
    max_damping: 0.1                 # delta at a singularity [-]
    max_payload_kg: 2.5              # heavier payloads on `payload` are rejected [kg]
    thread_priority: 0
    cpu_affinity: []

servo_node:
  ros__parameters:
    rate_hz: 1000.0                  # [Hz]
    trigger: joint_state             # joint_state (the arm's states drive it) | timer
    mode: computed_torque            # computed_torque | pd_gravity | pd
    local_model: false               # true: evaluate A, B, C, g every period here
    variant: full                    # model for local evaluation
    constants: table_a3
    stale_terms_s: 0.02              # older dynamics_terms are stale [s]
    state_timeout_s: 0.5             # no valid joint_states this long (steady clock): lost [s]
    hold_gravity_s: 1.0              # lost: hold the last gravity torque, then zero [s]
    natural_frequency: [25.0, 25.0, 25.0, 40.0, 40.0, 40.0]   # [rad/s]
    damping: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    max_torque: [97.6, 186.4, 89.4, 24.2, 20.1, 21.3]        # [N m], Table 7
    dac_bits: 12
    dac_enabled: true
    friction_compensation: true      # feedforward tau_c tanh(qd_ref / v) + b qd_ref, all modes
    coulomb_friction: [6.3, 5.5, 2.6, 1.3, 1.0, 1.2]     # controller's estimate [N m], Table 7
    viscous_friction: [2.0, 2.0, 1.0, 0.3, 0.3, 0.3]     # controller's estimate [N m s/rad]
    stiction_velocity: 0.02          # [rad/s]
    joint_names: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]
    position_min_deg: [-160.0, -225.0, -45.0, -110.0, -100.0, -266.0]
    position_max_deg: [160.0, 45.0, 225.0, 170.0, 100.0, 266.0]
    max_velocity: [2.0, 2.0, 2.0, 4.0, 4.0, 4.0]              # [rad/s]
    max_acceleration: [5.0, 5.0, 5.0, 10.0, 10.0, 10.0]       # [rad/s^2]
    max_jerk: [30.0, 30.0, 30.0, 60.0, 60.0, 60.0]            # [rad/s^3]
    max_points: 1000
    nominal_configuration: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # [rad], for the PD gains
    state_qos: best_effort           # best_effort (real time) | reliable (lockstep)
    observation_rate_hz: 250.0       # ~/reference, ~/error while subscribed [Hz]
    diagnostics_period_s: 1.0        # [s]
    log_period_s: 5.0                # status line period [s]; 0: never
    # Cartesian targets (target_pose) and the operational-space law
    cartesian_tracking: operational  # operational (Khatib's law) | joint (IK, then `mode`)
    cartesian_natural_frequency: [25.0, 25.0, 25.0, 40.0, 40.0, 40.0]   # x y z rx ry rz [rad/s]
    cartesian_damping: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    cartesian_max_velocity: 0.3      # [m/s] per path axis
    cartesian_max_acceleration: 0.6  # [m/s^2]
    cartesian_max_jerk: 3.0          # [m/s^3]
    cartesian_max_angular_velocity: 1.0       # [rad/s]
    cartesian_max_angular_acceleration: 2.5   # [rad/s^2]
    cartesian_max_angular_jerk: 12.0          # [rad/s^3]
    singularity_reject: [0.08715574274765817, 0.1, 0.05]   # wrist |sin q5| (5 deg), elbow, shoulder [m]
    damping_onset: [0.17364817766693033, 0.2, 0.1]        # as dynamics_node's
    max_damping: 0.1                 # as dynamics_node's
    path_check_dt: 0.01              # [s]
    max_replans: 4
    target_frames: [base_link]
    quaternion_tolerance: 0.001
    task_terms_on_demand: true       # task blocks requested while a Cartesian target is on
    planning: auto                   # a planning process (inline with use_sim_time)
    plan_lead_s: 0.02                # [s] from a target's arrival to its plan's first period
    plan_inline_points: 4            # joint goals up to this size planned in the callback
    tool_offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]   # as dynamics_node's
    max_payload_kg: 2.5              # as dynamics_node's [kg]
    thread_priority: 0
    cpu_affinity: []
