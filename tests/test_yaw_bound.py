"""How close the tractor comes to the best any controller could do out of the paper's 15 deg yaw.

The vehicle starts on the centreline heading 15 deg off it, so it drifts sideways until its heading
is back along the row. The fastest way to turn it back is the steering wheel turned towards the row
at its rate limit from the first instant, up to its angle limit: by the comparison principle that
gives the smallest heading at every instant, hence the smallest drift at the first peak. Any
controller's max |lateral deviation| is at least that drift, whatever it does afterwards. The
figure comes from the Tractor's own parameters (its model.toml defaults), not from the simulation."""
from __future__ import annotations

import math

import pytest

from orchestrator.fmus import start_values
from orchestrator.runs import run_scenario
from orchestrator.scenarios import load_scenario


def first_peak_drift(yaw0: float, speed: float, wheelbase: float, rate_max: float, angle_max: float,
                     time_constant: float, dt: float = 1e-4) -> float:
    """Sideways drift (m) until the heading is back along the row, the wheel turned at its limits
    (the actuator: first-order lag towards the command, rate and angle limited, as plant/*.mo)."""
    psi, y, delta = yaw0, 0.0, 0.0
    while psi > 0.0:
        rate = max(-rate_max, (-angle_max - delta) / time_constant)
        delta = max(-angle_max, delta + rate * dt)
        # midpoint steps: the drift is accurate to well under a millimetre at this dt
        psi_mid = psi + 0.5 * dt * speed / wheelbase * math.tan(delta)
        y += speed * math.sin(psi_mid) * dt
        psi += dt * speed / wheelbase * math.tan(delta)
    return y


def tractor_bound(scenario) -> float:
    p = {**start_values("Tractor"), **scenario.vehicle}
    return first_peak_drift(p["yaw0"], scenario.speed, p["wheelbase"], p["steering_rate_max"], p["steering_limit"],
                            p["steering_time_constant"])


def test_the_bound_is_the_analytic_turn_when_the_wheel_turns_instantly():
    """With no rate limit the wheel is at its limit at once: a circle of radius L / tan(angle_max),
    whose drift out of yaw0 is R (1 - cos yaw0)."""
    yaw0, L, limit = math.radians(15), 1.8, math.radians(40)
    drift = first_peak_drift(yaw0, 0.8, L, rate_max=1e9, angle_max=limit, time_constant=1e-9, dt=1e-5)
    assert drift == pytest.approx(L / math.tan(limit) * (1 - math.cos(yaw0)), rel=1e-3)


@pytest.mark.parametrize("case", ["yaw", "yaw-missing"])
def test_robust_mode_on_the_tractor_is_within_2cm_of_the_yaw_bound(case):
    """The bound is 20.2 cm for issue 4's tractor at 0.8 m/s (30 deg/s, 40 deg, 1.8 m, 0.2 s): over the
    14 cm the paper claims for its point vehicle. Robust mode stays within 2 cm of it (measured
    21.1 cm, seed 1); a run below it would mean the plant turns faster than its limits allow."""
    scenario = load_scenario(case)
    bound = tractor_bound(scenario)
    assert bound == pytest.approx(0.2018, abs=0.002)
    got = run_scenario(scenario, None, plant="tractor", mode="robust", seed=1).summary["max_abs_lateral_deviation"]
    assert bound <= got <= bound + 0.02, (got, bound)
