"""A run-time geofence in one process (sim, central, both agents: sim/batch.py): central's new
fence reaches the agents whatever they are doing, and the vehicles keep it, judged from the
sim's true poses. The fence comes while vehicle 2, kidnapped out of the keep-in, is still
outside (4 s) or back inside but not yet at the end of its way back (8 s: within the keep-in's
inflated margin, where it cannot drive a path of the fenced map): it must still reach T2,
round the new zone. Vehicle 1 meanwhile drives round the scenario's diamond."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from messages.fence import GeofenceSpec, KeepOutZone, SetGeofence
from messages.header import Header
from messages.scenario import load_scenario_text
from sim.batch import BatchRun
from tests.integration.test_geofence import KIDNAP, NEW_ZONE, SHIPPED

T2_APPEARS_S = 16.0


@pytest.mark.parametrize("set_at_s", [4.0, 8.0])
def test_a_fence_set_at_run_time_is_kept(set_at_s: float) -> None:
    text = SHIPPED.read_text().replace("appear_at_s = 6.0", f"appear_at_s = {T2_APPEARS_S}")
    scenario = load_scenario_text(text + KIDNAP)
    zones = (*scenario.geofence.keep_out, KeepOutZone(polygon_m=tuple(NEW_ZONE)))
    fence = GeofenceSpec(keep_in_m=scenario.geofence.keep_in_m, keep_out=zones)
    request = SetGeofence(header=Header(stamp_ns=0, sender="operator/fence/1", seq=1), fence=fence)
    run = BatchRun(scenario)
    while run.sim.time_s < set_at_s:
        run.step()
    assert run.agents[2].fence.returning  # the case this test is for: on its way back
    run._deliver(run.central.handle(run.sim.time_s, request))
    monitor = run.run()
    assert monitor.success and monitor.truth is not None and monitor.truth.fence_violations == 0
    assert [a.fence_version for a in run.agents.values()] == [1, 1]
    assert [v.fence_version for v in run.central.status().vehicles] == [1, 1]
    assert run.sim.fence.version == 1 and run.sim.fence.fence == fence  # judged, the new zone too
    track = np.array(monitor.true_xy[2])  # (t_s, x_m, y_m) every tick
    assert not MplPath(np.array(NEW_ZONE)).contains_points(track[:, 1:]).any()
    leg = track[track[:, 0] >= T2_APPEARS_S]
    under = leg[(leg[:, 1] >= 1.3) & (leg[:, 1] <= 1.6)]  # between the zone's x: under it
    assert under.size and (under[:, 2] < 2.9).all()
