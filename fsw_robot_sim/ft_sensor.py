"""Six-axis force/torque sensor between flange and spindle (thesis §4.4, §5.3).

The sensor measures the wrench the spindle side exerts on it, expressed in the sensor frame S
about its origin. With the process wrench ``F_T_T`` on the tool (tool frame, about the TCP) and
the spindle head weight (payload mass ``m``, COM ``c`` in the flange frame), the true value is::

    f_S = R_ST f_T (+ m R_SW g)
    t_S = R_ST t_T + p_ST × (R_ST f_T) (+ c_S × (m R_SW g))       (weight only if uncompensated)

Inertial forces of the spindle head are neglected (welding speeds of mm/s). The measurement adds
a constant bias and white Gaussian noise, then a first-order low-pass filter sampled every
``dt`` (exact discretisation ``y ← y + (1 − e^{−dt/τ})(u − y)``).

Noise: sample ``k`` of a run is row ``k mod 4096`` of block ``k // 4096``, a block being 4096 × 6
standard normals from a PCG64 generator seeded with ``SeedSequence([seed, block])``. So the
noise is a pure function of ``(seed, k)``: runs are reproducible from the seed, chunked runs
equal whole runs, and a state (which holds only ``k``) can be stepped twice with the same
result. Blocks are cached; a sample costs a row lookup instead of restoring a generator state
(~10 µs per sample, measured in bench/bench_plant.py's profile).

This module is a pure core (numpy).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
import math

import numpy as np
from numpy.typing import NDArray

from launch_scripts.common.frozen import frozen_new

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FtSensorModel:
    """Fixed geometry and noise of the sensor (built from the description and plant params).

    Attributes
    ----------
    R_ST, p_ST : ndarray
        Tool pose in the sensor frame.
    payload_mass : float
        Mass beyond the sensor [kg].
    c_S : ndarray (3,)
        Its COM in the sensor frame [m].
    compensate_weight : bool
        True: the tool weight is subtracted (as after a sensor tare in free space).
    bias : ndarray (6,)
        Constant offset [N, N·m].
    noise_std : ndarray (6,)
        White-noise standard deviation per component [N, N·m].
    cutoff_hz : float
        Low-pass cut-off [Hz]; 0 means no filter.
    """

    R_ST: Array
    p_ST: Array
    payload_mass: float
    c_S: Array
    compensate_weight: bool
    bias: Array
    noise_std: Array
    cutoff_hz: float
    #: Derived: tool-to-sensor wrench map ``[[R_ST, 0], [p_ST× R_ST, R_ST]]`` (6 × 6), the
    #: cross-product matrix of ``c_S``, whether any noise / bias is on and whether the payload
    #: weight enters the measurement (then ``R_WS`` is needed).
    W_ST: Array = field(init=False, repr=False, compare=False)
    C_S: Array = field(init=False, repr=False, compare=False)
    noisy: bool = field(init=False, repr=False, compare=False)
    biased: bool = field(init=False, repr=False, compare=False)
    weighs_payload: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        W = np.zeros((6, 6))
        W[:3, :3] = W[3:, 3:] = self.R_ST
        W[3:, :3] = _skew(self.p_ST) @ self.R_ST
        object.__setattr__(self, 'W_ST', W)
        object.__setattr__(self, 'C_S', _skew(self.c_S))
        object.__setattr__(self, 'noisy', bool(np.any(self.noise_std != 0.0)))
        object.__setattr__(self, 'biased', bool(np.any(self.bias != 0.0)))
        object.__setattr__(self, 'weighs_payload',
                           not self.compensate_weight and self.payload_mass > 0.0)


@dataclass(frozen=True)
class FtSensorState:
    """Filter output [N, N·m], noise seed and index of the next noise sample."""

    y: Array
    seed: int
    sample: int = 0


_BLOCK = 4096


@lru_cache(maxsize=64)
def _noise_block(seed: int, block: int) -> Array:
    """Standard normals (4096, 6) of block ``block`` of the stream ``seed`` (read-only)."""
    gen = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, block])))
    out = gen.standard_normal((_BLOCK, 6))
    out.flags.writeable = False
    return out


def noise_sample(seed: int, k: int) -> Array:
    """Standard-normal noise vector (6,) of sample ``k`` of stream ``seed`` (read-only view)."""
    if k < 0 or seed < 0:
        raise ValueError(f'seed = {seed!r}, k = {k!r} must be >= 0')
    row: Array = _noise_block(seed, k // _BLOCK)[k % _BLOCK]
    return row


def ft_init(seed: int, y0: Array | None = None) -> FtSensorState:
    """Sensor state with filter output ``y0`` (default zeros) and the noise stream ``seed``."""
    if seed < 0:
        raise ValueError(f'seed = {seed!r} must be >= 0')
    return FtSensorState(y=np.zeros(6) if y0 is None else np.array(y0, dtype=np.float64),
                         seed=int(seed))


def _skew(a: Array) -> Array:
    """Cross-product matrix: ``_skew(a) @ b == a × b``."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def true_wrench(m: FtSensorModel, F_T_T: Array, R_WS: Array | None,
                gravity_W: Array) -> Array:
    """Noise-free wrench in the sensor frame about its origin [N, N·m] (see module doc).

    ``R_WS`` (sensor orientation in the world) may be None when ``m.weighs_payload`` is
    False (the weight is compensated or zero, so the orientation does not enter).
    """
    u: Array = m.W_ST @ F_T_T
    if m.weighs_payload:
        if R_WS is None:
            raise ValueError(f'R_WS = None, but the payload weight ({m.payload_mass} kg, not '
                             'compensated) needs the sensor orientation: give a 3 x 3 rotation')
        w = m.payload_mass * (R_WS.T @ gravity_W)
        u[:3] += w
        u[3:] += m.C_S @ w
    return u


def ft_step(m: FtSensorModel, state: FtSensorState, *, F_T_T: Array, R_WS: Array | None,
            gravity_W: Array, dt: float) -> tuple[Array, FtSensorState]:
    """One sensor sample: measured ``F_S_S`` (6,) and the new state.

    ``state`` is not modified.
    """
    if not dt > 0.0:
        raise ValueError(f'dt = {dt!r} must be > 0 [s]')
    u = true_wrench(m, F_T_T, R_WS, gravity_W)
    if m.biased:
        u += m.bias
    if m.noisy:
        k = state.sample
        u += m.noise_std * _noise_block(state.seed, k // _BLOCK)[k % _BLOCK]
    if m.cutoff_hz > 0.0:
        a = 1.0 - math.exp(-2.0 * math.pi * m.cutoff_hz * dt)
        u -= state.y
        u *= a
        u += state.y
        y = u
    else:
        y = u
    return y, frozen_new(FtSensorState, {'y': y, 'seed': state.seed, 'sample': state.sample + 1})
