"""Closed-loop acceptance of the force controller on the whole simulated cell.

The four cores run wired as the ROS graph wires them
(``launch_scripts.runners.direct.DirectGraph``) on ``short_weld`` (60 mm at 500 mm/min, 7 kN
force control from ~7.9 s) and ``short_disturbance`` (100 mm with a 1 mm surface step 40 mm
into the weld). Every figure is computed from the true process axial force ``F`` (the process
block's ``last_axial_force``, one sample per 4 ms exchange).

Definitions (the acceptance metrics; ``bench/bench_closed_loop.py`` prints them as JSON):

- **Filter**: zero-phase (forward-backward) 4th-order Butterworth low-pass at 5 Hz,
  :func:`lowpass`; the spindle-rate vibration (25 Hz at 1500 rpm and its harmonics) is
  attenuated by > 100 dB, the loop's own dynamics (< 2 Hz) pass.
- **t_on / t_off**: first exchange with force control enabled / first one disabled after it.
- **settling_time** [s]: from t_on until the filtered force stays inside ±2 % of the reference
  (the 2 % of ``settling_time`` in ``config/force_controller.yaml``), up to the end of the
  evaluation window.
- **overshoot** [1]: largest excursion of the filtered force beyond the reference on the side
  opposite to the force at t_on, relative to the reference (as ``launch_scripts/report.py``);
  ``overshoot_of_step`` is the same excursion relative to the step ``|r - F(t_on)|``.
- **ss_error_rms** [1]: RMS of (filtered force - reference) over [t_on + 3 s, t_off - 0.3 s]
  (0.3 s: the zero-phase filter's edge), relative to the reference.
- **disturbance**: t_step = first exchange at which the TCP reaches the step (s = 40 mm);
  ``disturbance_settling_time`` is the time from t_step until the filtered force stays inside
  ±5 % of the reference; ``disturbance_settling_time_5pct_of_open_loop`` the time until the
  error stays inside 5 % of the uncontrolled error ``h k_d k_r / (k_d + k_r)`` (the definition
  in the design spec's comment); ``disturbance_peak`` the largest |error| / reference.
- **stability** (process stiffness x0.5, x2, one extra RSI cycle): vibration and noise off, so
  any oscillation is the loop's own. ``osc_last`` / ``osc_prev`` = half the peak-to-peak of
  the linearly detrended force over the last / the second-to-last second of the run. Stable
  means: no fault, final error < 2 % of the reference, ``osc_last <= max(osc_prev, 5 N)``
  (not growing above the floor set by the F/T sensor noise, 2 N std) and ``osc_last < 0.5 %``
  of the reference (no limit cycle).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Sequence

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from fsw_force_controller.design import DesignSpec
from fsw_force_controller.loop_model import LoopParams
from fsw_process_model import process_kernel
from fsw_process_model.params import ProcessParams
from fsw_process_model.process import kernel_arrays
from fsw_robot_sim.description import load_robot_params
from fsw_robot_sim.program import load_program, program_path
from fsw_robot_sim.program_check import check_program
from fsw_robot_sim.structure import catalogue_overrides
from fsw_robot_sim.trajectory import trajectory_init, trajectory_step
from fsw_robot_sim.trajectory_params import TrajectoryParams
from launch_scripts.app.run import resolve
from launch_scripts.common.paramspec import build
from launch_scripts.runners.direct import DirectGraph


DT = 0.004                 # exchange period [s]
LOWPASS_HZ = 5.0           # cut-off of the zero-phase force filter [Hz]
SS_START = 3.0             # steady-state window starts this long after t_on [s]
FILTER_EDGE = 0.3          # ignored before t_off (zero-phase filter edge) [s]
STEP_S = 0.040             # surface step position along the weld [m]
STEP_H = 0.001             # surface step height [m]
WELD_START_Y = -0.15       # world y of the weld start (s = 0) [m]
NO_VIBRATION = 'fsw_process.vibration_enabled:=false'
OSC_FLOOR = 5.0            # oscillation floor: 2.5 x the F/T sensor noise std (2 N) [N]
OSC_MAX = 0.005            # largest sustained oscillation (half peak-to-peak) [1 of reference]

Array = np.ndarray


def _static_part(params, depth, omega, travel):
    return process_kernel.static_part(kernel_arrays(params)[0], depth, omega, travel)


def _spec() -> tuple[DesignSpec, LoopParams]:
    _, spec, loop = resolve('short_weld').build('force_controller')[:3]
    return spec, loop


SPEC, LOOP = _spec()


# ---------------------------------------------------------------------------------------------
# Runs and metrics (also used by bench/bench_closed_loop.py)


@dataclass(frozen=True)
class Trace:
    """One closed-loop run: samples every exchange period."""

    name: str
    t: Array            # [s]
    force: Array        # true axial force [N]
    enabled: Array      # force control on [bool]
    correction: Array   # last RSI correction along z_T [m]
    y: Array            # TCP world y [m]
    reference: float    # force reference target at the end [N]
    faults: int
    saturated_cycles: int


def scaled_stiffness(process: dict[str, Any], scale: float) -> dict[str, float]:
    """Nonlinear-model overrides that scale ∂F/∂δ by ``scale`` at every shoulder plunge while
    keeping the force at the reference plunge ``s_ref`` (the 7 kN operating point).

    ``F = F_L + K_sh (s/s_ref)^n`` (shoulder branch, ``fsw_process_model.forces``): ∂F/∂δ is
    proportional to ``K_sh``; ``F_L`` absorbs the change so that ``F(s_ref)`` is unchanged.
    """
    if process.get('model', 'nonlinear') != 'nonlinear':
        raise ValueError(f"model = {process.get('model')!r}: scaling is for 'nonlinear'")
    K = float(process['nl_shoulder_force_ref'])
    FL = float(process['nl_force_shoulder_contact'])
    return {'nl_shoulder_force_ref': K * scale,
            'nl_force_shoulder_contact': FL + (1.0 - scale) * K}


def simulate(name: str, overrides: Sequence[str] = (), *, stiffness_scale: float = 1.0,
             after_enable: float | None = None, after_step: float | None = None,
             real: bool = False) -> Trace:
    """Run a scenario through ``DirectGraph`` until force control ends (or ``after_enable`` s
    after t_on, or ``after_step`` s after the TCP reaches the surface step). The design's specs
    are checked on the robot the design models (the catalogue robot: no counterbalance, no
    link or bearing compliance); ``real`` runs the plant as shipped."""
    sc = resolve(name, ([] if real else catalogue_overrides()) + list(overrides))
    if stiffness_scale != 1.0:
        sc.params['fsw_process'].update(scaled_stiffness(sc.params['fsw_process'],
                                                         stiffness_scale))
    cell = DirectGraph(sc.params)
    ctrl, proc = cell.block('force_controller'), cell.block('fsw_process')
    cell.start()
    rows: list[tuple[float, float, bool, float, float]] = []
    t_on = t_step = None
    y_step = WELD_START_Y + STEP_S
    for _ in range(int(round(sc.duration / DT))):
        out = cell.step()
        t = cell.t_ns * 1e-9
        on = ctrl.enabled
        c = float(ctrl.state.c)
        y = float(out.p_WT[1])
        rows.append((t, proc.last_axial_force, on, c, y))
        if on and t_on is None:
            t_on = t
        if t_on is not None and t_step is None and y >= y_step:
            t_step = t
        if t_on is not None and not on:
            break
        if after_enable is not None and t_on is not None and t >= t_on + after_enable:
            break
        if after_step is not None and t_step is not None and t >= t_step + after_step:
            break
    a = np.array(rows, dtype=np.float64)
    cnt = ctrl.state.counters
    return Trace(name=name, t=a[:, 0], force=a[:, 1], enabled=a[:, 2] > 0.5,
                 correction=a[:, 3], y=a[:, 4], reference=float(ctrl.state.target),
                 faults=int(cnt['faults']), saturated_cycles=int(cnt['saturated_cycles']))


def lowpass(x: Array, fc: float = LOWPASS_HZ, dt: float = DT) -> Array:
    """Zero-phase 4th-order Butterworth low-pass (forward-backward: 8th-order magnitude)."""
    sos = butter(4, fc, fs=1.0 / dt, output='sos')
    return np.asarray(sosfiltfilt(sos, np.asarray(x, dtype=np.float64)))


def settling_time(t: Array, x: Array, target: float, band: float, t0: float) -> float:
    """Time from ``t0`` until ``x`` stays within ``target ± band`` to the end of ``t``
    (``inf`` when it is outside at the end)."""
    sel = t >= t0
    outside = np.abs(x[sel] - target) > band
    if not outside.any():
        return 0.0
    last = int(np.nonzero(outside)[0][-1])
    if last == outside.size - 1:
        return math.inf
    return float(t[sel][last + 1] - t0)


def overshoot(x: Array, target: float, x0: float) -> float:
    """Largest excursion of ``x`` beyond ``target`` on the side away from ``x0`` [same unit]."""
    side = 1.0 if target >= x0 else -1.0
    return max(0.0, float(np.max(side * (x - target))))


def _on_off(tr: Trace) -> tuple[int, int]:
    on = int(np.argmax(tr.enabled))
    if not tr.enabled[on]:
        raise ValueError(f'{tr.name}: force control was never enabled')
    off = np.nonzero(~tr.enabled[on:])[0]
    return on, on + int(off[0]) if off.size else tr.t.size


def tracking_metrics(tr: Trace) -> dict[str, float]:
    """Settling time, overshoot and steady-state error of the enable transient (docstring)."""
    on, off = _on_off(tr)
    r = tr.reference
    t, f = tr.t, lowpass(tr.force)
    t_on, t_end = float(t[on]), float(t[off - 1]) - FILTER_EDGE
    w = (t >= t_on) & (t <= t_end)
    f0 = float(tr.force[on])
    ov = overshoot(f[w], r, f0)
    ss = (t >= t_on + SS_START) & (t <= t_end)
    return {'t_on': t_on, 'force_at_enable': f0,
            'settling_time': settling_time(t[w], f[w], r, 0.02 * r, t_on),
            'overshoot': ov / r, 'overshoot_of_step': ov / max(abs(r - f0), 1e-9),
            'peak_error': float(np.max(np.abs(f[w] - r))) / r,
            'ss_error_rms': float(np.sqrt(np.mean((f[ss] - r) ** 2))) / r,
            'ss_error_rms_raw': float(np.sqrt(np.mean((tr.force[ss] - r) ** 2))) / r,
            'ss_window': float(t_end - t_on - SS_START)}


def open_loop_step_error(h: float = STEP_H) -> float:
    """Uncontrolled force change [N] for a surface step ``h``: process and robot in series."""
    return h * LOOP.k_d * LOOP.k_r / (LOOP.k_d + LOOP.k_r)


def disturbance_metrics(tr: Trace) -> dict[str, float]:
    """Rejection of the surface step (docstring)."""
    on, off = _on_off(tr)
    r = tr.reference
    t, f = tr.t, lowpass(tr.force)
    idx = np.nonzero((tr.y >= WELD_START_Y + STEP_S) & tr.enabled)[0]
    if not idx.size:
        raise ValueError(f'{tr.name}: the TCP never reached the step at s = {STEP_S} m')
    t_step = float(t[idx[0]])
    t_end = float(t[off - 1]) - FILTER_EDGE
    w = (t >= t_step) & (t <= t_end)
    tw, fw = t[w], f[w]
    return {'t_step': t_step,
            'disturbance_settling_time': settling_time(tw, fw, r, 0.05 * r, t_step),
            'disturbance_settling_time_5pct_of_open_loop': settling_time(
                tw, fw, r, 0.05 * open_loop_step_error(), t_step),
            'disturbance_peak': float(np.max(np.abs(fw - r))) / r,
            'open_loop_step_error': open_loop_step_error() / r}


def _osc(t: Array, x: Array) -> float:
    """Half the peak-to-peak of ``x`` after removing its least-squares line."""
    p = np.polyfit(t - t[0], x, 1)
    d = x - np.polyval(p, t - t[0])
    return 0.5 * float(np.ptp(d))


def stability_metrics(tr: Trace) -> dict[str, float]:
    """Oscillation of the force in the last two seconds of the run (docstring)."""
    t, f, r = tr.t, tr.force, tr.reference
    last = t > t[-1] - 1.0
    prev = (t > t[-1] - 2.0) & ~last
    return {'osc_last': _osc(t[last], f[last]) / r, 'osc_prev': _osc(t[prev], f[prev]) / r,
            'final_error': float(np.max(np.abs(f[last | prev] - r))) / r,
            'faults': float(tr.faults),
            'correction_final': float(tr.correction[-1])}


def is_stable(m: dict[str, float], r: float) -> bool:
    """The stability criterion of the module docstring."""
    return (m['faults'] == 0 and m['final_error'] < 0.02
            and m['osc_last'] * r <= max(m['osc_prev'] * r, OSC_FLOOR)
            and m['osc_last'] < OSC_MAX)


# ---------------------------------------------------------------------------------------------
# Pure checks of the tools (fast)


def test_lowpass_removes_the_spindle_vibration_and_keeps_the_slow_force():
    t = np.arange(0.0, 6.0, DT)
    slow = 7000.0 + 200.0 * np.sin(2 * np.pi * 0.5 * t)
    vib = 7000.0 * (0.03 * np.sin(2 * np.pi * 25 * t) + 0.01 * np.sin(2 * np.pi * 50 * t))
    out = lowpass(slow + vib)
    core = (t > 1.0) & (t < 5.0)
    assert np.max(np.abs(out - slow)[core]) < 1.0          # 280 N of vibration -> < 1 N
    assert np.max(np.abs(lowpass(vib)[core])) < 0.01 * 7000 * 0.04 * 1e-3 * 1e3


def test_settling_time_and_overshoot_of_a_second_order_step_match_the_closed_forms():
    zeta, wn = 0.5, 2 * np.pi * 2.0
    t = np.arange(0.0, 5.0, 1e-4)
    wd = wn * math.sqrt(1 - zeta ** 2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta ** 2)
    assert overshoot(y, 1.0, 0.0) == pytest.approx(
        math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), rel=1e-6)
    assert overshoot(2.0 - y, 1.0, 2.0) == pytest.approx(overshoot(y, 1.0, 0.0))
    # 2 % settling lies between the envelope bound and the envelope bound one period earlier.
    ts = settling_time(t, y, 1.0, 0.02, 0.0)
    env = -math.log(0.02 * math.sqrt(1 - zeta ** 2)) / (zeta * wn)
    assert env - 2 * math.pi / wd < ts <= env
    assert settling_time(t[t < 0.1], y[t < 0.1], 1.0, 0.02, 0.0) == math.inf


def test_scaled_stiffness_scales_the_slope_and_keeps_the_operating_force():
    base = ProcessParams()
    d = base.pin_length + base.nl_shoulder_depth_ref
    f0, k0 = _static_part(base, d, 0.0, 0.0)
    nominal = {f: getattr(base, f) for f in ('model', 'nl_shoulder_force_ref',
                                             'nl_force_shoulder_contact')}
    for scale in (0.5, 2.0):
        p = replace(base, **scaled_stiffness(nominal, scale))
        f, k = _static_part(p, d, 0.0, 0.0)
        assert f == pytest.approx(f0, rel=1e-12)
        assert k == pytest.approx(scale * k0, rel=1e-12)
        # Slope at another shoulder plunge scales too.
        k_low = _static_part(p, d - 0.5 * base.nl_shoulder_depth_ref, 0.0, 0.0)[1]
        assert k_low == pytest.approx(
            scale * _static_part(base, d - 0.5 * base.nl_shoulder_depth_ref, 0.0, 0.0)[1])
    with pytest.raises(ValueError, match="model = 'linear': scaling is for 'nonlinear'"):
        scaled_stiffness({**nominal, 'model': 'linear'}, 0.5)


def _synthetic(amplitude: Any) -> Trace:
    t = np.arange(0.0, 4.0, DT)
    f = 7000.0 + amplitude(t) * np.sin(2 * np.pi * 9.0 * t) + 5.0 * t   # slow drift is no cycle
    return Trace(name='synthetic', t=t, force=f, enabled=np.ones(t.size, bool),
                 correction=np.zeros(t.size), y=np.zeros(t.size), reference=7000.0, faults=0,
                 saturated_cycles=0)


def test_stability_criterion_flags_growing_and_sustained_oscillations_only():
    decaying = stability_metrics(_synthetic(lambda t: 400.0 * np.exp(-2.0 * t)))
    growing = stability_metrics(_synthetic(lambda t: 0.5 * np.exp(1.0 * t)))
    sustained = stability_metrics(_synthetic(lambda t: 60.0 + 0.0 * t))
    assert is_stable(decaying, 7000.0)
    assert growing['osc_last'] < OSC_MAX           # small, but growing: flagged
    assert growing['osc_last'] > growing['osc_prev'] and not is_stable(growing, 7000.0)
    assert sustained['osc_last'] == pytest.approx(60.0 / 7000.0, rel=0.15)
    assert not is_stable(sustained, 7000.0)
    assert not is_stable({**decaying, 'faults': 1.0}, 7000.0)


def _corrections_applied(delay: int) -> list[float]:
    robot = load_robot_params()
    params = build(TrajectoryParams, {'correction_delay_cycles': delay,
                                      'correction_rate_max': (1.0, 1.0, 1.0)})
    prog = load_program(program_path('short_weld.yaml', ()))
    q0 = np.array(resolve('short_weld').params['robot_plant']['initial_q'])
    state = trajectory_init(robot, params, check_program(robot, prog, params, q0), q0)
    out_z = []
    for k in range(12):
        c = np.array([0.0, 0.0, 1e-4 * k]) if k % 3 else None   # some cycles bring none
        out, state = trajectory_step(robot, params, state, t=k * DT, correction_T=c,
                                     q_motor=None)
        out_z.append(float(out.correction_T[2]))
    return out_z


def test_correction_delay_cycles_applies_each_correction_that_many_cycles_later():
    base = _corrections_applied(0)
    assert base[1] == pytest.approx(1e-4) and base[3] == base[2]   # held when none arrives
    for n in (1, 2):
        delayed = _corrections_applied(n)
        assert delayed[:n] == [0.0] * n
        assert delayed[n:] == base[:-n]


def test_correction_delay_cycles_is_validated_with_its_range():
    with pytest.raises(ValueError, match=r'correction_delay_cycles.*6.*\[0, 5\]'):
        build(TrajectoryParams, {'correction_delay_cycles': 6})


def test_short_disturbance_scenario_has_the_1_mm_step_40_mm_into_a_100_mm_weld():
    sc = resolve('short_disturbance')
    proc = sc.build('fsw_process')[0]
    assert proc.profile_feature_start == (STEP_S,) and proc.profile_feature_height == (STEP_H,)
    assert proc.profile_feature_length == (0.0,)
    assert proc.profile_origin_xy == (1.80, WELD_START_Y)
    weld = [m for m in load_program(sc.program).motions if m.label == 'weld']
    assert len(weld) == 1 and weld[0].X_WT is not None
    assert weld[0].X_WT[1, 3] - WELD_START_Y == pytest.approx(0.100)


# ---------------------------------------------------------------------------------------------
# Closed loop on the whole cell (direct runs; ~5 s of wall time each)


@pytest.fixture(scope='module')
def weld():
    return {law: simulate('short_weld', [f'force_controller.law:={law}'])
            for law in ('robust', 'pi')}


# Finding: with the surface evaluated at the tool axis only, the tool-plate
# contact bounced at ~60 Hz at the sharp 1 mm step edge (raw process force 0.3-13.5 kN) and the
# F/T reading crossed the 12 kN force_limit. The process now takes the surface as the mean over
# the 20 mm shoulder diameter (fsw_process.shoulder_averaged_surface, default on): the step is a
# 20 mm ramp in plunge depth, so the step runs with the default force_limit.


@pytest.fixture(scope='module')
def step():
    return {law: simulate('short_disturbance', [f'force_controller.law:={law}'],
                          after_step=2.3) for law in ('robust', 'pi')}


def _table(weld: dict[str, Trace], step: dict[str, Trace]) -> dict[str, dict[str, float]]:
    return {law: {**tracking_metrics(weld[law]), **disturbance_metrics(step[law])}
            for law in ('robust', 'pi')}


def _print(table: dict[str, dict[str, float]]) -> None:
    keys = list(table['robust'])
    print('\nmetric'.ljust(46) + 'robust'.rjust(12) + 'pi'.rjust(12))
    for k in keys:
        print(k.ljust(45) + f'{table["robust"][k]:12.5g}{table["pi"][k]:12.5g}')


@pytest.mark.slow
def test_force_settles_within_spec_without_overshoot_after_force_control_is_enabled(weld):
    m = tracking_metrics(weld['robust'])
    assert weld['robust'].faults == 0
    assert m['settling_time'] <= SPEC.settling_time, m
    assert m['overshoot'] <= SPEC.overshoot, m


@pytest.mark.slow
def test_on_the_real_robot_the_force_settles_within_the_disturbance_settling_time():
    """The plant as shipped: its counterbalance lifts the tool 1 mm in the position-controlled
    plunge (force control starts at ~4.4 kN, not ~6 kN) and its links and bearings soften the
    TCP by 10 %: a large-signal start the 0.6 s spec is not written for; the force is within
    2 % by the disturbance settling time, without overshoot beyond the spec."""
    trace = simulate('short_weld', real=True)
    m = tracking_metrics(trace)
    print(f"\nreal robot: force at enable {m['force_at_enable']:.0f} N, settling "
          f"{m['settling_time']:.3f} s, overshoot {100 * m['overshoot']:.1f} %")
    assert trace.faults == 0
    assert m['force_at_enable'] < 0.8 * 7000.0
    assert m['settling_time'] <= SPEC.disturbance_settling_time, m
    assert m['overshoot'] <= SPEC.overshoot, m
    assert m['ss_error_rms'] < 0.01, m


@pytest.mark.slow
def test_steady_state_error_rms_of_the_filtered_force_is_below_1_percent(weld):
    m = tracking_metrics(weld['robust'])
    assert m['ss_window'] > 3.5
    assert m['ss_error_rms'] < 0.01, m
    # The vibration is really there (a few % of F) and it is the filter that removes it.
    assert m['ss_error_rms_raw'] > 2 * m['ss_error_rms']


@pytest.mark.slow
def test_one_mm_surface_step_is_back_inside_5_percent_within_the_specified_time(step):
    m = disturbance_metrics(step['robust'])
    assert step['robust'].faults == 0
    # The step does disturb the force: without correction it would leave the +-5 % band.
    assert m['open_loop_step_error'] > 0.05
    assert m['disturbance_peak'] > 0.0
    assert m['disturbance_settling_time'] <= SPEC.disturbance_settling_time, m
    # The correction absorbed the step: the tool moved back by about its height.
    assert step['robust'].correction[-1] - step['robust'].correction[0] == pytest.approx(
        -STEP_H, abs=0.3e-3)


@pytest.mark.slow
def test_one_mm_step_is_rejected_within_the_spec_with_the_default_force_limit(step):
    for law, tr in step.items():
        m = disturbance_metrics(tr)
        # From the shoulder's first touch of the step (axis R before it) to 0.1 s past it.
        R = 0.5 * float(ProcessParams().shoulder_diameter)
        edge = tr.enabled & (tr.y >= WELD_START_Y + STEP_S - R) & (tr.t < m['t_step'] + 0.1)
        print(f'{law}: faults {tr.faults}, force over the step edge '
              f'{np.min(tr.force[edge]):.0f}..{np.max(tr.force[edge]):.0f} N '
              f'(reference {tr.reference:.0f} N), peak {m["disturbance_peak"] * 100:.2f} %, '
              f'back inside 5 % after {m["disturbance_settling_time"]:.3f} s')
        assert tr.faults == 0, law
        assert np.max(tr.force[edge]) < 12000.0, (law, np.round(tr.force[edge]))
        assert np.min(tr.force[edge]) > 0.5 * tr.reference, (law, np.round(tr.force[edge]))
        assert m['disturbance_settling_time'] <= SPEC.disturbance_settling_time, (law, m)


# Measured in closed loop (bench/bench_closed_loop.py), nominal
# short_weld / short_disturbance with vibration on. The RST's regulation pair is the fastest
# that keeps every margin at every corner of the box (regulation_poles: fastest_robust,
# w_reg = 3.98 rad/s, limited by the modulus margin at k_d_lo/c_d_hi/k_r_hi/12 ms); the naive
# PI is Ziegler-Nichols on the nominal model only (unstable at 7 of the 32 corners). The RST
# settles faster after enable (0.26 s vs 1.57 s), overshoots less (1.9 % vs 5.5 %), has a 30x
# lower steady-state error (0.021 % vs 0.63 %: the PI has no roll-off, feeds the 25 Hz
# vibration into the correction and rides the correction rate limit), keeps the step (seen
# through the shoulder: a 2.4 s ramp of the surface) to a lower peak (1.06 % vs 2.6 %), stays
# inside 5 % of the open-loop error after the TCP reaches the step where the PI needs 1.65 s,
# and never saturates. With the pair that just meets disturbance_settling_time
# (regulation_poles: spec, w_reg = 3.33 rad/s) the PI was faster on that tail (1.65 s vs
# 1.69 s): the type-2 RST undershoots by 90 N when the ramp ends, the band is 83 N.
RST_WINS = ('settling_time', 'overshoot', 'ss_error_rms', 'disturbance_peak')
# Seen through the 20 mm shoulder the step is a 2.4 s ramp that neither law lets out of the
# +-5 % band: both settling times are 0 s, so this one is compared as "not worse".
RST_NOT_WORSE = ('disturbance_settling_time',)
# Every metric of the table: the rest are the context of the runs (t_on, force_at_enable,
# t_step, ss_window, open_loop_step_error), and disturbance_settling_time, 0 s for both laws
# (RST_NOT_WORSE).
ALL_METRICS = RST_WINS + ('peak_error', 'disturbance_settling_time_5pct_of_open_loop',
                          'overshoot_of_step', 'ss_error_rms_raw')


@pytest.mark.slow
def test_designed_controller_beats_naive_pi_on_tracking_steady_state_and_step(weld, step):
    table = _table(weld, step)
    _print(table)
    for k in RST_WINS:
        assert table['robust'][k] < table['pi'][k], (k, table)
    for k in RST_NOT_WORSE:
        assert table['robust'][k] <= table['pi'][k], (k, table)
    assert weld['robust'].saturated_cycles == 0 < weld['pi'].saturated_cycles
    assert step['robust'].saturated_cycles == 0 < step['pi'].saturated_cycles


@pytest.mark.slow
def test_designed_controller_beats_naive_pi_on_every_metric(weld, step):
    table = _table(weld, step)
    _print(table)
    context = {'t_on', 'force_at_enable', 't_step', 'ss_window', 'open_loop_step_error'}
    assert set(table['robust']) == set(ALL_METRICS) | set(RST_NOT_WORSE) | context
    for k in ALL_METRICS:
        assert table['robust'][k] < table['pi'][k], (k, table)
    for k in RST_NOT_WORSE:
        assert table['robust'][k] <= table['pi'][k], (k, table)


@pytest.mark.slow
@pytest.mark.parametrize('case', ['stiffness x0.5', 'stiffness x2', 'one extra RSI cycle'])
def test_loop_stays_stable_without_limit_cycle(case):
    over = [NO_VIBRATION]
    scale = {'stiffness x0.5': 0.5, 'stiffness x2': 2.0}.get(case, 1.0)
    if case == 'one extra RSI cycle':
        over.append('trajectory_generator.correction_delay_cycles:=1')
    tr = simulate('short_weld', over, stiffness_scale=scale, after_enable=4.0)
    m = stability_metrics(tr)
    print(case, m)
    assert is_stable(m, tr.reference), m
