"""Process phases detected from the motion (docs/architecture.md §3 ``/fsw/phase``).

``approach`` → ``plunge`` (first contact: pin, then shoulder) → ``dwell`` (shoulder in contact,
plunge rate below ``phase_axial_speed``) → ``weld`` (travel speed above
``phase_traverse_speed``; back to ``dwell`` below half of it) → ``retract`` (from dwell or weld:
withdrawing faster than ``phase_retract_speed`` with the shoulder out of contact; held until
contact is lost) → ``done`` (out of contact after a dwell or weld). A plunge that loses contact
goes back to ``approach``; a new contact after ``done`` starts a new ``plunge``. A plunge goes
straight to ``weld`` when the tool travels with at least half the pin immersed (travel at first
contact, e.g. an inclined approach, is still the plunge); a plunge never becomes a retract (a
robot oscillating while plunging) and a dwell never returns to ``plunge``.

The transitions are memoryless given the previous phase and are applied until a fixed point, so
the phase at an instant does not depend on the step size (chunked == whole).
"""

from __future__ import annotations

from fsw_process_model.params import ProcessParams

PHASES = ('approach', 'plunge', 'dwell', 'weld', 'retract', 'done')


def _transition(params: ProcessParams, phase: str, in_contact: bool, depth: float,
                rate: float, travel_speed: float) -> str:
    L = params.pin_length
    if not in_contact:
        if phase in ('approach', 'plunge'):
            return 'approach'
        return 'done'
    withdrawing = rate < -params.phase_retract_speed and depth < L
    if phase in ('approach', 'done'):
        return 'plunge'
    if phase == 'plunge':
        if travel_speed > params.phase_traverse_speed and depth > 0.5 * L:
            return 'weld'
        if depth > L and rate < params.phase_axial_speed:
            return 'dwell'
        return 'plunge'
    if phase == 'dwell':
        if withdrawing:
            return 'retract'
        if travel_speed > params.phase_traverse_speed:
            return 'weld'
        return 'dwell'
    if phase == 'weld':
        if withdrawing:
            return 'retract'
        if travel_speed < 0.5 * params.phase_traverse_speed:
            return 'dwell'
        return 'weld'
    return 'retract'


def next_phase(params: ProcessParams, phase: str, *, in_contact: bool, depth: float,
               rate: float, travel_speed: float) -> str:
    """Phase after observing the motion at one instant.

    Parameters
    ----------
    params : ProcessParams
    phase : str
        Previous phase, one of :data:`PHASES`.
    in_contact : bool
        Tool tip inside the material over the plate.
    depth, rate : float
        Plunge depth δ [m] and its rate [m/s].
    travel_speed : float
        Tool speed perpendicular to its axis [m/s].

    Returns
    -------
    str
        The new phase (fixed point of the transitions).
    """
    if phase not in PHASES:
        raise ValueError(f'phase = {phase!r} is not one of {", ".join(PHASES)}')
    for _ in range(len(PHASES)):
        new = _transition(params, phase, in_contact, depth, rate, travel_speed)
        if new == phase:
            break
        phase = new
    return phase
