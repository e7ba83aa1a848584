# The seed paper's calibration as a bondcal campaign: its 8 bond parameters, the 628 N peak
# bending force of the two-layer stem, at the test fidelity (2 mm core and 1 mm skin spheres).
# The critical stresses keep Table 1's ranges; the stiffness ranges reach twice Table 1's high
# level, because dem_core at this fidelity needs stiffer bonds than EDEM did for 628 N (the
# force is reached near the 4 mm travel limit; see the README).
# `make demo` runs it; so does `bondcal calibrate service/seed_paper/campaign.yaml`.
study:
  name: seed paper two-layer stem (Caragana korshinskii)
  factors:
  - name: core_core_normal_stiffness
    unit: N/m^3
    low: 180000000000.0
    high: 1962000000000.0
  - name: core_core_shear_stiffness
    unit: N/m^3
    low: 17000000000.0
    high: 194200000000.0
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
    high: 10400000000.0
  - name: skin_skin_shear_stiffness
    unit: N/m^3
    low: 68000000.0
    high: 1180000000.0
  - name: skin_skin_critical_normal_stress
    unit: Pa
    low: 5400000.0
    high: 28000000.0
  - name: skin_skin_critical_shear_stress
    unit: Pa
    low: 540000.0
    high: 2800000.0
  specimen:
    fidelity: test
  rig:
    kind: three-point-bending
  measured:
    peak_force_n: 628.0
campaign:
  response: peak_force_n
  specimens: 4
  seed: 1
  screening:
    rule: p-value
    alpha: 0.05
    min_factors: 3
    max_factors: 4
  ascent:
    n_steps: 5
    max_extensions: 2
    extension_steps: 2
  box_behnken:
    model: quadratic
  optimisation:
    tolerance_percent: 10
  verification:
    extra_specimens: 4
