# The seed paper's calibration as a bondcal campaign: its 8 bond parameters, the 628 N peak
# bending force of the two-layer stem (8 mm, 48 mm long, 40 mm span), at the coarse
# resolution (2 mm core and 1 mm skin spheres), with bond radius ratio λ = 1.
# The skin's ranges are Table 1's. The core's four ranges are Table 1's times 4.75: with
# λ = 1 the seed's published optimum gives 132 N at this resolution, a fifth of the 628 N
# EDEM gave, and the failure force of a flexural failure scales with the core's strength
# (docs/engine.md, "Bond radius ratio", for the λ that would carry EDEM's numbers over instead).
# The verification also runs an axial tension test on the calibration packings, a validation
# test in another rig. The seed prints its tension results only as relative errors (Table 8),
# not as forces, so the 150 N measured here is a placeholder: the demo shows the validation
# step working, and that test's relative error says nothing about the stem.
# `make demo` runs it; so does `bondcal calibrate service/seed_paper/campaign.yaml`;
# `make acceptance` then checks what it wrote (tests/acceptance/).
study:
  name: seed paper two-layer stem (Caragana korshinskii)
  factors:
  - name: core_core_normal_stiffness
    unit: N/m^3
    low: 855000000000.0
    high: 4660000000000.0
  - name: core_core_shear_stiffness
    unit: N/m^3
    low: 80750000000.0
    high: 461200000000.0
  - name: core_core_critical_normal_stress
    unit: Pa
    low: 261200000.0
    high: 617500000.0
  - name: core_core_critical_shear_stress
    unit: Pa
    low: 308800000.0
    high: 1472000000.0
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
    fidelity: coarse
  rig:
    kind: three-point-bending
  measured:
    peak_force_n: 628.0
    validation:
    - name: axial tension
      rig:
        kind: tension
      response: peak_force_n
      measured: 150.0
campaign:
  response: peak_force_n
  specimens: 3
  seed: 1
  screening:
    specimens: 2
    rule: p-value
    alpha: 0.05
    min_factors: 3
    max_factors: 4
  ascent:
    specimens: 2
    n_steps: 5
    max_extensions: 2
    extension_steps: 2
  box_behnken:
    model: quadratic
  optimisation:
    tolerance_percent: 10
  verification:
    extra_specimens: 5
