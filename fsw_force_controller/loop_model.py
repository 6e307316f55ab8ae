"""Linear model of the force loop with its uncertainty box (thesis §5.3.2).

The chain from the RSI correction ``c`` (tool axis, m, +z_T deeper) to the measured axial force
``y`` (N) is

    c --[delay τ]--> [robot position loop G_r] --x_n--> [contact H_c] --F--> [F/T G_f] --> y

- ``G_r(s) = ω_r² / (s² + 2 ζ_r ω_r s + ω_r²)``: the position-controlled robot moves its nominal
  (motor-side) tool position ``x_n`` toward the corrected path (identified in §5.4);
- ``H_c(s) = k_r (k_d + c_d s) / (k_r + k_d + c_d s)``: the robot's TCP compliance ``1/k_r`` in
  series with the process (stiffness ``k_d`` and damping ``c_d`` of the axial force in plunge
  depth): ``F = (k_d + c_d s) (x_n + w − F / k_r)`` with ``w`` the surface disturbance (a raise of
  the plate surface by ``w`` increases the plunge depth by ``w``);
- ``G_f(s) = 1 / (1 + s / ω_f)``: the F/T sensor's low-pass filter.

The delay is an integer number of controller periods ``n_d = ceil(τ / T_s)``. The rational part
is discretised with a zero-order hold at the controller period ``T_s`` (the correction is held
over one RSI cycle). Polynomials are in ``q⁻¹`` (numpy arrays of coefficients, lag 0 first).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import itertools
import math
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

from launch_scripts.common.paramspec import build, load_params_file, param, specs

Array = NDArray[np.float64]

#: Keys read from the other parts' params files when present: (file, node, key) -> our field.
FOREIGN_KEYS: tuple[tuple[str, str, str, str], ...] = (
    ('process_aa6061.yaml', 'fsw_process', 'lin_stiffness', 'k_d'),
    ('process_aa6061.yaml', 'fsw_process', 'lin_damping', 'c_d'),
)


def scipy_signal() -> Any:
    """scipy.signal, imported when first needed (~1 s: a node whose design is cached never
    needs it)."""
    from scipy import signal
    return signal


@dataclass(frozen=True)
class LoopParams:
    """Nominal loop model and its uncertainty box (each ``*_lo``/``*_hi`` pair is one axis)."""

    k_d: float = param(3.5e6, unit='N/m', lo=1.0e5, hi=1.0e8, desc='nominal process stiffness '
                       'dF_axial/d(plunge depth)',
                       source='[est: process_aa6061.yaml lin_stiffness, a few kN/mm]')
    k_d_lo: float = param(1.75e6, unit='N/m', lo=1.0e5, hi=1.0e8, desc='process stiffness, lower '
                          'corner', source='[est: nominal x0.5]')
    k_d_hi: float = param(7.0e6, unit='N/m', lo=1.0e5, hi=1.0e8, desc='process stiffness, upper '
                          'corner', source='[est: nominal x2]')
    c_d: float = param(1.0e5, unit='N*s/m', lo=0.0, hi=1.0e7, desc='nominal process damping '
                       'dF_axial/d(plunge rate)',
                       source='[est: process_aa6061.yaml lin_damping, ~30 ms lag]')
    c_d_lo: float = param(3.0e4, unit='N*s/m', lo=0.0, hi=1.0e7, desc='process damping, lower '
                          'corner', source='[est: nominal /3]')
    c_d_hi: float = param(3.0e5, unit='N*s/m', lo=0.0, hi=1.0e7, desc='process damping, upper '
                          'corner', source='[est: nominal x3]')
    k_r: float = param(3.15e6, unit='N/m', lo=1.0e5, hi=1.0e9, desc='nominal robot TCP '
                       'stiffness along the tool axis', source='[est: 1/(z_T J K^-1 J^T z_T) of '
                       'robot_kr500_2mt.yaml at WELD_POSTURE_Q; 1-5 N/um docs/parameters.md]')
    k_r_lo: float = param(1.0e6, unit='N/m', lo=1.0e5, hi=1.0e9, desc='robot TCP stiffness, lower '
                          'corner', source='[est: docs/parameters.md range]')
    k_r_hi: float = param(5.0e6, unit='N/m', lo=1.0e5, hi=1.0e9, desc='robot TCP stiffness, upper '
                          'corner', source='[est: docs/parameters.md range]')
    delay: float = param(0.008, unit='s', lo=0.0, hi=0.1, desc='nominal RSI/IPO dead time from '
                         'correction to motion', source='[est: 2 RSI cycles, ROS task 1-3]')
    delay_lo: float = param(0.004, unit='s', lo=0.0, hi=0.1, desc='dead time, lower corner',
                            source='[est: 1 RSI cycle]')
    delay_hi: float = param(0.012, unit='s', lo=0.0, hi=0.1, desc='dead time, upper corner',
                            source='[est: 3 RSI cycles]')
    robot_bandwidth: float = param(9.2, unit='Hz', lo=0.5, hi=100.0, desc='nominal natural '
                                   'frequency of the correction->displacement response',
                                   source='[thesis §5.4: identified, displacement_experiment '
                                   'PRBS free space]')
    robot_bandwidth_lo: float = param(7.0, unit='Hz', lo=0.5, hi=100.0, desc='robot bandwidth, '
                                      'lower corner', source='[est: -25 %]')
    robot_bandwidth_hi: float = param(13.0, unit='Hz', lo=0.5, hi=100.0, desc='robot bandwidth, '
                                      'upper corner', source='[est: 11.9 Hz identified in '
                                      'contact, +10 %]')
    robot_damping: float = param(0.3, unit='1', lo=0.05, hi=5.0, desc='damping ratio of the '
                                 'correction->displacement response',
                                 source='[thesis §5.4: identified 0.31 free space, 0.40 in '
                                 'contact]')
    sensor_cutoff: float = param(100.0, unit='Hz', lo=1.0, hi=5000.0, desc='F/T sensor low-pass '
                                 'cut-off', source='[est: typical F/T firmware filter]')

    def check(self) -> None:
        """Refuse a box that does not contain its nominal value."""
        for name in ('k_d', 'c_d', 'k_r', 'delay', 'robot_bandwidth'):
            lo, nom, hi = (getattr(self, name + '_lo'), getattr(self, name),
                           getattr(self, name + '_hi'))
            if not lo <= nom <= hi:
                raise ValueError(f'{name}_lo <= {name} <= {name}_hi must hold; got {lo!r}, '
                                 f'{nom!r}, {hi!r}')


#: The uncertain axes of the box.
BOX_AXES = ('k_d', 'c_d', 'k_r', 'delay', 'robot_bandwidth')


@dataclass(frozen=True)
class Plant:
    """One point of the box: the physical values of the loop."""

    k_d: float
    c_d: float
    k_r: float
    delay: float
    robot_bandwidth: float
    robot_damping: float
    sensor_cutoff: float

    @property
    def k_series(self) -> float:
        """Static gain correction -> force [N/m]: robot and process springs in series."""
        return self.k_r * self.k_d / (self.k_r + self.k_d)

    def label(self) -> str:
        """Short text naming the point."""
        return (f'k_d={self.k_d:.3g} c_d={self.c_d:.3g} k_r={self.k_r:.3g} '
                f'delay={self.delay * 1e3:.1f}ms f_r={self.robot_bandwidth:.3g}Hz')


def nominal(loop: LoopParams) -> Plant:
    """The nominal plant of the box."""
    return Plant(loop.k_d, loop.c_d, loop.k_r, loop.delay, loop.robot_bandwidth,
                 loop.robot_damping, loop.sensor_cutoff)


def corners(loop: LoopParams) -> list[Plant]:
    """The 2^5 corners of the uncertainty box."""
    axes = [(getattr(loop, a + '_lo'), getattr(loop, a + '_hi')) for a in BOX_AXES]
    out = []
    for combo in itertools.product(*axes):
        out.append(Plant(**dict(zip(BOX_AXES, combo)), robot_damping=loop.robot_damping,
                         sensor_cutoff=loop.sensor_cutoff))
    return out


def draws(loop: LoopParams, n: int, seed: int) -> Iterator[Plant]:
    """``n`` plants drawn uniformly in the box (log-uniform for the stiffnesses), seeded."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        vals = []
        for a in BOX_AXES:
            lo, hi = getattr(loop, a + '_lo'), getattr(loop, a + '_hi')
            if a in ('k_d', 'k_r') and lo > 0:
                vals.append(float(math.exp(rng.uniform(math.log(lo), math.log(hi)))))
            else:
                vals.append(float(rng.uniform(lo, hi)))
        yield Plant(**dict(zip(BOX_AXES, vals)), robot_damping=loop.robot_damping,
                    sensor_cutoff=loop.sensor_cutoff)


