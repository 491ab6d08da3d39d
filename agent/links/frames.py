"""Frame conventions between the sim's map frame and MAVLink, owned in one place.

Frames (all lengths in metres, angles in radians):
- map ENU: x east, y north, z up, from the map origin; body FLU (x forward, y left, z up);
  yaw_enu counter-clockwise from east.
- MAVLink LOCAL_NED: x north, y east, z down, from the same origin; body FRD (x forward,
  y right, z down); yaw_ned clockwise from north.
- geodetic: WGS-84 latitude, longitude (degrees) and altitude above the ellipsoid (metres).

The same point in the two local frames: (n, e, d) = (y, x, -z). Vectors (velocities) swap the
same way. The rotation between the frames is T = [[0, 1, 0], [1, 0, 0], [0, 0, -1]] (its own
inverse), and between the bodies B = diag(1, -1, -1). So R_ned_frd = T R_enu_flu B, which for
Z-Y-X Euler angles gives roll_ned = roll_enu, pitch_ned = -pitch_enu,
yaw_ned = pi/2 - yaw_enu (wrapped), and body rates (p, q, r)_frd = (p, -q, -r)_flu.

Local <-> geodetic is exact (no tangent-plane approximation): geodetic -> ECEF by the closed
form, ECEF -> local ENU by the rotation at the origin, and ECEF -> geodetic by Bowring's
iteration (three steps converge below 1e-9 m for altitudes within +-100 km of the ellipsoid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)


def wrap_pi(angle_rad: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def enu_to_ned(v_enu: Vec3) -> Vec3:
    """A point or vector from ENU (east, north, up) to NED (north, east, down)."""
    return (v_enu[1], v_enu[0], -v_enu[2])


def ned_to_enu(v_ned: Vec3) -> Vec3:
    """A point or vector from NED (north, east, down) to ENU (east, north, up)."""
    return (v_ned[1], v_ned[0], -v_ned[2])


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Heading CCW from east -> heading CW from north, in [-pi, pi)."""
    return wrap_pi(0.5 * math.pi - yaw_enu_rad)


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """Heading CW from north -> heading CCW from east, in [-pi, pi)."""
    return wrap_pi(0.5 * math.pi - yaw_ned_rad)


@dataclass(frozen=True, slots=True)
class Attitude:
    """Z-Y-X Euler angles (rad) and body rates (rad/s) in one frame pair (ENU/FLU or NED/FRD)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rollspeed_radps: float = 0.0
    pitchspeed_radps: float = 0.0
    yawspeed_radps: float = 0.0


def attitude_ned_to_enu(att_ned: Attitude) -> Attitude:
    """NED/FRD attitude -> ENU/FLU attitude (see the module docstring for the derivation)."""
    return Attitude(
        roll_rad=att_ned.roll_rad,
        pitch_rad=-att_ned.pitch_rad,
        yaw_rad=yaw_ned_to_enu(att_ned.yaw_rad),
        rollspeed_radps=att_ned.rollspeed_radps,
        pitchspeed_radps=-att_ned.pitchspeed_radps,
        yawspeed_radps=-att_ned.yawspeed_radps,
    )


def attitude_enu_to_ned(att_enu: Attitude) -> Attitude:
    """ENU/FLU attitude -> NED/FRD attitude (the map is its own inverse up to yaw wrapping)."""
    return Attitude(
        roll_rad=att_enu.roll_rad,
        pitch_rad=-att_enu.pitch_rad,
        yaw_rad=yaw_enu_to_ned(att_enu.yaw_rad),
        rollspeed_radps=att_enu.rollspeed_radps,
        pitchspeed_radps=-att_enu.pitchspeed_radps,
        yawspeed_radps=-att_enu.yawspeed_radps,
    )


@dataclass(frozen=True, slots=True)
class GeodeticOrigin:
    """The map origin on WGS-84: latitude and longitude in degrees, altitude in metres (AMSL is
    taken as ellipsoidal here: the geoid offset is a constant per site and cancels locally)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    """WGS-84 geodetic -> ECEF (m): N = a / sqrt(1 - e^2 sin^2 lat),
    X = (N + h) cos lat cos lon, Y = (N + h) cos lat sin lon, Z = (N (1 - e^2) + h) sin lat."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sin_lat = math.sin(lat)
    n_m = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return (
        (n_m + alt_m) * math.cos(lat) * math.cos(lon),
        (n_m + alt_m) * math.cos(lat) * math.sin(lon),
        (n_m * (1.0 - WGS84_E2) + alt_m) * sin_lat,
    )


def ecef_to_geodetic(x_m: float, y_m: float, z_m: float) -> Vec3:
    """ECEF -> WGS-84 (lat_deg, lon_deg, alt_m) by Bowring's iteration on the reduced latitude."""
    lon = math.atan2(y_m, x_m)
    p_m = math.hypot(x_m, y_m)
    beta = math.atan2(z_m, p_m * (1.0 - WGS84_F))
    lat = 0.0
    for _ in range(4):
        lat = math.atan2(
            z_m + WGS84_EP2 * WGS84_B_M * math.sin(beta) ** 3,
            p_m - WGS84_E2 * WGS84_A_M * math.cos(beta) ** 3,
        )
        beta = math.atan2((1.0 - WGS84_F) * math.sin(lat), math.cos(lat))
    sin_lat = math.sin(lat)
    n_m = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    if abs(math.cos(lat)) > 1e-9:
        alt_m = p_m / math.cos(lat) - n_m
    else:
        alt_m = abs(z_m) - WGS84_B_M
    return (math.degrees(lat), math.degrees(lon), alt_m)


def _enu_axes(origin: GeodeticOrigin) -> tuple[Vec3, Vec3, Vec3]:
    """The east, north and up unit vectors at the origin, in ECEF."""
    lat, lon = math.radians(origin.lat_deg), math.radians(origin.lon_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return ((-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl))


def geodetic_to_enu(origin: GeodeticOrigin, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    """A geodetic point -> its (east, north, up) in metres from the origin (exact)."""
    px, py, pz = geodetic_to_ecef(lat_deg, lon_deg, alt_m)
    ox, oy, oz = geodetic_to_ecef(origin.lat_deg, origin.lon_deg, origin.alt_m)
    d = (px - ox, py - oy, pz - oz)
    east, north, up = _enu_axes(origin)
    return (
        sum(a * b for a, b in zip(east, d, strict=True)),
        sum(a * b for a, b in zip(north, d, strict=True)),
        sum(a * b for a, b in zip(up, d, strict=True)),
    )


def enu_to_geodetic(origin: GeodeticOrigin, p_enu_m: Vec3) -> Vec3:
    """(east, north, up) metres from the origin -> (lat_deg, lon_deg, alt_m) (exact)."""
    ox, oy, oz = geodetic_to_ecef(origin.lat_deg, origin.lon_deg, origin.alt_m)
    east, north, up = _enu_axes(origin)
    e, n, u = p_enu_m
    return ecef_to_geodetic(
        ox + e * east[0] + n * north[0] + u * up[0],
        oy + e * east[1] + n * north[1] + u * up[1],
        oz + e * east[2] + n * north[2] + u * up[2],
    )
