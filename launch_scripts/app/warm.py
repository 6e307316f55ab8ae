"""Fill the caches a first run would otherwise fill: the numba kernels of the installed copy
and the robust force controller of every shipped scenario.

- ``--kernels``: every kernel group of :data:`KERNELS` (the Makefile's ``KERNELS``; a test
  keeps the two equal) compiled into numba's on-disk cache, each in its own process side by
  side (``python -m launch_scripts.app.warm --kernel GROUP``, the way ``make install`` does
  it), for the copy that Python finds first on ``--path`` (default: this interpreter's path).
  A group runs what its node runs when it is built, so the argument types are the nodes' and
  no node compiles at run time; the cache is keyed on the content of every kernel module
  (``launch_scripts.common.jit``), so copies of the same sources share it. ``setup.py``'s
  install and develop commands run it for the copy they installed, so ``colcon build`` leaves
  a node nothing to compile (``FSW_CELL_NO_KERNEL_WARM=1`` skips it).
- default: the force controller of every shipped scenario, designed once into
  ``fsw_force_controller.design``'s disk cache (~1.5 s each when cold, ~10 ms cached); ``make
  install`` runs it beside the kernel compilation.

Usage: python -m launch_scripts.app.warm [--kernels [--path DIR] | --kernel GROUP]
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from typing import Callable


def warm_plant() -> None:
    """The plant's exchange, every integrator (``robot_plant`` when built and stepped)."""
    import numpy as np

    from fsw_robot_sim.description import load_robot_params
    from fsw_robot_sim.plant import plant_init, plant_step
    from fsw_robot_sim.plant_types import JointCommand, PlantParams, ProcessWrench
    robot = load_robot_params()
    for scheme in ('euler', 'heun', 'rk4'):
        pp = PlantParams(integrator=scheme)
        s = plant_init(robot, pp, np.array(pp.initial_q))
        cmd = JointCommand(t=0.0, q=np.array(pp.initial_q), v=np.zeros(6))
        w = ProcessWrench(t=0.0, F_T_T=np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]), k_d=1.0,
                          n_W=np.array([0.0, 0.0, -1.0]))
        plant_step(robot, pp, s, command=cmd, wrench=w, dt=pp.exchange_period)


def warm_kinematics() -> None:
    """The trajectory generator's per-cycle kinematics (``trajectory_generator`` when built)."""
    from fsw_robot_sim.description import load_robot_params
    from fsw_robot_sim.kinematics import kinematic_model, load_kernel
    load_kernel(kinematic_model(load_robot_params()))


def warm_process() -> None:
    """The process step (``fsw_process`` when built)."""
    from fsw_process_model.params import ProcessParams
    from fsw_process_model.process import load_kernel
    load_kernel(ProcessParams())


def warm_law() -> None:
    """The force law's active cycle (``force_controller`` when built)."""
    from fsw_force_controller.design import pi_as_rst
    from fsw_force_controller.law import controller_init, ControllerParams
    controller_init(ControllerParams(), pi_as_rst(1e-6, 1e-5, 0.004))


def warm_deflection() -> None:
    """The deflection compensator's cycle (``deflection_compensator`` when built)."""
    from fsw_robot_sim.deflection import compensator_init, CompensatorParams
    from fsw_robot_sim.description import load_robot_params
    compensator_init(load_robot_params(), CompensatorParams())


def warm_records() -> None:
    """The bag writer's record assembly (what the writer loads at its first bulk write)."""
    from launch_scripts.bags.writer import records_kernel
    records_kernel()


#: The kernel groups, each what a node loads when it is built.
GROUPS: dict[str, Callable[[], None]] = {
    'plant': warm_plant, 'kinematics': warm_kinematics, 'process': warm_process,
    'law': warm_law, 'deflection': warm_deflection, 'records': warm_records}
KERNELS = tuple(GROUPS)


def warm_kernels(path: str | None = None, kernels: tuple[str, ...] = KERNELS) -> float:
    """Compile ``kernels`` of the copy found first on ``path`` (prepended to ``PYTHONPATH``,
    and the working directory of the compilations) into numba's cache, side by side; returns
    the wall time [s].

    Raises
    ------
    RuntimeError
        Naming the kernel that failed and its last output line.
    """
    t0 = time.perf_counter()
    env = dict(os.environ)
    cwd = None
    if path:
        env['PYTHONPATH'] = os.pathsep.join([path] + [p for p in env.get(
            'PYTHONPATH', '').split(os.pathsep) if p])
        cwd = path
    procs = [(k, subprocess.Popen([sys.executable, '-m', 'launch_scripts.app.warm', '--kernel',
                                   k], env=env, cwd=cwd, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True))
             for k in kernels]
    failed = []
    for k, proc in procs:
        out, _ = proc.communicate()
        if proc.returncode:
            lines = [ln for ln in out.splitlines() if ln.strip()] or ['(no output)']
            failed.append(f'{k}: {lines[-1]}')
    if failed:
        raise RuntimeError('kernel compilation failed: ' + '; '.join(failed))
    return time.perf_counter() - t0


def warm_designs() -> tuple[int, int]:
    """Build the force controller of every shipped scenario (the robust design is cached on
    disk as it is computed); returns ``(scenarios, designs in the cache)``."""
    from fsw_force_controller.design import design_cache_dir
    from launch_scripts.app.run import resolve
    from launch_scripts.graph.description import CELL
    from launch_scripts.graph.scenario import scenario_names
    spec = CELL.node('force_controller')
    names = scenario_names()
    for name in names:
        spec.build_block(resolve(name).params.get('force_controller', {}))
    return len(names), len(list(design_cache_dir().glob('*.json')))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    if '--kernel' in args:
        name = args[args.index('--kernel') + 1] if len(args) > args.index('--kernel') + 1 else ''
        if name not in GROUPS:
            print(f'--kernel {name!r}: allowed: {", ".join(GROUPS)}', file=sys.stderr)
            return 2
        GROUPS[name]()
        print(f'{name} kernels ready in {time.perf_counter() - t0:.1f} s', file=sys.stderr)
        return 0
    if '--kernels' in args:
        path = args[args.index('--path') + 1] if '--path' in args else None
        wall = warm_kernels(path)
        print(f'numba kernels of {path or "this install"} compiled ({", ".join(KERNELS)}) '
              f'in {wall:.1f} s', file=sys.stderr)
        return 0
    n, k = warm_designs()
    print(f'force-controller designs of {n} scenarios ready ({k} in the cache) in '
          f'{time.perf_counter() - t0:.1f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
