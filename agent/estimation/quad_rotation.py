"""Rotation helpers for the quadrotor (world ENU, body front/left/up, Z-Y-X Euler angles).

R = Rz(yaw) Ry(pitch) Rx(roll) maps body vectors to world vectors. Its third column is the body
up axis in world, (s_psi s_phi + c_psi s_theta c_phi, -c_psi s_phi + s_psi s_theta c_phi,
c_theta c_phi): the thrust direction of paper eq 12. A positive pitch turns the nose down (the
body x axis towards -z) and accelerates the vehicle along +x at yaw 0.
"""

from __future__ import annotations

import math

import numpy as np


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Body-to-world rotation (3, 3) for Z-Y-X Euler angles (radians)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def euler_from_rotation(rotation: np.ndarray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (roll_rad, pitch_rad, yaw_rad) of a body-to-world rotation (3, 3);
    pitch in [-pi/2, pi/2], roll and yaw in [-pi, pi]."""
    r = rotation
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    roll = math.atan2(float(r[2, 1]), float(r[2, 2]))
    yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
    return roll, pitch, yaw


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors (numpy's cross costs ~50 us on 3-vectors; this ~2 us)."""
    ax, ay, az = (float(v) for v in a)
    bx, by, bz = (float(v) for v in b)
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def skew(vector: np.ndarray) -> np.ndarray:
    """The matrix (3, 3) with skew(a) @ b = a x b."""
    x, y, z = (float(v) for v in vector)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(matrix: np.ndarray) -> np.ndarray:
    """The vector (3,) of a skew-symmetric matrix: vee(skew(a)) = a."""
    return np.array([matrix[2, 1], matrix[0, 2], matrix[1, 0]], dtype=float)


def exp_so3(rotation_vector: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) of a rotation vector (axis times angle, radians): Rodrigues' formula."""
    angle = float(np.linalg.norm(rotation_vector))
    k = skew(rotation_vector)
    if angle < 1e-9:
        return np.eye(3) + k + 0.5 * (k @ k)
    return (
        np.eye(3) + (math.sin(angle) / angle) * k + ((1.0 - math.cos(angle)) / angle**2) * (k @ k)
    )


def orthonormalize(rotation: np.ndarray) -> np.ndarray:
    """The nearest rotation (3, 3) to a nearly orthonormal matrix (polar decomposition)."""
    u, _, vt = np.linalg.svd(rotation)
    nearest = u @ vt
    if np.linalg.det(nearest) < 0.0:
        u[:, -1] *= -1.0
        nearest = u @ vt
    return np.asarray(nearest)
