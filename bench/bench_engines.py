"""
Three engines of the field on our descriptions against ExplicitModel('full', 'consistent')
(issue 15, section 2): the largest relative errors of the mass matrix (rotor/motor inertia
included) and of the bias forces over random states, and whether Drake warns about an
inertia when it parses the URDF.

    .venv/bin/python bench/bench_engines.py [--states N] [--parameters consistent|measured]

- Drake (``pip install drake``, not in requirements.txt): ``Parser`` on the URDF; Drake reads
  each ``<transmission>``'s ``drake:rotor_inertia`` and ``drake:gear_ratio`` into a
  JointActuator whose reflected inertia rotor_inertia * gear_ratio^2 = Im_i it adds to the
  diagonal of ``CalcMassMatrix``. Bias: ``CalcBiasTerm`` (Coriolis, centrifugal) minus
  ``CalcGravityGeneralizedForces`` (Drake's sign: the force gravity applies).
- Pinocchio: ``buildModelFromXML`` on the URDF (``crba`` + diag(Im), ``nonLinearEffects``).
- MuJoCo: the MJCF (``mj_fullM``, armature = Im; ``qfrc_bias``) and the URDF (no armature:
  + diag(Im)).

Relative error of a state: max |engine - model| / max |model|. Drake's log is captured
(pydrake routes its spdlog into Python's ``logging``, logger ``drake``) and every warning is
printed. Writes bench/out/engines.json.

``--plant-timing``: also the period of the two simulated arms side by side, the explicit
plant (``Plant.step``: ExplicitIntegrator, RK4, friction) and the MuJoCo plant
(``MujocoPlant.step``: RK4, friction per stage or held), 1 ms periods under a PD torque,
interleaved rounds, median us per period. A shared machine's load moves the absolute
numbers: compare within one run.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from puma560_dynamics import CONSISTENT, MEASURED, ExplicitModel  # noqa: E402
from puma560_dynamics.mjcf import mjcf_xml  # noqa: E402
from puma560_dynamics.rne import PAIRS  # noqa: E402
from puma560_dynamics.urdf import urdf_xml  # noqa: E402

J, K = (np.array(x) for x in zip(*PAIRS, strict=True))


def rel(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


class _Capture(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.DEBUG)
        self.records: list[str] = []

    def emit(self, record):
        self.records.append(f'{record.levelname}: {record.getMessage()}')


def drake_engine(urdf: str):
    """(mass_matrix(q), bias(q, qd), warnings) of Drake on the URDF, or an error string."""
    try:
        from importlib.metadata import version

        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant
    except ImportError as exc:
        return f'pydrake not importable ({exc}): pip install drake'
    cap = _Capture()
    log = logging.getLogger('drake')
    log.addHandler(cap)
    propagate, log.propagate = log.propagate, False  # captured, printed once below
    try:
        plant = MultibodyPlant(time_step=0.0)
        Parser(plant).AddModelsFromString(urdf, 'urdf')
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName('base_link'))
        plant.Finalize()
    finally:
        log.removeHandler(cap)
        log.propagate = propagate
    ctx = plant.CreateDefaultContext()
    reflected = [plant.get_joint_actuator(i).calc_reflected_inertia(ctx)
                 for i in plant.GetJointActuatorIndices()]  # fmt: skip

    def mass(q):
        plant.SetPositions(ctx, q)
        return plant.CalcMassMatrix(ctx)

    def bias(q, qd):
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, qd)
        return plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)

    return mass, bias, cap.records, {'version': version('drake'), 'reflected_inertia': reflected}


def pinocchio_engine(urdf: str, im: np.ndarray):
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    data = model.createData()

    def mass(q):
        M = pin.crba(model, data, q)
        return np.triu(M) + np.triu(M, 1).T + np.diag(im)

    return mass, lambda q, qd: pin.nonLinearEffects(model, data, q, qd)


def mujoco_engine(xml: str, add_im: np.ndarray | None = None):
    import mujoco

    m = mujoco.MjModel.from_xml_string(xml)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)

    def fwd(q, qd):
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_forward(m, d)

    def mass(q):
        fwd(q, np.zeros(6))
        M = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, M)
        return M + (np.diag(add_im) if add_im is not None else 0.0)

    def bias(q, qd):
        fwd(q, qd)
        return d.qfrc_bias.copy()

    return mass, bias


def plant_timing(rounds: int = 7, periods: int = 500) -> dict[str, float]:
    """Median us per 1 ms period of each plant variant (module docstring)."""
    import time

    import mujoco

    from puma560_control.sim.mujoco_plant import MujocoPlant
    from puma560_control.sim.plant import Plant, PlantConfig

    q0 = np.array([0.3, -0.8, 0.9, 0.2, 0.5, -0.3])
    model = ExplicitModel('full', 'consistent')
    def step_by_step(plant):
        plant._fused = None  # the period in Python calls, not one compiled call (before)
        return plant

    variants = {
        'explicit (RK4, friction)': lambda: Plant(PlantConfig(params=CONSISTENT), q0=q0),
        'mujoco (RK4, friction per stage)': lambda: MujocoPlant(
            PlantConfig(params=CONSISTENT), q0=q0),
        'mujoco (same, period step by step in Python)': lambda: step_by_step(MujocoPlant(
            PlantConfig(params=CONSISTENT), q0=q0)),
        'mujoco (same, no contacts)': lambda: MujocoPlant(
            PlantConfig(params=CONSISTENT), q0=q0, contacts=False),
        'mujoco (same, Python callback)': lambda: MujocoPlant(
            PlantConfig(params=CONSISTENT), q0=q0, native_friction=False),
        'mujoco (RK4, friction held)': lambda: MujocoPlant(
            PlantConfig(params=CONSISTENT), q0=q0, friction_per_stage=False),
        'mujoco (Euler, friction held)': lambda: MujocoPlant(
            PlantConfig(params=CONSISTENT), q0=q0, friction_per_stage=False,
            integrator='Euler'),
    }  # fmt: skip
    tau = model.g(q0)
    bare = 'bare mj_step (RK4, contacts, no friction)'
    samples: dict[str, list[float]] = {k: [] for k in (*variants, bare)}
    for _ in range(rounds):
        for name, make in variants.items():
            plant = make()
            plant.step(tau, 1e-3)  # warm (numba, MuJoCo data)
            t0 = time.perf_counter()
            for _ in range(periods):
                plant.step(tau, 1e-3)
            samples[name].append((time.perf_counter() - t0) / periods * 1e6)
        # The floor of the MuJoCo plant: MuJoCo's own step of the same model and state.
        plant = variants['mujoco (RK4, friction per stage)']()
        plant.step(tau, 1e-3)
        m, d = plant.mj_model, plant.mj_data
        t0 = time.perf_counter()
        for _ in range(periods):
            mujoco.mj_step(m, d)
        samples[bare].append((time.perf_counter() - t0) / periods * 1e6)
    res = {k: float(np.median(v)) for k, v in samples.items()}
    print('\nplant period [us], median of', rounds, 'interleaved rounds of', periods)
    for k, v in res.items():
        print(f'  {k:44s} {v:8.1f}')
    res.update(busy_thread_timing(variants, tau, periods=min(periods, 300)))
    return res


def busy_thread_timing(variants: dict, tau, periods: int = 300) -> dict[str, float]:
    """Each plant's step with another Python thread spinning in the process (as a node's
    planner or a recorder may): p50 / p99 [us]. A step that releases the GIL waits, on its
    return, for the other thread's switch interval (sys.getswitchinterval())."""
    import sys
    import threading
    import time

    import mujoco

    stop = threading.Event()

    def spin():
        while not stop.is_set():
            pass

    plants = {k: variants[k]() for k in ('explicit (RK4, friction)',
                                         'mujoco (RK4, friction per stage)')}  # fmt: skip
    bindings = variants['mujoco (RK4, friction per stage)']()
    bindings._mj_step = lambda: mujoco.mj_step(bindings.mj_model, bindings.mj_data)
    bindings._fused = None  # so that the step goes through _mj_step
    plants["mujoco, the bindings' mj_step (GIL released)"] = bindings
    for p in plants.values():
        p.step(tau, 1e-3)
    out = {}
    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        for name, p in plants.items():
            ts = []
            for _ in range(periods):
                t0 = time.perf_counter()
                p.step(tau, 1e-3)
                ts.append((time.perf_counter() - t0) * 1e6)
            out[f'busy thread: {name} p50'] = float(np.percentile(ts, 50))
            out[f'busy thread: {name} p99'] = float(np.percentile(ts, 99))
    finally:
        stop.set()
        th.join()
    print(f'\nplant period [us] with a busy Python thread in the process (switch interval '
          f'{sys.getswitchinterval() * 1e3:g} ms), {periods} periods: p50 / p99')
    for name in plants:
        print(f'  {name:48s} {out[f"busy thread: {name} p50"]:8.1f} / '
              f'{out[f"busy thread: {name} p99"]:8.1f}')  # fmt: skip
    return out


