"""Central's geofence desk in-process (`swarm fence`): a fence applied once, versioned, sent to
the agents until every live vehicle's state acknowledges its version, and refused with the
reason (a polygon not simple or off the map, a vehicle inside a new keep-out zone)."""

from __future__ import annotations

import msgspec

from central.config import CentralConfig
from central.node import CentralNode
from messages.fence import Geofence, GeofenceSpec, KeepOutZone, SetGeofence
from tests.central.test_node import KEYS, of_type, state
from tests.central.test_operator import op_header

AWAY = ((2.0, 2.0), (3.0, 2.0), (3.0, 3.0))
AROUND_1 = ((4.0, 3.0), (6.0, 3.0), (6.0, 5.0), (4.0, 5.0))  # around vehicle 1 at (5, 4)


def central() -> CentralNode:
    node = CentralNode(CentralConfig(), KEYS, map_size_m=(10.0, 8.0))
    for vid in (1, 2):
        node.on_alive(vid, True)
        node.handle(0.0, msgspec.structs.replace(state(vid), x_m=5.0 * vid, y_m=4.0))
    return node


def fence(*polygons: tuple[tuple[float, float], ...]) -> SetGeofence:
    zones = tuple(KeepOutZone(polygon_m=p) for p in polygons)
    return SetGeofence(header=op_header(), fence=GeofenceSpec(keep_out=zones))


def test_a_fence_is_sent_until_every_vehicle_acknowledges_it() -> None:
    node = central()
    request = fence(AWAY)
    out = node.handle(1.0, request)
    ((_, sent),) = of_type(out, Geofence)
    version = max(1, request.header.seq)  # the operator's seq, when above central's count
    assert sent.version == version and sent.fence == request.fence
    assert node.status().fence_version == version
    assert node.status().operator_log[-1].refused == ""
    assert of_type(node.handle(1.1, request), Geofence) == []  # a resend: applied once, not due
    assert of_type(node.tick(1.5), Geofence) == []  # resent after 1 s only
    assert len(of_type(node.tick(2.0), Geofence)) == 1
    node.handle(2.1, msgspec.structs.replace(node.vehicles[1].state, fence_version=version))
    assert len(of_type(node.tick(3.0), Geofence)) == 1  # vehicle 2 still lacks it
    node.handle(3.1, msgspec.structs.replace(node.vehicles[2].state, fence_version=version))
    assert of_type(node.tick(5.0), Geofence) == []
    assert [v.fence_version for v in node.status().vehicles] == [version, version]
    later = fence(AWAY)
    later = msgspec.structs.replace(later, header=msgspec.structs.replace(later.header, seq=0))
    ((_, again),) = of_type(node.handle(6.0, later), Geofence)
    assert again.version == version + 1  # a request without a seq: central's count goes on


def test_bad_fences_are_refused_with_the_reason() -> None:
    node = central()
    cases = [
        (fence(((1.0, 1.0), (3.0, 3.0), (3.0, 1.0), (1.0, 3.0))), "keep_out[0]: edges 0 and 2"),
        (fence(((8.0, 1.0), (12.0, 1.0), (8.0, 3.0))), "off the map"),
        (fence(((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0))), "off the map"),
        (fence(AWAY, AROUND_1), "vehicle 1 at (5, 4) is inside geofence.keep_out[1]"),
    ]
    for request, words in cases:
        out = node.handle(1.0, request)
        assert of_type(out, Geofence) == []
        record = node.status().operator_log[-1]
        assert words in record.refused, record.refused
    assert node.status().fence_version == 0


def test_a_cleared_fence_is_a_new_version_too() -> None:
    node = central()
    node.handle(1.0, fence(AWAY))
    clear = SetGeofence(header=op_header(), fence=GeofenceSpec())
    ((_, sent),) = of_type(node.handle(2.0, clear), Geofence)
    assert not sent.fence.active and sent.version == node.status().fence_version
    assert node.status().operator_log[-1].request == "clear the geofence"
