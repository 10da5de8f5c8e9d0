"""What no controller can beat: lower bounds on a case's max |lateral deviation| from the plant's limits.

Out of an initial yaw, a vehicle on the centreline drifts sideways until its heading is back along
the row. The fastest way back is the wheel turned towards the row at its rate limit from the first
instant, up to its angle limit: by the comparison principle that gives the smallest heading at
every instant, hence the smallest drift at the first peak, whatever a controller does afterwards.
The Tractor's actuator is a first-order lag towards the command, rate and angle limited
(plant/TractorPlant.mo); its parameters are the FMU's own defaults, with the scenario's overrides.
"""
from __future__ import annotations

import math

from .fmus import start_values


def first_peak_drift(yaw0: float, speed: float, wheelbase: float, rate_max: float, angle_max: float,
                     time_constant: float, dt: float = 1e-4) -> float:
    """Sideways drift (m) out of a yaw of yaw0 (rad) until the heading is back along the row, the wheel
    turned at its limits from a straight start (kinematic single track, rear-axle reference)."""
    psi, y, delta = abs(yaw0), 0.0, 0.0
    if not speed > 0.0:
        return 0.0
    while psi > 0.0:
        rate = max(-rate_max, (-angle_max - delta) / time_constant)
        delta = max(-angle_max, delta + rate * dt)
        turn = dt * speed / wheelbase * math.tan(delta)
        y += speed * math.sin(psi + 0.5 * turn) * dt   # midpoint: well under a millimetre at this dt
        psi += turn
    return y


def lower_bound(scenario, plant: str) -> float | None:
    """The least max |lateral deviation| (m) any controller can reach in this scenario, where this
    module knows one: the tractor starting on straight rows' centreline with a yaw. None otherwise (the
    point vehicle turns at once; a curved centreline may bend towards the vehicle)."""
    if plant != "tractor" or scenario.orchard.get("curve_amplitude", 0.0) or scenario.trunk_map:
        return None
    p = {**start_values("Tractor"), **scenario.vehicle}
    if not p["yaw0"] or p["y0"] or scenario.deviation_from:
        return None
    return first_peak_drift(p["yaw0"], scenario.speed, p["wheelbase"], p["steering_rate_max"], p["steering_limit"],
                            p["steering_time_constant"])
