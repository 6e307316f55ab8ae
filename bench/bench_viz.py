"""Benchmark of the visualisation functions the simulation loop calls: microseconds per /tf
message (transforms + CDR bytes), per /cell/markers message (markers + CDR bytes, with and
without the static plate and seam, for several tool path lengths), per tool path step, and the
share of sim time they take at their default rates (JSON on stdout).

Usage: python bench/bench_viz.py
"""

from __future__ import annotations

import dataclasses
import json
import time
from typing import Callable

import numpy as np

from fsw_process_model import markers as mk
from fsw_process_model.params import ProcessParams
from fsw_process_model.workpiece import X_WP
from fsw_robot_sim import tf_tree as tft
from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
from fsw_robot_sim.urdf import urdf_xml
from launch_scripts.common import cdr


def _us(fn: Callable[[int], object], n: int) -> float:
    """Best of 5 runs of ``n`` calls, microseconds per call."""
    best = float('inf')
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main() -> None:
    robot = load_robot_params()
    proc = dataclasses.replace(ProcessParams(), profile_feature_start=(0.1, 0.2),
                               profile_feature_length=(0.0, 0.1),
                               profile_feature_height=(0.001, -0.002))
    out: dict[str, object] = {'bench': 'viz'}
    t0 = time.perf_counter()
    tree = tft.tf_tree(robot, X_WP(proc))
    out['tf_tree_build_us'] = round((time.perf_counter() - t0) * 1e6, 1)
    packer = cdr.TfMessage(tft.DYNAMIC_FRAMES)
    qs = [np.array(WELD_POSTURE_Q) + 1e-4 * k for k in range(1000)]
    out['tf_transforms_us'] = round(_us(lambda k: tft.dynamic_transforms(tree, qs[k]), 1000), 2)
    out['tf_message_us'] = round(_us(lambda k: packer.pack(
        k, tft.dynamic_transforms(tree, qs[k])), 1000), 2)
    static = [(0, p, c, v) for p, c, v in tft.static_transforms(tree)]
    out['tf_static_message_us'] = round(_us(lambda k: cdr.tf_message(static), 1000), 2)
    t0 = time.perf_counter()
    urdf = cdr.string(urdf_xml(robot))
    out['robot_description_us'] = round((time.perf_counter() - t0) * 1e6, 1)
    out['robot_description_bytes'] = len(urdf)

    params = mk.MarkerParams()
    seam = np.array([[1.8, -0.15, 0.7941], [1.8, 0.15, 0.7941]])
    t0 = time.perf_counter()
    scene = mk.cell_scene(proc, params, seam_W=seam)
    out['cell_scene_build_us'] = round((time.perf_counter() - t0) * 1e6, 1)
    z_T = np.array([0.0, 0.0, -1.0])
    pts = [np.array([1.8, -0.15 + 2e-3 * k, 0.7941]) for k in range(3001)]
    full = mk.ToolPath(np.array(pts[:params.path_window]))
    # A full window: the newest point appended, the oldest dropped (a copy of the window).
    out['path_step_full_window_us'] = round(_us(lambda k: mk.path_step(
        params, full, pts[-1] + [0.0, 0.01 * (k + 1), 0.0]), 1000), 2)
    out['path_step_no_new_point_us'] = round(_us(lambda k: mk.path_step(
        params, full, full.points[-1]), 1000), 2)
    for n in (300, 3000):
        state = mk.ToolPath(np.array(pts[:n]))
        for include in (True, False):
            def one(k: int, state: mk.ToolPath = state, include: bool = include) -> bytes:
                return mk.cell_markers_cdr(
                    scene, params, stamp_ns=k, path=state, p_WT=pts[n - 1], z_T_W=z_T,
                    force_axial=7000.0, depth=0.0059, include_static=include)

            def generic(k: int, state: mk.ToolPath = state, include: bool = include) -> bytes:
                return cdr.marker_array(mk.cell_markers(
                    scene, params, stamp_ns=k, path=state, p_WT=pts[n - 1], z_T_W=z_T,
                    force_axial=7000.0, depth=0.0059, include_static=include))
            key = f'markers_{n}_path_points_{"with" if include else "without"}_static'
            out[f'{key}_us'] = round(_us(one, 300), 1)
            out[f'{key}_static_re_encoded_us'] = round(_us(generic, 300), 1)
            out[f'{key}_bytes'] = len(one(0))
    # Share of sim time at the default rates (TF 50 Hz, markers 10 Hz with the scene, 3000
    # path points: the worst case of the window).
    out['tf_50Hz_share_of_sim_time'] = round(float(out['tf_message_us']) * 50 * 1e-6, 6)
    out['markers_10Hz_share_of_sim_time'] = round(
        float(out['markers_3000_path_points_with_static_us']) * 10 * 1e-6, 6)
    print(json.dumps(out))


if __name__ == '__main__':
    main()
