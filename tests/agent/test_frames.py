"""Frame conventions: ENU <-> NED, yaw, attitude, and local <-> geodetic on WGS-84.

Oracles: hand-derived closed forms (a point on the same parallel, the meridian arc length by
scipy quadrature), published WGS-84 constants (semi-axes), and scipy's Rotation for attitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from agent.links.frames import (
    WGS84_A_M,
    Attitude,
    GeodeticOrigin,
    attitude_enu_to_ned,
    attitude_ned_to_enu,
    ecef_to_geodetic,
    enu_to_geodetic,
    enu_to_ned,
    geodetic_to_ecef,
    geodetic_to_enu,
    ned_to_enu,
    yaw_enu_to_ned,
    yaw_ned_to_enu,
)

# WGS-84 defining constants (NIMA TR8350.2): a and 1/f; b = 6356752.314245 m derived there.
A_M = 6378137.0
B_M = 6356752.314245
E2 = 1.0 - (B_M / A_M) ** 2

ORIGINS = [
    GeodeticOrigin(47.397742, 8.545594, 488.0),  # PX4 SITL's default home (Zurich)
    GeodeticOrigin(-33.8688, 151.2093, 20.0),
    GeodeticOrigin(0.0, 0.0, 0.0),
    GeodeticOrigin(78.2, 15.6, 5.0),
]


def test_enu_ned_swap_known_vector() -> None:
    # 1 m east, 2 m north, 3 m up is 2 m north, 1 m east, 3 m down (the definition of NED).
    assert enu_to_ned((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)
    assert ned_to_enu((2.0, 1.0, -3.0)) == (1.0, 2.0, 3.0)


@pytest.mark.parametrize(
    ("yaw_enu_deg", "yaw_ned_deg"),
    [(0.0, 90.0), (90.0, 0.0), (180.0, -90.0), (-90.0, -180.0), (45.0, 45.0), (135.0, -45.0)],
)
def test_yaw_conventions(yaw_enu_deg: float, yaw_ned_deg: float) -> None:
    # Facing east is ENU 0 and NED 90 deg; facing north is ENU 90 and NED 0; facing west ENU 180
    # and NED 270 = -90; facing south ENU -90 and NED 180 (= -180 in [-pi, pi)).
    got = math.degrees(yaw_enu_to_ned(math.radians(yaw_enu_deg)))
    assert math.isclose(((got - yaw_ned_deg + 180) % 360) - 180, 0.0, abs_tol=1e-9)
    back = math.degrees(yaw_ned_to_enu(math.radians(yaw_ned_deg)))
    assert math.isclose(((back - yaw_enu_deg + 180) % 360) - 180, 0.0, abs_tol=1e-9)


def test_yaw_heading_vector_agrees() -> None:
    # A heading's unit vector in ENU, mapped by enu_to_ned, must be the NED heading's vector
    # (cos yaw_ned, sin yaw_ned) in (north, east).
    rng = np.random.default_rng(3)
    for yaw in rng.uniform(-math.pi, math.pi, 50):
        e, n, _ = (math.cos(yaw), math.sin(yaw), 0.0)
        north, east, _ = enu_to_ned((e, n, 0.0))
        yaw_ned = yaw_enu_to_ned(float(yaw))
        assert math.isclose(north, math.cos(yaw_ned), abs_tol=1e-12)
        assert math.isclose(east, math.sin(yaw_ned), abs_tol=1e-12)


def test_attitude_matches_rotation_matrices() -> None:
    # Oracle: R_ned_frd = T R_enu_flu B with T the ENU<->NED swap and B the FLU<->FRD flip,
    # built by scipy from Z-Y-X Euler angles; angles recovered by scipy too.
    t = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    b = np.diag([1.0, -1.0, -1.0])
    rng = np.random.default_rng(7)
    for _ in range(50):
        roll, pitch, yaw = rng.uniform([-1.0, -1.2, -3.1], [1.0, 1.2, 3.1])
        r_enu = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
        yaw_n, pitch_n, roll_n = Rotation.from_matrix(t @ r_enu @ b).as_euler("ZYX")
        got = attitude_enu_to_ned(Attitude(roll, pitch, yaw))
        np.testing.assert_allclose(
            [got.roll_rad, got.pitch_rad, got.yaw_rad], [roll_n, pitch_n, yaw_n], atol=1e-9
        )
        back = attitude_ned_to_enu(got)
        np.testing.assert_allclose(
            [back.roll_rad, back.pitch_rad, back.yaw_rad], [roll, pitch, yaw], atol=1e-9
        )


def test_body_rates_flip() -> None:
    # A rate vector in FLU maps to FRD by B = diag(1, -1, -1).
    got = attitude_enu_to_ned(Attitude(0.0, 0.0, 0.0, 0.1, 0.2, 0.3))
    assert (got.rollspeed_radps, got.pitchspeed_radps, got.yawspeed_radps) == (0.1, -0.2, -0.3)


def test_ecef_known_points() -> None:
    # On the equator at lon 0 and 90, and at the pole: the semi-axes (WGS-84 published values).
    np.testing.assert_allclose(geodetic_to_ecef(0.0, 0.0, 0.0), (A_M, 0.0, 0.0), atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(0.0, 90.0, 10.0), (0.0, A_M + 10, 0.0), atol=1e-6)
    np.testing.assert_allclose(geodetic_to_ecef(90.0, 0.0, 0.0), (0.0, 0.0, B_M), atol=1e-5)
    assert WGS84_A_M == A_M


@pytest.mark.parametrize("origin", ORIGINS)
def test_same_parallel_closed_form(origin: GeodeticOrigin) -> None:
    # A point on the origin's parallel, dlon east, same altitude h. In ECEF it is the origin
    # turned by dlon about the polar axis, on a circle of radius r = (N + h) cos lat. In the
    # origin's ENU: east = r sin dlon, north = r (1 - cos dlon) sin lat,
    # up = -r (1 - cos dlon) cos lat. Bound 1 mm: the requirement (< 1 cm over 1 km).
    lat = math.radians(origin.lat_deg)
    n_m = A_M / math.sqrt(1.0 - E2 * math.sin(lat) ** 2)
    r_m = (n_m + origin.alt_m) * math.cos(lat)
    dlon = 1000.0 / max(r_m, 1.0)  # about 1 km east
    got = geodetic_to_enu(origin, origin.lat_deg, origin.lon_deg + math.degrees(dlon), origin.alt_m)
    want = (
        r_m * math.sin(dlon),
        r_m * (1.0 - math.cos(dlon)) * math.sin(lat),
        -r_m * (1.0 - math.cos(dlon)) * math.cos(lat),
    )
    np.testing.assert_allclose(got, want, atol=1e-3)


@pytest.mark.parametrize("origin", ORIGINS[:3])
def test_meridian_arc(origin: GeodeticOrigin) -> None:
    # A point dlat north on the ellipsoid (h = 0 at both): the meridian arc s from scipy's
    # quadrature of M(phi) = a (1 - e^2) / (1 - e^2 sin^2 phi)^1.5. A chord seen from the tangent
    # plane: north = s - O(s^3 / M^2) (about 3e-6 m at 1 km), up = -s^2 / (2 M) + O(s^3 / M^2).
    # Bounds 1 mm from the neglected terms (<< 1 mm) and the requirement.
    o = GeodeticOrigin(origin.lat_deg, origin.lon_deg, 0.0)
    dlat_deg = 0.009  # about 1 km

    def m_of(phi: float) -> float:
        return A_M * (1 - E2) / (1 - E2 * math.sin(phi) ** 2) ** 1.5

    lat0 = math.radians(o.lat_deg)
    s_m, _ = quad(m_of, lat0, lat0 + math.radians(dlat_deg))
    east, north, up = geodetic_to_enu(o, o.lat_deg + dlat_deg, o.lon_deg, 0.0)
    assert abs(east) < 1e-6
    assert abs(north - s_m) < 1e-3
    assert abs(up + s_m**2 / (2 * m_of(lat0 + 0.5 * math.radians(dlat_deg)))) < 1e-3


@pytest.mark.parametrize("origin", ORIGINS)
def test_local_geodetic_round_trip(origin: GeodeticOrigin) -> None:
    # Round trips within 1e-6 m over +-5 km (the iteration converges far below that).
    rng = np.random.default_rng(11)
    for p in rng.uniform([-5000, -5000, -100], [5000, 5000, 3000], (40, 3)):
        lat, lon, alt = enu_to_geodetic(origin, (float(p[0]), float(p[1]), float(p[2])))
        back = geodetic_to_enu(origin, lat, lon, alt)
        np.testing.assert_allclose(back, p, atol=1e-6)
    assert enu_to_geodetic(origin, (0.0, 0.0, 0.0)) == pytest.approx(
        (origin.lat_deg, origin.lon_deg, origin.alt_m), abs=1e-9
    )


def test_ecef_round_trip_at_altitude() -> None:
    rng = np.random.default_rng(5)
    for lat, lon, alt in rng.uniform([-89.9, -180, -500], [89.9, 180, 20000], (100, 3)):
        got = ecef_to_geodetic(*geodetic_to_ecef(lat, lon, alt))
        np.testing.assert_allclose(got, (lat, lon, alt), atol=1e-8)
