"""The parallel bond of the seed paper (Eqs. 1–4; EDEM "Hertz–Mindlin with bonding",
Potyondy & Cundall 2004), in its objective, sign-explicit form.

For a bond between particles 1 and 2 with unit axis n (from 1 to 2), radius
R_B = λ·min(R₁, R₂), A = πR_B², I = πR_B⁴/4, J = πR_B⁴/2:

    f_n = S_n A (d₀ − d)                       (Eq. 1, total form; compression positive)
    δF_t = −S_t A v_t δt                       (Eq. 2; v = contact-point relative velocity)
    δM_n = −S_t J ω_n δt                       (Eq. 3; twist, ω = ω₁ − ω₂)
    δM_t = −S_n I ω_t δt                       (Eq. 3; bending)
    σ = −f_n/A + |M_t| R_B/I ≥ σ_c  or  τ = |F_t|/A + |M_n| R_B/J ≥ τ_c  → broken   (Eq. 4)

The stored F_t and M_t are rotated with the bond frame (the rotation taking the old axis
onto the new one, and the mean spin ½(ω₁ + ω₂)·n δt about it), so a rigidly moving bond
builds no force; the increments are added half-way, in the plane of the mid-step axis,
which keeps the update second order in δt. The contact point lies mid-gap,
c = x₁ + (R₁ + (d − R₁ − R₂)/2) n.
Breakage is checked after the increment, and a broken bond carries nothing from that step on.
Optional viscous dashpots (an effect, off by default) add −c_n v_n n − c_t v_t with
c = 2ζ√(m* k).
"""

import math

from numba import njit

from dem_core.kernels.vector import cross, rotate_about, rotate_between

# Columns of the bond parameter table, one row per bond kind (pair of materials).
NORMAL_STIFFNESS = 0
SHEAR_STIFFNESS = 1
CRITICAL_NORMAL_STRESS = 2
CRITICAL_SHEAR_STRESS = 3
NORMAL_DAMPING_RATIO = 4
SHEAR_DAMPING_RATIO = 5
TABLE_COLUMNS = 6

TENSILE = 1
# Fused multiply-adds, reciprocal division and no signed zeros; never "no NaN/inf", so
# the blow-up checks keep working.
FAST = {"contract", "arcp", "nsz"}
SHEAR = 2


