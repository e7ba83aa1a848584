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

The law of a pair of materials is one row of a table (columns below): E*, G*, the dashpot
factors 2√(5/6)|β|√(2E*) and 2√(5/6)|β|√(8G*) (so c_n and c_t take one root, of m*√(R*δ),
between them), μ and μ_r. The pair loop runs like the bond kernel: blocks of LANES pairs
whose touching pairs are gathered into the columns of a work array, a branch-free
arithmetic loop that LLVM vectorises, and a scatter in pair order.
"""

import math

from numba import njit

from dem_core.kernels.vector import ERRORS, FAST, LANES, ROW, cross

# Columns of a contact-law table, one row per pair of materials (or material and wall).
ESTAR, GSTAR, NORMAL_DAMPING, SHEAR_DAMPING, FRICTION, ROLLING = range(6)
LAW_COLUMNS = 6

# Rows of the work array (see vector.WORK_ROWS): gathered inputs, some overwritten by the
# outputs.
(DX, DY, DZ,            # x_j − x_i; out: force on i
 VX, VY, VZ,            # v_i − v_j
 AX, AY, AZ,            # ω_i; out: torque on i
 BX, BY, BZ,            # ω_j; out: torque on j
 HX, HY, HZ,            # stored tangential force; out: the new one
 RI, RJ, MI, MJ,        # radii and masses
 E, G, CN, CT, MU, MR) = range(0, 25 * ROW, ROW)  # the pair's law


@njit(cache=True, nogil=True, inline="always", fastmath=FAST, error_model=ERRORS)
def hertz_mindlin(delta, rstar, mstar, estar, gstar, cn, ct, mu, nx, ny, nz, vx, vy, vz,
                  hx, hy, hz, dt):
    """Force on particle 1 of a contact with normal n (from 1 to the contact point).

    ``v`` is the relative contact-point velocity v₁ − v₂, ``h`` the stored elastic
    tangential force, ``cn``/``ct`` the law's dashpot factors. Returns the force
    components, the elastic normal force and the new history; no branches (the choices
    are selects), so that the pair loop vectorises.
    """
    root = math.sqrt(rstar * delta)
    c = math.sqrt(mstar * root)
    vn = vx * nx + vy * ny + vz * nz
    elastic = 4.0 / 3.0 * estar * root * delta
    fn = elastic + cn * c * vn
    tx = vx - vn * nx
    ty = vy - vn * ny
    tz = vz - vn * nz
    old2 = hx * hx + hy * hy + hz * hz
    hn = hx * nx + hy * ny + hz * nz
    hx -= hn * nx
    hy -= hn * ny
    hz -= hn * nz
    new2 = hx * hx + hy * hy + hz * hz
    # The rotation keeps |H|; the unloading factor δ/δ₀ is 1 while the contact loads.
    earlier = delta - min(vn, 0.0) * dt
    turned = new2 > 0.0
    scale = math.sqrt((old2 if turned else 1.0) * delta / ((new2 if turned else 1.0) * earlier))
    st_dt = 8.0 * gstar * root * dt
    hx = hx * scale - st_dt * tx
    hy = hy * scale - st_dt * ty
    hz = hz * scale - st_dt * tz
    damp = ct * c
    ftx = hx - damp * tx
    fty = hy - damp * ty
    ftz = hz - damp * tz
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    limit = mu * elastic
    slide = ft2 > limit * limit
    cap = limit / math.sqrt(ft2) if slide else 1.0
    ftx *= cap
    fty *= cap
    ftz *= cap
    hx = ftx if slide else hx
    hy = fty if slide else hy
    hz = ftz if slide else hz
    return ftx - fn * nx, fty - fn * ny, ftz - fn * nz, elastic, hx, hy, hz


@njit(cache=True, nogil=True, inline="always", fastmath=FAST, error_model=ERRORS)
def rolling_factor(mu_roll, fn, rstar, wx, wy, wz):
    """s with −μ_r F_n R* ω̂ = s·ω, the rolling-resistance torque on particle 1 for the
    relative spin ω = ω₁ − ω₂ (EDEM type A); 0 without spin or rolling friction."""
    w = math.sqrt(wx * wx + wy * wy + wz * wz)
    return -mu_roll * fn * rstar / w if mu_roll * w > 0.0 else 0.0


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def pair_range(first, last, pair_i, pair_j, pos, vel, omega, radius, mass, material, law, xi,
               force, torque, dt, work, index):
    """Hertz–Mindlin for pairs first..last−1; adds forces and torques to both spheres.

    In blocks of LANES pairs: gather the touching pairs into ``work`` (``index`` keeps their
    numbers; a pair apart has its history cleared), advance them in a loop that LLVM
    vectorises, then store and scatter in pair order, so the sums do not depend on the
    blocking.
    """
    for start in range(first, last, LANES):
        m = _gather(start, min(start + LANES, last), pair_i, pair_j, pos, vel, omega, radius,
                    mass, material, law, xi, work, index)
        _advance(m, work, dt)
        _scatter(m, pair_i, pair_j, xi, force, torque, work, index)


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def _gather(first, last, pair_i, pair_j, pos, vel, omega, radius, mass, material, law, xi,
            work, index):
    """Copy the touching pairs of first..last−1 into ``work``; returns how many."""
    m = 0
    for k in range(first, last):
        i = pair_i[k]
        j = pair_j[k]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        ri = radius[i]
        rj = radius[j]
        if dx * dx + dy * dy + dz * dz >= (ri + rj) * (ri + rj):
            for a in range(3):
                xi[k, a] = 0.0
            continue
        index[m] = k
        work[DX + m] = dx
        work[DY + m] = dy
        work[DZ + m] = dz
        for a in range(3):
            work[VX + a * ROW + m] = vel[i, a] - vel[j, a]
            work[AX + a * ROW + m] = omega[i, a]
            work[BX + a * ROW + m] = omega[j, a]
            work[HX + a * ROW + m] = xi[k, a]
        work[RI + m] = ri
        work[RJ + m] = rj
        work[MI + m] = mass[i]
        work[MJ + m] = mass[j]
        row = law[material[i], material[j]]
        for column in range(LAW_COLUMNS):
            work[E + column * ROW + m] = row[column]
        m += 1
    return m


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def _advance(m, work, dt):
    """The contact forces of the m pairs in ``work`` (see the module docstring)."""
    for k in range(m):
        dx = work[DX + k]
        dy = work[DY + k]
        dz = work[DZ + k]
        ri = work[RI + k]
        rj = work[RJ + k]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        delta = ri + rj - dist
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        a1 = ri - 0.5 * delta
        a2 = rj - 0.5 * delta
        aix = work[AX + k]
        aiy = work[AY + k]
        aiz = work[AZ + k]
        ajx = work[BX + k]
        ajy = work[BY + k]
        ajz = work[BZ + k]
        w1x, w1y, w1z = cross(aix, aiy, aiz, a1 * nx, a1 * ny, a1 * nz)
        w2x, w2y, w2z = cross(ajx, ajy, ajz, -a2 * nx, -a2 * ny, -a2 * nz)
        vx = work[VX + k] + w1x - w2x
        vy = work[VY + k] + w1y - w2y
        vz = work[VZ + k] + w1z - w2z
        mi = work[MI + k]
        mj = work[MJ + k]
        # R* = R₁R₂/(R₁ + R₂) and m* = m₁m₂/(m₁ + m₂) from one division
        inverse = 1.0 / ((ri + rj) * (mi + mj))
        rstar = ri * rj * (mi + mj) * inverse
        mstar = mi * mj * (ri + rj) * inverse
        fx, fy, fz, fn, hx, hy, hz = hertz_mindlin(
            delta, rstar, mstar, work[E + k], work[G + k], work[CN + k], work[CT + k],
            work[MU + k], nx, ny, nz, vx, vy, vz, work[HX + k], work[HY + k], work[HZ + k], dt)
        t1x, t1y, t1z = cross(a1 * nx, a1 * ny, a1 * nz, fx, fy, fz)
        t2x, t2y, t2z = cross(a2 * nx, a2 * ny, a2 * nz, fx, fy, fz)
        wx = aix - ajx
        wy = aiy - ajy
        wz = aiz - ajz
        s = rolling_factor(work[MR + k], fn, rstar, wx, wy, wz)
        work[DX + k] = fx
        work[DY + k] = fy
        work[DZ + k] = fz
        work[AX + k] = t1x + s * wx
        work[AY + k] = t1y + s * wy
        work[AZ + k] = t1z + s * wz
        work[BX + k] = t2x - s * wx
        work[BY + k] = t2y - s * wy
        work[BZ + k] = t2z - s * wz
        work[HX + k] = hx
        work[HY + k] = hy
        work[HZ + k] = hz


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def _scatter(m, pair_i, pair_j, xi, force, torque, work, index):
    """Store the new histories of the pairs in ``work`` and add their forces and torques."""
    for u in range(m):
        k = index[u]
        i = pair_i[k]
        j = pair_j[k]
        for a in range(3):
            xi[k, a] = work[HX + a * ROW + u]
            force[i, a] += work[DX + a * ROW + u]
            force[j, a] -= work[DX + a * ROW + u]
            torque[i, a] += work[AX + a * ROW + u]
            torque[j, a] += work[BX + a * ROW + u]


PLANE = 0
CYLINDER = 1


@njit(cache=True, nogil=True, inline="always", fastmath=FAST, error_model=ERRORS)
def wall_geometry(i, w, pos, radius, kind, point, direction, wall_radius):
    """(gap, unit normal from wall w towards sphere i, R*) of sphere i and wall w.

    The gap is surface to surface (negative where they overlap). A plane is a point and a
    unit normal pointing into the domain; a cylinder is a point, a unit axis and a radius,
    touched from outside, whose R* is √(R · R·R_c/(R + R_c)), the mean of the two principal
    radii of the elliptic contact.
    """
    ri = radius[i]
    rx = pos[i, 0] - point[w, 0]
    ry = pos[i, 1] - point[w, 1]
    rz = pos[i, 2] - point[w, 2]
    ax = direction[w, 0]
    ay = direction[w, 1]
    az = direction[w, 2]
    along = rx * ax + ry * ay + rz * az
    if kind[w] == PLANE:
        return along - ri, ax, ay, az, ri
    px = rx - along * ax
    py = ry - along * ay
    pz = rz - along * az
    dist = math.sqrt(px * px + py * py + pz * pz)
    rc = wall_radius[w]
    return (dist - rc - ri, px / dist, py / dist, pz / dist,
            math.sqrt(ri * ri * rc / (ri + rc)))


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def wall_range(first, last, wall_p, wall_w, kind, point, direction, wall_radius, wall_vel,
               pos, vel, omega, radius, mass, material, law, xi, force, torque, dt,
               wall_force):
    """Hertz–Mindlin for the (particle, wall) candidates first..last−1 of ``wall_p``/``wall_w``
    (see :func:`~dem_core.kernels.neighbors.build_wall_pairs`).

    The history ``xi`` has one row per (particle, wall): row ``i * n_walls + w``;
    ``law[material, w]`` is the wall's law. The force on each wall is added to
    ``wall_force``.
    """
    n_walls = point.shape[0]
    for k in range(first, last):
        i = wall_p[k]
        w = wall_w[k]
        gap, ox, oy, oz, rstar = wall_geometry(i, w, pos, radius, kind, point, direction,
                                               wall_radius)
        row = i * n_walls + w
        delta = -gap
        if delta <= 0.0:
            xi[row, 0] = 0.0
            xi[row, 1] = 0.0
            xi[row, 2] = 0.0
            continue
        nx = -ox
        ny = -oy
        nz = -oz
        a1 = radius[i] - 0.5 * delta
        w1x, w1y, w1z = cross(omega[i, 0], omega[i, 1], omega[i, 2], a1 * nx, a1 * ny, a1 * nz)
        vx = vel[i, 0] + w1x - wall_vel[w, 0]
        vy = vel[i, 1] + w1y - wall_vel[w, 1]
        vz = vel[i, 2] + w1z - wall_vel[w, 2]
        c = law[material[i], w]
        fx, fy, fz, fn, hx, hy, hz = hertz_mindlin(
            delta, rstar, mass[i], c[ESTAR], c[GSTAR], c[NORMAL_DAMPING], c[SHEAR_DAMPING],
            c[FRICTION], nx, ny, nz, vx, vy, vz, xi[row, 0], xi[row, 1], xi[row, 2], dt)
        xi[row, 0] = hx
        xi[row, 1] = hy
        xi[row, 2] = hz
        tx, ty, tz = cross(a1 * nx, a1 * ny, a1 * nz, fx, fy, fz)
        s = rolling_factor(c[ROLLING], fn, rstar, omega[i, 0], omega[i, 1], omega[i, 2])
        force[i, 0] += fx
        force[i, 1] += fy
        force[i, 2] += fz
        torque[i, 0] += tx + s * omega[i, 0]
        torque[i, 1] += ty + s * omega[i, 1]
        torque[i, 2] += tz + s * omega[i, 2]
        wall_force[w, 0] -= fx
        wall_force[w, 1] -= fy
        wall_force[w, 2] -= fz
