"""Which tangential contact law reproduces Chung & Ooi (2011)? The evidence for dem_core's.

    python -m benchmarks.contact_laws

A sphere thrown onto a rigid plane (tests 5 and 6), integrated in its plane of motion with
the Hertz normal force, EDEM's restitution dashpots and a tangential force after each of the
laws the reference codes use, combined with each Coulomb limit they use:

* limits: μ|F_n| on the damped total (LIGGGHTS, LAMMPS, MercuryDPM), μ·max(F_n, 0)
  (Kratos, Yade, LAMMPS ``limit_damping``), μF_e on the elastic Hertz force (EDEM's text;
  dem_core);
* laws: the total spring −S_t(δ) ξ (EDEM's text, LIGGGHTS, LAMMPS ``mindlin``), the
  incremental force ΔH = −S_t v_t δt (Yade, LAMMPS ``mindlin/force``), the same with H
  scaled by √(δ/δ₀) while unloading (Thornton et al. 2013, Eq. 18b; Kratos, LAMMPS
  ``mindlin_rescale/force``; dem_core).

It prints, per combination, the error of the gross-sliding identity β = x − 1 (test 6,
e = 0.5) and the largest distance from the paper's digitised curves (test 6 for x ≥ 0.9;
test 5 with e = 1, where the limits coincide), plus test 5 with half the Mindlin tangential
stiffness. The reference curves are those of ``tests/dem_core/data``; the engine's own
results are checked by ``tests/dem_core/test_impacts.py``.
"""

from __future__ import annotations

import json
import math
from functools import partial
from pathlib import Path

CURVES = json.loads((Path(__file__).resolve().parents[1] / "tests" / "dem_core" / "data"
                     / "chung_ooi_2011_tests_5_8.json").read_text())
LIMITS = ("total", "positive", "elastic")
LAWS = ("spring", "incremental", "rescaled")
STEPS_PER_CONTACT = 1000


def rebound(material, radius, normal_speed, tangential_speed, spin, restitution, mu, limit,
            law, stiffness_factor=1.0, sliding_damping=True):
    """(tangential velocity, spin, normal velocity) after the impact; the contact point
    moves at v_t + R ω, and R is the lever arm. Without ``sliding_damping`` the tangential
    dashpot is off while the spring force alone exceeds the limit (LIGGGHTS, Yade)."""
    youngs, poisson, density = material
    mass = density * 4 / 3 * math.pi * radius**3
    inertia = 0.4 * mass * radius**2
    estar = youngs / (1 - poisson**2)
    gstar = youngs / (2 * (1 + poisson)) / (2 - poisson) * stiffness_factor
    log_e = math.log(restitution)
    beta = abs(log_e) / math.sqrt(log_e**2 + math.pi**2)
    peak = (15 * mass * normal_speed**2 / (16 * estar * math.sqrt(radius))) ** 0.4
    dt = 2.9432752 * peak / normal_speed / STEPS_PER_CONTACT
    delta, approach, vt, omega = 0.0, normal_speed, tangential_speed, spin
    spring = stored = 0.0
    while True:
        root = math.sqrt(radius * delta)
        elastic = 4 / 3 * estar * root * delta
        dashpot = 2 * math.sqrt(5 / 6) * beta * math.sqrt(2 * estar * root * mass)
        total = elastic + dashpot * approach
        stiffness = 8 * gstar * root
        slip = vt + radius * omega
        if law == "spring":
            spring += slip * dt
            stored = -stiffness * spring
        else:
            if law == "rescaled" and approach < 0 and delta > 0:
                stored *= math.sqrt(delta / (delta - approach * dt))
            stored -= stiffness * slip * dt
        force = stored - 2 * math.sqrt(5 / 6) * beta * math.sqrt(stiffness * mass) * slip
        cap = mu * {"total": abs(total), "positive": max(total, 0.0), "elastic": elastic}[limit]
        if not sliding_damping and abs(stored) > cap:
            force = stored
        if abs(force) > cap:
            force = math.copysign(cap, force)
            stored = force
            spring = -force / stiffness if stiffness > 0 else 0.0
        approach -= total / mass * dt
        vt += force / mass * dt
        omega += force * radius / inertia * dt
        delta += approach * dt
        if delta <= 0 and approach < 0:
            return vt, omega, -approach


def beta_in_test_6(material, x, limit, law, **options):
    radius, vn, mu, e = 0.1, 0.2, 0.4, 0.5
    contact_speed = 3.5 * mu * (1 + e) * vn / x
    vt, omega, _ = rebound(material, radius, vn, 0.0, contact_speed / radius, e, mu, limit, law,
                           **options)
    return -(vt + radius * omega) / contact_speed


def recoil_in_test_5(material, x, law, stiffness_factor=1.0):
    radius, vn, mu = 1e-5, 5.0, 0.3
    vt, omega, out = rebound(material, radius, vn, x * mu * vn, 0.0, 1.0, mu, "elastic", law,
                             stiffness_factor)
    return (vt + radius * omega) / (mu * out)


def largest_distance(curve, model, from_x=0.0):
    return max(abs(model(x) - y) for x, y in curve if x >= from_x)


def main() -> None:
    six = CURVES["test_6"]
    five = CURVES["test_5"]
    print("| limit | law | test 6 gross sliding, worst relative error | test 6 aluminium, "
          "largest |Δβ| (x ≥ 0.9) | test 6 nylon, same | test 5 steel, largest |Δy| |")
    print("| --- | --- | --- | --- | --- | --- |")
    aluminium = six["materials"]["aluminium_alloy"]
    nylon = six["materials"]["nylon"]
    steel = five["materials"]["steel"]
    for limit in LIMITS:
        for law in LAWS:
            sliding = max(abs(beta_in_test_6(aluminium, x, limit, law) / (x - 1) - 1)
                          for x in (0.2, 0.5, 0.8))
            model = partial(beta_in_test_6, limit=limit, law=law)
            al = largest_distance(six["beta_curves"]["aluminium_alloy"],
                                  partial(model, aluminium), 0.9)
            ny = largest_distance(six["beta_curves"]["nylon"], partial(model, nylon), 0.9)
            st = largest_distance(five["recoil_curves"]["steel"],
                                  partial(recoil_in_test_5, steel, law=law))
            print(f"| {limit} | {law} | {100 * sliding:.2f} % | {al:.3f} | {ny:.3f} | "
                  f"{st:.3f} |", flush=True)
    for law in LAWS:
        st = largest_distance(five["recoil_curves"]["steel"],
                              partial(recoil_in_test_5, steel, law=law, stiffness_factor=0.5))
        al = largest_distance(six["beta_curves"]["aluminium_alloy"],
                              partial(beta_in_test_6, aluminium, limit="elastic", law=law,
                                      stiffness_factor=0.5), 0.9)
        print(f"half the Mindlin tangential stiffness, {law}: test 5 steel largest |Δy| "
              f"{st:.3f}, test 6 aluminium largest |Δβ| {al:.3f}")
    al = largest_distance(six["beta_curves"]["aluminium_alloy"],
                          partial(beta_in_test_6, aluminium, limit="elastic", law="rescaled",
                                  sliding_damping=False), 0.9)
    print(f"elastic, rescaled, tangential dashpot off while sliding: test 6 aluminium largest "
          f"|Δβ| {al:.3f}")


if __name__ == "__main__":
    main()