def tracking() -> dict[str, dict[str, list[float]]]:
    """The standard motion on each plant (module docstring): {plant: {'rms', 'max'}}."""
    from puma560_control.composition.harness import STANDARD_END, STANDARD_SCHEDULE
    from puma560_control.servo.trajectory import PUMA560_LIMITS, TrajectoryPoint, validate_goal
    from puma560_control.sim.cartesian_loop import CartesianLoop
    from puma560_control.sim.mujoco_plant import MujocoPlant
    from puma560_control.sim.plant import PlantConfig

    names = [f'joint_{i}' for i in range(1, 7)]
    plants = {
        'explicit, measured': lambda loop: loop.plant,
        'explicit, consistent': lambda loop: type(loop.plant)(
            PlantConfig(params=CONSISTENT), q0=np.zeros(6)),
        'mujoco, consistent': lambda loop: MujocoPlant(PlantConfig(params=CONSISTENT),
                                                       q0=np.zeros(6)),
    }  # fmt: skip
    res = {}
    qs = {}
    print('\nstandard motion, CT full / Table A3, ROS-free loop: q - q_ref [rad]')
    for name, make in plants.items():
        loop = CartesianLoop(np.zeros(6), tracking='joint', constants='table_a3')
        loop.plant = make(loop)
        for t, target, duration in STANDARD_SCHEDULE:
            loop.run_until(t)
            goal = validate_goal(names, [TrajectoryPoint(list(np.deg2rad(target)), [], [],
                                                         duration)], names, PUMA560_LIMITS)
            loop.send_joint_goal(goal)
        loop.run_until(STANDARD_END)
        rec = loop.record()
        e = rec['q'] - rec['q_ref']
        qs[name] = rec['q']
        res[name] = {'rms': np.sqrt(np.mean(e**2, axis=0)).tolist(),
                     'max': np.abs(e).max(axis=0).tolist()}  # fmt: skip
        print(f'  {name:22s} RMS ' + ' '.join(f'{x:.2e}' for x in res[name]['rms'])
              + '  max ' + ' '.join(f'{x:.2e}' for x in res[name]['max']))
    d = float(np.abs(qs['mujoco, consistent'] - qs['explicit, consistent']).max())
    res['max |q_mujoco - q_explicit|, consistent'] = d
    print(f'  max |q_mujoco - q_explicit| (both consistent): {d:.2e} rad')
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--states', type=int, default=500)
    ap.add_argument('--parameters', choices=('consistent', 'measured'), default='consistent')
    ap.add_argument('--tracking', action='store_true',
                    help='also the standard motion under computed torque on both plants')
    ap.add_argument('--plant-timing', action='store_true',
                    help='also time the explicit and the MuJoCo plant periods')
    args = ap.parse_args(argv)
    params = CONSISTENT if args.parameters == 'consistent' else MEASURED
    model = ExplicitModel('full', 'measured', params=params)
    im = np.asarray(params.motor_inertia)
    urdf = urdf_xml(params)
    rng = np.random.default_rng(560)
    Q = rng.uniform(-np.pi, np.pi, (args.states, 6))
    QD = rng.uniform(-2.0, 2.0, (args.states, 6))

    engines: dict[str, tuple] = {}
    out: dict[str, dict] = {'parameters': args.parameters, 'states': args.states}
    dr = drake_engine(urdf)
    if isinstance(dr, str):
        out['drake'] = {'error': dr}
        print(f'Drake: {dr}')
    else:
        mass, bias, warnings, info = dr
        engines['Drake (URDF)'] = (mass, bias)
        inertia_warnings = [w for w in warnings if 'nertia' in w]
        out['drake'] = {'log': warnings, 'inertia_warnings': inertia_warnings, **info}
        print(f'Drake {info["version"]}: {len(warnings)} log record(s) while parsing, '
              f'{len(inertia_warnings)} about an inertia')  # fmt: skip
        for w in warnings:
            print('  ' + w)
        print('  reflected inertia: ' + ' '.join(f'{x:.4g}' for x in info['reflected_inertia']))
    engines['Pinocchio (URDF)'] = pinocchio_engine(urdf, im)
    try:
        engines['MuJoCo (MJCF)'] = mujoco_engine(mjcf_xml(params))
        engines['MuJoCo (URDF)'] = mujoco_engine(urdf, add_im=im)
    except ValueError as exc:
        out['mujoco'] = {'error': str(exc)}
        print(f'MuJoCo refuses the {args.parameters} description: {exc}')

    print(f'\nmax relative error over {args.states} random states vs '
          f"ExplicitModel('full', '{args.parameters}')")
    print(f'{"engine":18s} {"M(q)":>10s} {"bias":>10s} {"max |dM| [kg m^2]":>18s}')
    for name, (mass, bias) in engines.items():
        em = eb = dm = 0.0
        for q, qd in zip(Q, QD, strict=True):
            A, B, C, g = model.terms(q)
            M = mass(q)
            em, dm = max(em, rel(M, A)), max(dm, float(np.abs(M - A).max()))
            eb = max(eb, rel(bias(q, qd), B @ (qd[J] * qd[K]) + C @ qd**2 + g))
        out[name] = {'mass_rel': em, 'bias_rel': eb, 'mass_abs': dm}
        print(f'{name:18s} {em:10.2e} {eb:10.2e} {dm:18.3g}')
    if args.plant_timing:
        out['plant_period_us'] = plant_timing()
    if args.tracking:
        out['tracking'] = tracking()
    dest = ROOT / 'bench' / 'out'
    dest.mkdir(parents=True, exist_ok=True)
    suffix = '' if args.parameters == 'consistent' else '_measured'
    (dest / f'engines{suffix}.json').write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == '__main__':
    sys.exit(main())
