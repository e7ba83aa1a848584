"""Hertz–Mindlin (no slip) contact force, as in EDEM and Chung & Ooi (2011).

With δ the overlap, R*, E*, G*, m* the effective radius, moduli and mass:

    F_n = F_e + c_n v_n,   F_e = 4/3 E* √R* δ^{3/2},   S_n = 2 E* √(R* δ),
    c_n = 2√(5/6) |β| √(S_n m*),   β = ln e / √(ln² e + π²)
    F_t = H − c_t v_t,   |F_t| ≤ μ F_e,   S_t = 8 G* √(R* δ),   c_t = 2√(5/6) |β| √(S_t m*)

H is the elastic tangential force, kept from step to step: rotated into the current tangent
plane (keeping its magnitude), scaled by a/a₀ = √(δ/δ₀) while the contact unloads (δ₀ the
overlap a step earlier, δ − v_n δt), then advanced by −S_t v_t δt. This is the incremental
Mindlin law with the unloading correction of Thornton, Cummins & Cleary (2013, Powder
Technol. 233, Eq. 18b), as in Kratos' Hertz–Mindlin and LAMMPS' ``mindlin_rescale/force``.
When the trial force exceeds the Coulomb limit it is scaled onto it, and H is set to the
capped force.

The Coulomb limit takes the elastic normal force F_e (EDEM's "μ_s F_n", F_n the Hertz
force): the damped total turns attractive at the end of a contact (so that the restitution
equals the input e, the convention of Chung & Ooi's test 3), and a limit on the total would
let friction act while the spheres pull apart. With F_e the tangential impulse of a sliding
contact is exactly μ times the normal impulse, since the dashpot's impulse over a whole
contact vanishes (∫c_n(δ) dδ = 0), and the rigid-body results of Chung & Ooi's tests 4–6
follow. The forces act at the contact point, mid-overlap, R − δ/2 from a sphere's centre (also
against a wall): Chung & Ooi's test-5 spin of a soft sphere shows that lever arm. Optional
rolling resistance (EDEM type A) adds the torque −μ_r F_e R* ω̂_rel on particle 1.
"""

import math

from numba import njit

from dem_core.kernels.vector import ERRORS, cross


@njit(cache=True, nogil=True, inline="always")
def hertz_mindlin(delta, rstar, estar, gstar, mstar, damping, mu, nx, ny, nz,
                  vx, vy, vz, hx, hy, hz, dt):
    """Force on particle 1 of a contact with normal n (from 1 to the contact point).

    ``v`` is the relative contact-point velocity v₁ − v₂, ``h`` the stored elastic
    tangential force. Returns the force components, the elastic normal force and the new
    history (scalars only: no arrays cross the call).
    """
    root = math.sqrt(rstar * delta)
    sn = 2.0 * estar * root
    st = 8.0 * gstar * root
    vn = vx * nx + vy * ny + vz * nz
    elastic = 4.0 / 3.0 * estar * root * delta
    fn = elastic + damping * math.sqrt(sn * mstar) * vn
    tx = vx - vn * nx
    ty = vy - vn * ny
    tz = vz - vn * nz
    old2 = hx * hx + hy * hy + hz * hz
    hn = hx * nx + hy * ny + hz * nz
    hx -= hn * nx
    hy -= hn * ny
    hz -= hn * nz
    new2 = hx * hx + hy * hy + hz * hz
    scale = 1.0
    if new2 > 0.0:
        scale = math.sqrt(old2 / new2)
    if vn < 0.0:  # unloading: the stored force follows the contact radius
        scale *= math.sqrt(delta / (delta - vn * dt))
    hx = hx * scale - st * tx * dt
    hy = hy * scale - st * ty * dt
    hz = hz * scale - st * tz * dt
    ct = damping * math.sqrt(st * mstar)
    ftx = hx - ct * tx
    fty = hy - ct * ty
    ftz = hz - ct * tz
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    limit = mu * elastic
    if ft2 > limit * limit:
        scale = limit / math.sqrt(ft2)
        ftx *= scale
        fty *= scale
        ftz *= scale
        hx = ftx
        hy = fty
        hz = ftz
    return ftx - fn * nx, fty - fn * ny, ftz - fn * nz, elastic, hx, hy, hz


@njit(cache=True, nogil=True, inline="always")
def rolling_torque(mu_roll, fn, rstar, wx, wy, wz):
    """Rolling-resistance torque on particle 1 for relative spin ω₁ − ω₂ (EDEM type A)."""
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    if mu_roll == 0.0 or w == 0.0:
        return 0.0, 0.0, 0.0
    s = -mu_roll * fn * rstar / w
    return s * wx, s * wy, s * wz


