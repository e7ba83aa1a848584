# The seed paper's calibration at its own resolution: 1 mm core and 0.5 mm skin spheres
# (10,555 spheres) on the two-layer stem (8 mm, 48 mm long, 40 mm span), the 628 N peak
# bending force, and the seed's 8 bond parameters over its own Table 1 ranges.
#
# Bond radius ratio λ = 2.26: dem_core gives the seed's published optimum 635 N at this
# resolution with it, as EDEM gave 628 N (docs/engine.md, "Bond radius ratio"); with λ = 1 the same
# numbers give 134 N.
#
# Multi-fidelity plan (docs/campaigns.md, "The paper-resolution campaign"): the Plackett–Burman screening
# at the coarse resolution (2/1 mm) on 2 packings, the steepest-ascent path and the
# Box–Behnken surface at the fast one (1.4/0.7 mm), the surface in three orthogonal blocks
# of nine runs, one packing each, and the verification at the paper resolution: first the
# correction round (the surface's optimum on the 3 calibration packings gives the local
# ratio between fast and paper; the surface is solved again through it), then the
# corrected optimum on 8 packings (the 3 of the surface and 5 new). The forces are not
# converged between resolutions, so the fast stages first aim at the target times the
# ratio of the centre's responses (the timing runs), and the report shows how the
# screening's factor ranking carried over to the surface.
#
# First speed 1.2 m/s: at 0.5 m/s the centre peaked 37.6 periods T₁ in at paper resolution
# (measured), 1.2 m/s puts it about 16 in; the timing runs then set each resolution's speed.
# `bondcal calibrate service/seed_paper/campaign-paper.yaml` on a running service runs it.
study:
  name: seed paper two-layer stem at the paper resolution (Caragana korshinskii)
  factors:
  - name: core_core_normal_stiffness
    unit: N/m^3
    low: 180000000000.0
    high: 981000000000.0
  - name: core_core_shear_stiffness
    unit: N/m^3
    low: 17000000000.0
    high: 97100000000.0
  - name: core_core_critical_normal_stress
    unit: Pa
    low: 55000000.0
    high: 130000000.0
  - name: core_core_critical_shear_stress
    unit: Pa
    low: 65000000.0
    high: 310000000.0
  - name: skin_skin_normal_stiffness
    unit: N/m^3
    low: 640000000.0
    high: 5200000000.0
  - name: skin_skin_shear_stiffness
    unit: N/m^3
    low: 68000000.0
    high: 590000000.0
  - name: skin_skin_critical_normal_stress
    unit: Pa
    low: 5400000.0
    high: 28000000.0
  - name: skin_skin_critical_shear_stress
    unit: Pa
    low: 540000.0
    high: 2800000.0
  specimen:
    fidelity: paper
  rig:
    kind: three-point-bending
    first_speed_m_s: 1.2
  material:
    bond_radius_ratio: 2.26
  measured:
    peak_force_n: 628.0
campaign:
  response: peak_force_n
  specimens: 3
  seed: 1
  screening:
    fidelity: coarse
    specimens: 2
    rule: p-value
    alpha: 0.05
    min_factors: 4
    max_factors: 4
  ascent:
    fidelity: fast
    specimens: 2
    n_steps: 5
    max_extensions: 2
    extension_steps: 2
  box_behnken:
    fidelity: fast
    blocks: 3
    model: quadratic
  optimisation:
    tolerance_percent: 5
  verification:
    fidelity: paper
    extra_specimens: 5
