"""A quadrotor's range from its battery (issue 14): the closed form of QuadrotorSpec against
the sim's own models, flown at hover power until the reserve is reached."""

from __future__ import annotations

import math

import numpy as np
import pytest

from central.process import vehicle_ranges_m
from messages.scenario import MapSpec, QuadBatterySpec, QuadrotorSpec, Scenario, VehicleSpec
from sim.quad_vehicle import battery_params, quadrotor_params
from sim.vehicles.quad_sensors import battery_current_a, discharge_mah
from sim.vehicles.quadrotor import QuadrotorState, rotor_power_w, step


@pytest.mark.parametrize(
    "spec",
    [
        QuadrotorSpec(),
        QuadrotorSpec(mass_kg=0.8, battery=QuadBatterySpec(cells=4, capacity_mah=1500.0)),
        QuadrotorSpec(battery=QuadBatterySpec(internal_resistance_ohm=0.0, reserve_fraction=0.0)),
    ],
)
def test_the_range_equals_a_flight_on_the_sims_battery_model(spec: QuadrotorSpec) -> None:
    """Oracle: the model hovers (its rotors' shaft power from sim/vehicles/quadrotor.py) while
    the sim's Rint pack (quad_sensors) is discharged in 1 s steps until the reserve is reached;
    time x speed is the range. The closed form leaves out the pack's resistance (it costs
    R I^2, so the flight is shorter by R I / V: under 2 % for these packs) and takes the mean
    open-circuit voltage (exact for a linear voltage at constant power only to first order):
    bound 3 %; with R = 0 and a full pack, 0.5 %."""
    params = quadrotor_params(spec)
    hover = params.hover_rotor_speed_radps()
    state = QuadrotorState(position_m=(0.0, 0.0, 5.0), rotor_speeds_radps=(hover,) * 4)
    result = step(state, params, [hover] * 4, 0.05)
    shaft_w = rotor_power_w(params, np.array(result.state.rotor_speeds_radps), np.ones(4))
    assert abs(result.state.position_m[2] - 5.0) < 1e-6  # it does hover
    pack = battery_params(spec)
    usable_mah = pack.capacity_mah * (1.0 - spec.battery.reserve_fraction)
    used_mah, flown_s = 0.0, 0
    while used_mah < usable_mah:
        used_mah = discharge_mah(used_mah, battery_current_a(pack, used_mah, shaft_w), 1.0)
        flown_s += 1
    speed_mps = 1.0
    bound = 0.005 if spec.battery.internal_resistance_ohm == 0.0 else 0.03
    assert spec.battery_range_m(speed_mps) == pytest.approx(flown_s * speed_mps, rel=bound)


def test_central_plans_a_quadrotor_within_its_battery() -> None:
    scenario = Scenario(
        name="r",
        map=MapSpec(width_m=10.0, height_m=10.0),
        vehicles=(
            VehicleSpec(id=1, x_m=1.0, y_m=1.0),
            VehicleSpec(id=2, x_m=2.0, y_m=1.0, kind="quadrotor"),
            VehicleSpec(id=3, x_m=3.0, y_m=1.0, kind="quadrotor", max_route_m=50.0),
        ),
        quadrotor=QuadrotorSpec(battery=QuadBatterySpec(capacity_mah=100.0)),
    )
    ranges = vehicle_ranges_m(scenario, 1.0)
    battery_m = scenario.quadrotor.battery_range_m(1.0)
    assert 1 not in ranges  # a ground robot without max_route_m: no limit
    assert ranges[2] == pytest.approx(battery_m) and math.isfinite(battery_m)
    assert ranges[3] == pytest.approx(min(50.0, battery_m))