def continuous_tf(plant: Plant, *, disturbance: bool = False) -> tuple[Array, Array]:
    """Rational part of correction -> measured force, ``(num, den)`` in s (highest power first).

    With ``disturbance=True``: surface raise ``w`` [m] -> measured force (no robot loop).
    """
    wr = 2.0 * math.pi * plant.robot_bandwidth
    wf = 2.0 * math.pi * plant.sensor_cutoff
    num_c = plant.k_r * np.array([plant.c_d, plant.k_d])
    den_c = np.array([plant.c_d, plant.k_r + plant.k_d])
    num_f, den_f = np.array([wf]), np.array([1.0, wf])
    num = np.polymul(num_c, num_f)
    den = np.polymul(den_c, den_f)
    if not disturbance:
        num = np.polymul(num, [wr * wr])
        den = np.polymul(den, [1.0, 2.0 * plant.robot_damping * wr, wr * wr])
    return np.asarray(num, dtype=np.float64), np.asarray(den, dtype=np.float64)


def delay_cycles(delay: float, Ts: float) -> int:
    """Dead time as an integer number of controller periods (rounded up)."""
    return int(math.ceil(delay / Ts - 1e-9))


@dataclass(frozen=True)
class DiscretePlant:
    """``y = q^-d B(q⁻¹)/A(q⁻¹) u``: A monic, B with ``B[0] == 0`` (ZOH), polynomials in q⁻¹."""

    A: Array
    B: Array
    d: int
    Ts: float

    @property
    def Bd(self) -> Array:
        """``q^-d B``: the full numerator including the dead time."""
        return np.concatenate([np.zeros(self.d), self.B])

    def freq(self, w: Array) -> NDArray[np.complex128]:
        """Frequency response at ``w`` [rad/s]."""
        z1 = np.exp(-1j * np.asarray(w) * self.Ts)
        return np.asarray(polyval_q(self.Bd, z1) / polyval_q(self.A, z1))


