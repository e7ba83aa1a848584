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

from dem_core.kernels.vector import (
    ERRORS,
    FAST,
    LANES,
    ROW,
    WORK_ROWS,
    cross,
    rotate_about,
    rotate_between,
)

# Columns of the bond parameter table, one row per bond kind (pair of materials).
NORMAL_STIFFNESS = 0
SHEAR_STIFFNESS = 1
CRITICAL_NORMAL_STRESS = 2
CRITICAL_SHEAR_STRESS = 3
NORMAL_DAMPING_RATIO = 4
SHEAR_DAMPING_RATIO = 5
TABLE_COLUMNS = 6

TENSILE = 1
SHEAR = 2

# Rows of the work array (see vector.WORK_ROWS), one column per intact bond of a block. The
# gather fills the inputs; the arithmetic loop overwrites some of them with its outputs.
(DX, DY, DZ,            # x_j − x_i; out: bond force on i
 OX, OY, OZ,            # stored axis; out: new axis
 VX, VY, VZ,            # v_i − v_j
 AX, AY, AZ,            # ω_i; out: bond torque on i
 BX, BY, BZ,            # ω_j; out: bond torque on j
 FX, FY, FZ,            # stored shear force, updated in place
 MX, MY, MZ,            # stored bending moment, updated in place
 TWIST,                 # stored twisting moment, updated in place
 RI, RJ, D0, RB,        # radii, bond length at formation, bond radius
 SN, SS,                # normal and shear stiffness per unit area
 CN, CT,                # dashpot coefficients 2ζ√(m* k) (0 when off)
 SIGMA, TAU) = range(0, WORK_ROWS * ROW, ROW)  # out: the stresses of Eq. 4


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def bond_range(first, last, step, bond_i, bond_j, bond_kind, intact, broken_step, broken_mode,
               d0, rb, strength, normal, ft, mb, mn, table, moments_on,
               pos, vel, omega, radius, mass, force, torque, dt, work, index):
    """Advance bonds first..last−1 by one step and add their forces and moments.

    In blocks of LANES bonds, three loops: gather the intact bonds' state into the
    columns of ``work`` (``index`` keeps their numbers), advance all of them in a
    branch-free loop that LLVM vectorises, then break, store and scatter in bond order
    (so the sums do not depend on the blocking). ``work`` holds vector.WORK_SIZE values,
    ``index`` LANES.
    """
    moments = 1.0 if moments_on else 0.0
    for start in range(first, last, LANES):
        m = _gather(start, min(start + LANES, last), bond_i, bond_j, bond_kind, intact, d0,
                    rb, normal, ft, mb, mn, table, pos, vel, omega, radius, mass, work, index)
        _advance(m, work, dt, moments)
        _scatter(m, step, bond_i, bond_j, bond_kind, intact, broken_step, broken_mode,
                 strength, normal, ft, mb, mn, table, force, torque, work, index)


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def _scatter(m, step, bond_i, bond_j, bond_kind, intact, broken_step, broken_mode, strength,
             normal, ft, mb, mn, table, force, torque, work, index):
    """Break the bonds of ``work`` whose stresses reach Eq. 4's limits; store the state of
    the others and add their forces and moments to the particles."""
    for k in range(m):
        b = index[k]
        i = bond_i[b]
        j = bond_j[b]
        sigma_c = table[bond_kind[b], CRITICAL_NORMAL_STRESS] * strength[b]
        tau_c = table[bond_kind[b], CRITICAL_SHEAR_STRESS] * strength[b]
        sigma = work[SIGMA + k]
        tau = work[TAU + k]
        if sigma >= sigma_c or tau >= tau_c:
            intact[b] = 0
            broken_step[b] = step
            broken_mode[b] = TENSILE if sigma / sigma_c >= tau / tau_c else SHEAR
            for a in range(3):
                ft[b, a] = 0.0
                mb[b, a] = 0.0
            mn[b] = 0.0
            continue
        for a in range(3):
            normal[b, a] = work[OX + a * ROW + k]
            ft[b, a] = work[FX + a * ROW + k]
            mb[b, a] = work[MX + a * ROW + k]
            force[i, a] += work[DX + a * ROW + k]
            force[j, a] -= work[DX + a * ROW + k]
            torque[i, a] += work[AX + a * ROW + k]
            torque[j, a] += work[BX + a * ROW + k]
        mn[b] = work[TWIST + k]


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def _gather(first, last, bond_i, bond_j, bond_kind, intact, d0, rb, normal, ft, mb, mn,
            table, pos, vel, omega, radius, mass, work, index):
    """Copy the intact bonds of first..last−1 into ``work``; returns how many."""
    m = 0
    for b in range(first, last):
        if intact[b] == 0:
            continue
        i = bond_i[b]
        j = bond_j[b]
        kind = bond_kind[b]
        index[m] = b
        for a in range(3):
            work[DX + a * ROW + m] = pos[j, a] - pos[i, a]
            work[OX + a * ROW + m] = normal[b, a]
            work[VX + a * ROW + m] = vel[i, a] - vel[j, a]
            work[AX + a * ROW + m] = omega[i, a]
            work[BX + a * ROW + m] = omega[j, a]
            work[FX + a * ROW + m] = ft[b, a]
            work[MX + a * ROW + m] = mb[b, a]
        work[TWIST + m] = mn[b]
        work[RI + m] = radius[i]
        work[RJ + m] = radius[j]
        work[D0 + m] = d0[b]
        r = rb[b]
        work[RB + m] = r
        sn = table[kind, NORMAL_STIFFNESS]
        ss = table[kind, SHEAR_STIFFNESS]
        work[SN + m] = sn
        work[SS + m] = ss
        zeta_n = table[kind, NORMAL_DAMPING_RATIO]
        zeta_t = table[kind, SHEAR_DAMPING_RATIO]
        work[CN + m] = 0.0
        work[CT + m] = 0.0
        if zeta_n > 0.0 or zeta_t > 0.0:
            mstar = mass[i] * mass[j] / (mass[i] + mass[j])
            area = math.pi * r * r
            work[CN + m] = 2.0 * zeta_n * math.sqrt(mstar * sn * area)
            work[CT + m] = 2.0 * zeta_t * math.sqrt(mstar * ss * area)
        m += 1
    return m


