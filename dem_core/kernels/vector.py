"""Small 3-vector helpers on scalars, inlined into the kernels, and the kernels' shared
floating-point options."""

import math

from numba import njit

# Fused multiply-adds, reciprocal division and no signed zeros; never "no NaN/inf", so the
# blow-up checks keep working.
FAST = {"contract", "arcp", "nsz"}
# A division by zero gives inf (caught by those checks) instead of a branch per division
# that raises: a loop without branches is one LLVM can vectorise.
ERRORS = "numpy"
# The blocked kernels (bonds, contacts) gather up to LANES items at a time into the columns
# of a work array of WORK_ROWS rows; a row holds ROW values (padded off a power of two, so
# that the rows do not share cache sets), so that LLVM sees that the rows never overlap.
# LANES × WORK_ROWS doubles stay within the L1 cache.
LANES = 64
ROW = LANES + 8
WORK_ROWS = 32
WORK_SIZE = WORK_ROWS * ROW


@njit(cache=True, nogil=True, inline="always", fastmath=FAST)
def cross(ax, ay, az, bx, by, bz):
    """a × b."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, nogil=True, inline="always", fastmath=FAST)
def rotate_between(nx0, ny0, nz0, nx1, ny1, nz1, vx, vy, vz):
    """Rotate v by the rotation that takes unit n0 onto unit n1 (Rodrigues, no division by sin).

    v' = v·c + k × v + k (k·v)/(1 + c) with k = n0 × n1 and c = n0·n1. Branch-free, so
    that the loops calling it vectorise; a bond axis never turns by ~180° in one step.
    """
    kx, ky, kz = cross(nx0, ny0, nz0, nx1, ny1, nz1)
    c = nx0 * nx1 + ny0 * ny1 + nz0 * nz1
    wx, wy, wz = cross(kx, ky, kz, vx, vy, vz)
    f = (kx * vx + ky * vy + kz * vz) / max(1.0 + c, 1e-300)
    return vx * c + wx + kx * f, vy * c + wy + ky * f, vz * c + wz + kz * f


@njit(cache=True, nogil=True, inline="always", fastmath=FAST)
def rotate_about(nx, ny, nz, angle, vx, vy, vz):
    """Rotate v about unit axis n by ``angle`` (a per-step spin, |angle| ≪ 1).

    Uses the unit quaternion (1, n·angle/2)/√(1 + angle²/4): an exact rotation by
    2·atan(angle/2) = angle − angle³/12 + …, without trigonometric calls (and returns v
    unchanged at angle 0).
    """
    h = 0.5 * angle
    w = 1.0 / math.sqrt(1.0 + h * h)
    ux = nx * h * w
    uy = ny * h * w
    uz = nz * h * w
    tx, ty, tz = cross(ux, uy, uz, vx, vy, vz)
    sx, sy, sz = cross(ux, uy, uz, tx, ty, tz)
    return vx + 2.0 * (w * tx + sx), vy + 2.0 * (w * ty + sy), vz + 2.0 * (w * tz + sz)
