# An example campaign for a study simulated in your own DEM code (EDEM, LIGGGHTS, Yade, ...):
# the seed paper's 8 bond parameters over its Table 1 ranges and the 628 N peak bending
# force of the two-layer stem. bondcal designs each stage; you run its sheet and upload it.
#
#   bondcal serve                                                  # in one terminal
#   bondcal calibrate service/seed_paper/campaign-external.yaml    # in another
#
# `bondcal calibrate` prints, for each stage, the sheet to download (CSV or .xlsx) and the
# upload link, and waits; the web app's campaign page lists the same links. For each row of
# a sheet, run your code at the row's factor values (actual units, with the unit in the
# header) on the packing its `seed` names, and fill in:
#   peak_force_n [N]  the peak bending force, in newtons;
#   failed            1 if the specimen broke within the travel, 0 if not (a censored peak);
#   failure_mode      how it broke, in dem_core's words ("flexural tension at mid-span",
#                     "shear", ...); left empty it counts as "not reported", never as intended.
# Upload the sheet as it is; a sheet saved as .xlsx keeps every digit. A run's `seed` is
# its packing: runs with the same seed share one random arrangement of spheres (an EDEM
# particle factory's seed), and a new seed is a new specimen. The stages: a Plackett–Burman
# screening (12 runs on 2 packings), a steepest-ascent path (5 steps on 2 packings), a
# Box–Behnken design on the chosen factors (on 3 packings), then the optimum on those 3
# packings and 5 new ones. docs/external-dem.md describes the sheets and the campaign.
study:
  name: two-layer stem in my own DEM code
  simulator: external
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
  rig:
    kind: three-point-bending
  measured:
    peak_force_n: 628.0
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
    tolerance_percent: 5
  verification:
    extra_specimens: 5
    tolerance_percent: 3