@njit(cache=True, nogil=True, fastmath=FAST, error_model=ERRORS)
def _advance(m, work, dt, moments):
    """Eqs. 1–4 for the m bonds in ``work`` (see the module docstring); no branches."""
    for k in range(m):
        dx = work[DX + k]
        dy = work[DY + k]
        dz = work[DZ + k]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        nx = dx / dist
        ny = dy / dist
        nz = dz / dist
        ox = work[OX + k]
        oy = work[OY + k]
        oz = work[OZ + k]
        # Midpoint frame: the increments use the half-step velocities, so they are taken in
        # the plane of the mid-step axis (second order in δt), between two half rotations.
        hx = ox + nx
        hy = oy + ny
        hz = oz + nz
        h = math.sqrt(hx * hx + hy * hy + hz * hz)
        hx /= h
        hy /= h
        hz /= h
        aix = work[AX + k]
        aiy = work[AY + k]
        aiz = work[AZ + k]
        ajx = work[BX + k]
        ajy = work[BY + k]
        ajz = work[BZ + k]
        half_spin = 0.25 * ((aix + ajx) * hx + (aiy + ajy) * hy + (aiz + ajz) * hz) * dt
        fx, fy, fz = rotate_between(ox, oy, oz, hx, hy, hz, work[FX + k], work[FY + k],
                                    work[FZ + k])
        fx, fy, fz = rotate_about(hx, hy, hz, half_spin, fx, fy, fz)
        mx, my, mz = rotate_between(ox, oy, oz, hx, hy, hz, work[MX + k], work[MY + k],
                                    work[MZ + k])
        mx, my, mz = rotate_about(hx, hy, hz, half_spin, mx, my, mz)

        ri = work[RI + k]
        rj = work[RJ + k]
        half_gap = 0.5 * (dist - ri - rj)
        a1 = ri + half_gap
        a2 = rj + half_gap
        w1x, w1y, w1z = cross(aix, aiy, aiz, a1 * hx, a1 * hy, a1 * hz)
        w2x, w2y, w2z = cross(ajx, ajy, ajz, -a2 * hx, -a2 * hy, -a2 * hz)
        vx = work[VX + k] + w1x - w2x
        vy = work[VY + k] + w1y - w2y
        vz = work[VZ + k] + w1z - w2z
        vn = vx * hx + vy * hy + vz * hz
        tx = vx - vn * hx
        ty = vy - vn * hy
        tz = vz - vn * hz

        r = work[RB + k]
        area = math.pi * r * r
        inertia = 0.25 * area * r * r
        polar = 2.0 * inertia
        kn = work[SN + k] * area
        ks = work[SS + k] * area
        kb = work[SN + k] * inertia
        kt = work[SS + k] * polar

        fx -= ks * tx * dt
        fy -= ks * ty * dt
        fz -= ks * tz * dt
        fn = kn * (work[D0 + k] - dist)
        wx = (aix - ajx) * dt
        wy = (aiy - ajy) * dt
        wz = (aiz - ajz) * dt
        wn = wx * hx + wy * hy + wz * hz
        twist = work[TWIST + k] - kt * wn
        mx -= kb * (wx - wn * hx)
        my -= kb * (wy - wn * hy)
        mz -= kb * (wz - wn * hz)
        fx, fy, fz = rotate_between(hx, hy, hz, nx, ny, nz, fx, fy, fz)
        fx, fy, fz = rotate_about(nx, ny, nz, half_spin, fx, fy, fz)
        mx, my, mz = rotate_between(hx, hy, hz, nx, ny, nz, mx, my, mz)
        mx, my, mz = rotate_about(nx, ny, nz, half_spin, mx, my, mz)

        work[SIGMA + k] = -fn / area + math.sqrt(mx * mx + my * my + mz * mz) * r / inertia
        work[TAU + k] = math.sqrt(fx * fx + fy * fy + fz * fz) / area + abs(twist) * r / polar
        work[FX + k] = fx
        work[FY + k] = fy
        work[FZ + k] = fz
        work[MX + k] = mx
        work[MY + k] = my
        work[MZ + k] = mz
        work[TWIST + k] = twist
        work[OX + k] = nx
        work[OY + k] = ny
        work[OZ + k] = nz

        cn = work[CN + k] * vn
        ct = work[CT + k]
        px = fx - fn * nx - cn * nx - ct * tx
        py = fy - fn * ny - cn * ny - ct * ty
        pz = fz - fn * nz - cn * nz - ct * tz
        t1x, t1y, t1z = cross(a1 * nx, a1 * ny, a1 * nz, px, py, pz)
        t2x, t2y, t2z = cross(a2 * nx, a2 * ny, a2 * nz, px, py, pz)
        qx = moments * (twist * nx + mx)
        qy = moments * (twist * ny + my)
        qz = moments * (twist * nz + mz)
        work[DX + k] = px
        work[DY + k] = py
        work[DZ + k] = pz
        work[AX + k] = t1x + qx
        work[AY + k] = t1y + qy
        work[AZ + k] = t1z + qz
        work[BX + k] = t2x - qx
        work[BY + k] = t2y - qy
        work[BZ + k] = t2z - qz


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