def polyval_q(p: Array, z1: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Evaluate a polynomial in q⁻¹ at ``z1 = e^{-jωT}``."""
    out = np.zeros_like(z1, dtype=np.complex128)
    for c in p[::-1]:
        out = out * z1 + c
    return out


def polymul_q(*ps: ArrayLike) -> Array:
    """Product of polynomials in q⁻¹ (coefficients lag 0 first)."""
    out = np.array([1.0])
    for p in ps:
        out = np.convolve(out, np.asarray(p, dtype=np.float64))
    return out


def discretize(plant: Plant, Ts: float, *, disturbance: bool = False,
               extra_delay_cycles: int = 0) -> DiscretePlant:
    """ZOH discretisation at ``Ts`` [s]; the dead time becomes ``d`` extra samples."""
    if not Ts > 0.0:
        raise ValueError(f'Ts = {Ts!r} must be > 0 s')
    num, den = continuous_tf(plant, disturbance=disturbance)
    numd, dend, _ = scipy_signal().cont2discrete((num, den), Ts, method='zoh')
    B = np.atleast_1d(np.squeeze(np.asarray(numd, dtype=np.float64)))
    A = np.asarray(dend, dtype=np.float64)
    B = np.concatenate([np.zeros(len(A) - len(B)), B]) / A[0]
    A = A / A[0]
    B[0] = 0.0  # strictly proper continuous part: exact zero up to round-off
    d = 0 if disturbance else delay_cycles(plant.delay, Ts) + extra_delay_cycles
    return DiscretePlant(A=A, B=B, d=d, Ts=Ts)


def scaled(plant: Plant, **changes: float) -> Plant:
    """A copy of ``plant`` with some fields replaced."""
    return replace(plant, **changes)


@dataclass
class LinearLoopSim:
    """Step-by-step simulation of the discrete loop (plant state-space + delay line).

    ``step(u, w)`` takes the correction applied during the coming period and the surface
    disturbance, and returns the measured force (noise-free) at the end of the period.
    """

    plant: DiscretePlant
    dist: DiscretePlant

    def __post_init__(self) -> None:
        self._u = _SS(self.plant.Bd, self.plant.A)
        self._w = _SS(self.dist.B, self.dist.A)

    def step(self, u: float, w: float = 0.0) -> float:
        """Advance one period; return ``y(t + Ts)`` (deviation from the operating point) [N]."""
        return self._u.step(u) + self._w.step(w)


class _SS:
    """Difference equation ``A y = B u`` with ``B[0] == 0``, one sample at a time."""

    def __init__(self, B: Array, A: Array) -> None:
        if B[0] != 0.0:
            raise ValueError('B[0] must be 0 (strictly proper sampled transfer)')
        self.b = np.asarray(B[1:], dtype=np.float64)
        self.a = np.asarray(A[1:], dtype=np.float64)
        self.uh = np.zeros(len(self.b))  # u(t), u(t-1), ...
        self.yh = np.zeros(len(self.a))  # y(t), y(t-1), ...

    def step(self, u: float) -> float:
        """Take ``u(t)``, return ``y(t+1)``."""
        if len(self.uh):
            self.uh = np.roll(self.uh, 1)
            self.uh[0] = u
        y = float(self.b @ self.uh - self.a @ self.yh)
        if len(self.yh):
            self.yh = np.roll(self.yh, 1)
            self.yh[0] = y
        return y


def loop_params_from_dir(config_dir: str | Path,
                         overrides: dict[str, Any] | None = None) -> tuple[LoopParams, list[str]]:
    """Read the box from ``force_controller.yaml`` and nominal values from the other parts.

    Nominal ``k_d``, ``c_d`` (process) and ``k_r`` (robot) come from ``process_aa6061.yaml`` /
    ``robot_kr500_2mt.yaml`` when those files hold the keys of :data:`FOREIGN_KEYS`; the box is
    widened if needed so that it contains them.

    Returns
    -------
    (LoopParams, list of str)
        The parameters and one line per value taken from another file.
    """
    config_dir = Path(config_dir)
    own = load_params_file(config_dir / 'force_controller.yaml', 'force_controller')
    names = set(specs(LoopParams))
    values = {k: v for k, v in own.items() if k in names}
    notes = []
    for fname, node, key, field_name in FOREIGN_KEYS:
        path = config_dir / fname
        if not path.exists():
            continue
        foreign = load_params_file(path, node)
        if key in foreign and isinstance(foreign[key], (int, float)):
            v = float(foreign[key])
            values[field_name] = v
            lo, hi = field_name + '_lo', field_name + '_hi'
            values[lo] = min(float(values.get(lo, v)), v)
            values[hi] = max(float(values.get(hi, v)), v)
            notes.append(f'{field_name} = {v:g} from {fname} [{node}] {key}')
    robot_file = config_dir / 'robot_kr500_2mt.yaml'
    if robot_file.exists():
        v = tcp_axial_stiffness(robot_file)
        values['k_r'] = v
        values['k_r_lo'] = min(float(values.get('k_r_lo', v)), v)
        values['k_r_hi'] = max(float(values.get('k_r_hi', v)), v)
        notes.append(f'k_r = {v:g} from {robot_file.name} (joint stiffness at WELD_POSTURE_Q)')
    if overrides:
        values.update(overrides)
    return build(LoopParams, values, where=str(config_dir)), notes


def tcp_axial_stiffness(robot_file: str | Path) -> float:
    """Robot TCP stiffness [N/m] along the tool axis in the weld posture, from the joint
    stiffnesses ``K`` of the robot's params file: ``1 / (z_T^T (J K⁻¹ Jᵀ)_vv z_T)`` with the
    world-aligned tool Jacobian ``J`` (rigid links, motors locked)."""
    from fsw_robot_sim.description import load_robot_params, WELD_POSTURE_Q
    from fsw_robot_sim.kinematics import fk, jacobian, kinematic_model
    robot = load_robot_params(robot_file)
    km = kinematic_model(robot)
    q = np.array(WELD_POSTURE_Q, dtype=np.float64)
    J = jacobian(km, q)
    C = J @ np.diag(1.0 / np.asarray(robot.joint_stiffness, dtype=np.float64)) @ J.T
    z_T = fk(km, q)[:3, 2]
    return float(1.0 / (z_T @ C[:3, :3] @ z_T))