@njit(cache=True, nogil=True, fastmath=FAST)
def bond_range(first, last, step, bond_i, bond_j, bond_kind, intact, broken_step, broken_mode,
               d0, rb, strength, normal, ft, mb, mn, table, moments_on,
               pos, vel, omega, radius, mass, force, torque, dt):
    """Advance bonds first..last−1 by one step and add their forces and moments.

    The loop lives here, not in a per-bond function, so the arrays cross one call per
    range rather than one per bond.
    """
    for b in range(first, last):
        if intact[b] == 0:
            continue
        i = bond_i[b]
        j = bond_j[b]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        ox = normal[b, 0]
        oy = normal[b, 1]
        oz = normal[b, 2]
        # Midpoint frame: the increments use the half-step velocities, so they are taken in
        # the plane of the mid-step axis (second order in δt), between two half rotations.
        hx = ox + nx
        hy = oy + ny
        hz = oz + nz
        h = math.sqrt(hx * hx + hy * hy + hz * hz)
        hx /= h
        hy /= h
        hz /= h
        half_spin = 0.25 * ((omega[i, 0] + omega[j, 0]) * hx + (omega[i, 1] + omega[j, 1]) * hy
                            + (omega[i, 2] + omega[j, 2]) * hz) * dt
        fx, fy, fz = rotate_between(ox, oy, oz, hx, hy, hz, ft[b, 0], ft[b, 1], ft[b, 2])
        fx, fy, fz = rotate_about(hx, hy, hz, half_spin, fx, fy, fz)
        mx, my, mz = rotate_between(ox, oy, oz, hx, hy, hz, mb[b, 0], mb[b, 1], mb[b, 2])
        mx, my, mz = rotate_about(hx, hy, hz, half_spin, mx, my, mz)
        normal[b, 0] = nx
        normal[b, 1] = ny
        normal[b, 2] = nz

        ri = radius[i]
        rj = radius[j]
        half_gap = 0.5 * (dist - ri - rj)
        a1 = ri + half_gap
        a2 = rj + half_gap
        w1x, w1y, w1z = cross(omega[i, 0], omega[i, 1], omega[i, 2], a1 * hx, a1 * hy, a1 * hz)
        w2x, w2y, w2z = cross(omega[j, 0], omega[j, 1], omega[j, 2], -a2 * hx, -a2 * hy, -a2 * hz)
        vx = vel[i, 0] + w1x - vel[j, 0] - w2x
        vy = vel[i, 1] + w1y - vel[j, 1] - w2y
        vz = vel[i, 2] + w1z - vel[j, 2] - w2z
        vn = vx * hx + vy * hy + vz * hz
        tx = vx - vn * hx
        ty = vy - vn * hy
        tz = vz - vn * hz

        kind = bond_kind[b]
        r = rb[b]
        area = math.pi * r * r
        inertia = 0.25 * area * r * r
        polar = 2.0 * inertia
        kn = table[kind, NORMAL_STIFFNESS] * area
        ks = table[kind, SHEAR_STIFFNESS] * area
        kb = table[kind, NORMAL_STIFFNESS] * inertia
        kt = table[kind, SHEAR_STIFFNESS] * polar

        fx -= ks * tx * dt
        fy -= ks * ty * dt
        fz -= ks * tz * dt
        fn = kn * (d0[b] - dist)
        wx = (omega[i, 0] - omega[j, 0]) * dt
        wy = (omega[i, 1] - omega[j, 1]) * dt
        wz = (omega[i, 2] - omega[j, 2]) * dt
        wn = wx * hx + wy * hy + wz * hz
        twist = mn[b] - kt * wn
        mx -= kb * (wx - wn * hx)
        my -= kb * (wy - wn * hy)
        mz -= kb * (wz - wn * hz)
        fx, fy, fz = rotate_between(hx, hy, hz, nx, ny, nz, fx, fy, fz)
        fx, fy, fz = rotate_about(nx, ny, nz, half_spin, fx, fy, fz)
        mx, my, mz = rotate_between(hx, hy, hz, nx, ny, nz, mx, my, mz)
        mx, my, mz = rotate_about(nx, ny, nz, half_spin, mx, my, mz)

        sigma = -fn / area + math.sqrt(mx * mx + my * my + mz * mz) * r / inertia
        tau = math.sqrt(fx * fx + fy * fy + fz * fz) / area + abs(twist) * r / polar
        sigma_c = table[kind, CRITICAL_NORMAL_STRESS] * strength[b]
        tau_c = table[kind, CRITICAL_SHEAR_STRESS] * strength[b]
        if sigma >= sigma_c or tau >= tau_c:
            intact[b] = 0
            broken_step[b] = step
            broken_mode[b] = TENSILE if sigma / sigma_c >= tau / tau_c else SHEAR
            ft[b, 0] = 0.0
            ft[b, 1] = 0.0
            ft[b, 2] = 0.0
            mb[b, 0] = 0.0
            mb[b, 1] = 0.0
            mb[b, 2] = 0.0
            mn[b] = 0.0
            continue
        ft[b, 0] = fx
        ft[b, 1] = fy
        ft[b, 2] = fz
        mb[b, 0] = mx
        mb[b, 1] = my
        mb[b, 2] = mz
        mn[b] = twist

        px = fx - fn * nx
        py = fy - fn * ny
        pz = fz - fn * nz
        zeta_n = table[kind, NORMAL_DAMPING_RATIO]
        zeta_t = table[kind, SHEAR_DAMPING_RATIO]
        if zeta_n > 0.0 or zeta_t > 0.0:
            mstar = mass[i] * mass[j] / (mass[i] + mass[j])
            cn = 2.0 * zeta_n * math.sqrt(mstar * kn) * vn
            ct = 2.0 * zeta_t * math.sqrt(mstar * ks)
            px -= cn * nx + ct * tx
            py -= cn * ny + ct * ty
            pz -= cn * nz + ct * tz
        t1x, t1y, t1z = cross(a1 * nx, a1 * ny, a1 * nz, px, py, pz)
        t2x, t2y, t2z = cross(a2 * nx, a2 * ny, a2 * nz, px, py, pz)
        force[i, 0] += px
        force[i, 1] += py
        force[i, 2] += pz
        force[j, 0] -= px
        force[j, 1] -= py
        force[j, 2] -= pz
        if moments_on:
            qx = twist * nx + mx
            qy = twist * ny + my
            qz = twist * nz + mz
        else:
            qx = 0.0
            qy = 0.0
            qz = 0.0
        torque[i, 0] += t1x + qx
        torque[i, 1] += t1y + qy
        torque[i, 2] += t1z + qz
        torque[j, 0] += t2x - qx
        torque[j, 1] += t2y - qy
        torque[j, 2] += t2z - qz


@njit(cache=True, nogil=True)
def bond_energy(bond_i, bond_j, bond_kind, intact, d0, rb, ft, mb, mn, table, pos):
    """Elastic energy of the intact bonds: ½f_n²/k_n + ½|F_t|²/k_s + ½M_n²/k_t + ½|M_t|²/k_b."""
    total = 0.0
    for b in range(bond_i.size):
        if intact[b] == 0:
            continue
        i = bond_i[b]
        j = bond_j[b]
        dx = pos[j, 0] - pos[i, 0]
        dy = pos[j, 1] - pos[i, 1]
        dz = pos[j, 2] - pos[i, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        r = rb[b]
        area = math.pi * r * r
        inertia = 0.25 * area * r * r
        sn = table[bond_kind[b], NORMAL_STIFFNESS]
        st = table[bond_kind[b], SHEAR_STIFFNESS]
        stretch = d0[b] - dist
        total += 0.5 * sn * area * stretch * stretch
        total += 0.5 * (ft[b, 0] ** 2 + ft[b, 1] ** 2 + ft[b, 2] ** 2) / (st * area)
        total += 0.5 * mn[b] ** 2 / (st * 2.0 * inertia)
        total += 0.5 * (mb[b, 0] ** 2 + mb[b, 1] ** 2 + mb[b, 2] ** 2) / (sn * inertia)
    return total
