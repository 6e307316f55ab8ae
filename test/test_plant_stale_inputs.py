"""The plant counts the steps it integrates with a held input (``stale_command_steps``,
``stale_wrench_steps`` in its stats): none in a direct run, where every producer answers each
exchange before the next step; one per step a producer missed, once its stream has begun."""

from __future__ import annotations

import numpy as np

from launch_scripts.app.run import resolve
from launch_scripts.graph.description import CELL
from launch_scripts.runners.direct import DirectGraph


def _plant():
    sc = resolve('short_weld')
    return CELL.node('robot_plant').build_block(sc.params.get('robot_plant', {}))


def test_no_step_of_a_direct_run_uses_a_held_input():
    sc = resolve('short_weld', duration=9.0)   # plunge, dwell, force control on
    cell = DirectGraph(sc.params, graph=sc.graph)
    cell.start()
    for _ in range(int(round(9.0 / 0.004))):
        cell.step()
    stats = cell.block('robot_plant').stats()
    assert stats['stale_command_steps'] == 0 and stats['stale_wrench_steps'] == 0
    assert cell.block('robot_plant').received['wrench'] > 1000   # in contact most of the run


def test_a_step_without_a_new_command_or_wrench_is_counted_once_the_stream_began():
    plant = _plant()
    plant.start()
    q = np.array(plant.params.initial_q)
    zero = np.zeros(6)
    plant.advance()                      # no stream yet: nothing is stale
    assert plant.stats()['stale_command_steps'] == 0
    for k in range(3):
        ns = plant.t_ns
        plant.take('command', ns, (q, zero, zero))
        if k != 1:
            plant.take('wrench', ns, np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0]))
        plant.advance()
    assert plant.stats()['stale_command_steps'] == 0
    assert plant.stats()['stale_wrench_steps'] == 1     # the step without one
    plant.advance()
    plant.advance()
    assert plant.stats()['stale_command_steps'] == 2
    assert plant.stats()['stale_wrench_steps'] == 3