@njit(cache=True, nogil=True, error_model=ERRORS)
def pair_range(first, last, pair_i, pair_j, pos, vel, omega, radius, mass, material, estar,
               gstar, damping, friction, rolling, xi, force, torque, dt):
    """Hertz–Mindlin for pairs first..last−1; adds forces and torques to both spheres.

    The loop lives here, not in a per-pair function, so the arrays cross one call per
    range rather than one per pair.
    """
    for k in range(first, last):
        i = pair_i[k]
        j = pair_j[k]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        dist2 = dx * dx + dy * dy + dz * dz
        ri = radius[i]
        rj = radius[j]
        if dist2 >= (ri + rj) * (ri + rj):
            xi[k, 0] = 0.0
            xi[k, 1] = 0.0
            xi[k, 2] = 0.0
            continue
        dist = math.sqrt(dist2)
        delta = ri + rj - dist
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        a1 = ri - 0.5 * delta
        a2 = rj - 0.5 * delta
        w1x, w1y, w1z = cross(omega[i, 0], omega[i, 1], omega[i, 2], a1 * nx, a1 * ny, a1 * nz)
        w2x, w2y, w2z = cross(omega[j, 0], omega[j, 1], omega[j, 2],
                              -a2 * nx, -a2 * ny, -a2 * nz)
        vx = vel[i, 0] + w1x - vel[j, 0] - w2x
        vy = vel[i, 1] + w1y - vel[j, 1] - w2y
        vz = vel[i, 2] + w1z - vel[j, 2] - w2z
        mi = material[i]
        mj = material[j]
        rstar = ri * rj / (ri + rj)
        mstar = mass[i] * mass[j] / (mass[i] + mass[j])
        fx, fy, fz, fn, hx, hy, hz = hertz_mindlin(
            delta, rstar, estar[mi, mj], gstar[mi, mj], mstar, damping[mi, mj],
            friction[mi, mj], nx, ny, nz, vx, vy, vz, xi[k, 0], xi[k, 1], xi[k, 2], dt)
        xi[k, 0] = hx
        xi[k, 1] = hy
        xi[k, 2] = hz
        t1x, t1y, t1z = cross(a1 * nx, a1 * ny, a1 * nz, fx, fy, fz)
        t2x, t2y, t2z = cross(a2 * nx, a2 * ny, a2 * nz, fx, fy, fz)
        rx, ry, rz = rolling_torque(rolling[mi, mj], fn, rstar, omega[i, 0] - omega[j, 0],
                                    omega[i, 1] - omega[j, 1], omega[i, 2] - omega[j, 2])
        force[i, 0] += fx
        force[i, 1] += fy
        force[i, 2] += fz
        force[j, 0] -= fx
        force[j, 1] -= fy
        force[j, 2] -= fz
        torque[i, 0] += t1x + rx
        torque[i, 1] += t1y + ry
        torque[i, 2] += t1z + rz
        torque[j, 0] += t2x - rx
        torque[j, 1] += t2y - ry
        torque[j, 2] += t2z - rz


PLANE = 0
CYLINDER = 1


@njit(cache=True, nogil=True, error_model=ERRORS)
def wall_range(first, last, kind, point, direction, wall_radius, wall_vel, pos, vel, omega,
               radius, mass, material, estar, gstar, damping, friction, rolling,
               xi, force, torque, dt, wall_force):
    """Hertz–Mindlin between particles first..last−1 and every wall.

    A plane is a point and a unit normal pointing into the domain; a cylinder is a point,
    a unit axis and a radius, touched from outside. The history ``xi`` has one row per
    (particle, wall): row ``i * n_walls + w``. For a cylinder the effective radius is
    √(R · R·R_c/(R + R_c)), the mean of the two principal radii of the elliptic contact.
    The force on each wall is added to ``wall_force``.
    """
    n_walls = point.shape[0]
    for i in range(first, last):
        ri = radius[i]
        for w in range(n_walls):
            rx = pos[i, 0] - point[w, 0]
            ry = pos[i, 1] - point[w, 1]
            rz = pos[i, 2] - point[w, 2]
            ax = direction[w, 0]
            ay = direction[w, 1]
            az = direction[w, 2]
            along = rx * ax + ry * ay + rz * az
            rstar = ri
            if kind[w] == PLANE:
                gap = along
                ox = ax
                oy = ay
                oz = az
            else:
                px = rx - along * ax
                py = ry - along * ay
                pz = rz - along * az
                dist2 = px * px + py * py + pz * pz
                if dist2 >= (wall_radius[w] + ri) ** 2:  # not touching: skip the root
                    for a in range(3):
                        xi[i * n_walls + w, a] = 0.0
                    continue
                dist = math.sqrt(dist2)
                gap = dist - wall_radius[w]
                ox = px / dist
                oy = py / dist
                oz = pz / dist
                rstar = math.sqrt(ri * ri * wall_radius[w] / (ri + wall_radius[w]))
            row = i * n_walls + w
            delta = ri - gap
            if delta <= 0.0:
                xi[row, 0] = 0.0
                xi[row, 1] = 0.0
                xi[row, 2] = 0.0
                continue
            nx = -ox
            ny = -oy
            nz = -oz
            a1 = ri - 0.5 * delta
            w1x, w1y, w1z = cross(omega[i, 0], omega[i, 1], omega[i, 2],
                                  a1 * nx, a1 * ny, a1 * nz)
            vx = vel[i, 0] + w1x - wall_vel[w, 0]
            vy = vel[i, 1] + w1y - wall_vel[w, 1]
            vz = vel[i, 2] + w1z - wall_vel[w, 2]
            m = material[i]
            fx, fy, fz, fn, hx, hy, hz = hertz_mindlin(
                delta, rstar, estar[m, w], gstar[m, w], mass[i], damping[m, w],
                friction[m, w], nx, ny, nz, vx, vy, vz, xi[row, 0], xi[row, 1], xi[row, 2],
                dt)
            xi[row, 0] = hx
            xi[row, 1] = hy
            xi[row, 2] = hz
            tx, ty, tz = cross(a1 * nx, a1 * ny, a1 * nz, fx, fy, fz)
            qx, qy, qz = rolling_torque(rolling[m, w], fn, rstar, omega[i, 0], omega[i, 1],
                                        omega[i, 2])
            force[i, 0] += fx
            force[i, 1] += fy
            force[i, 2] += fz
            torque[i, 0] += tx + qx
            torque[i, 1] += ty + qy
            torque[i, 2] += tz + qz
            wall_force[w, 0] -= fx
            wall_force[w, 1] -= fy
            wall_force[w, 2] -= fz
