"""Fill the caches a first run would otherwise fill: the robust force controller of every
shipped scenario, computed once into ``fsw_force_controller.design``'s disk cache (~1.5 s each
when cold, ~10 ms cached). ``make install`` runs it beside the kernel compilation, so a fresh
clone's first ``make run`` does not design the controller.

Usage: python -m launch_scripts.app.warm
"""

from __future__ import annotations

import sys
import time

from fsw_force_controller.design import design_cache_dir
from launch_scripts.app.run import resolve
from launch_scripts.graph.description import CELL
from launch_scripts.graph.scenario import scenario_names


def warm_designs() -> tuple[int, int]:
    """Build the force controller of every shipped scenario (the robust design is cached on
    disk as it is computed); returns ``(scenarios, designs in the cache)``."""
    spec = CELL.node('force_controller')
    names = scenario_names()
    for name in names:
        spec.build_block(resolve(name).params.get('force_controller', {}))
    return len(names), len(list(design_cache_dir().glob('*.json')))


def main() -> int:
    t0 = time.perf_counter()
    n, k = warm_designs()
    print(f'force-controller designs of {n} scenarios ready ({k} in the cache) in '
          f'{time.perf_counter() - t0:.1f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
