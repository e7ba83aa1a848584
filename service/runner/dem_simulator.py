"""The default simulator: a service run executed by dem_core.

A study describes the simulation in plain JSON, all SI:

* ``specimen``: ``fidelity`` (coarse | fast | paper, default coarse: sphere sizes only) and any
  :class:`dem_core.specimen.SpecimenSpec` field (``diameter_m``, ``length_m``, ...);
* ``rig``: ``kind`` (three-point-bending | tension | compression | shear) and any
  :class:`dem_core.rigs.RigSpec` field (``span_m``, ``loading_speed_m_s``, ...);
* ``material``: ``parameters`` (bond parameters held fixed, ``{"skin_skin.shear_stiffness":
  5.2e8}``), ``effects`` (``{"moisture.content_percent": 60}``) and any scalar
  :class:`dem_core.simulate.RunSpec` field (``local_damping``, ``contact_radius_ratio``, ...).

Each factor of the study is a bond parameter or an effect parameter, named as in
``bondcal simulate`` (``core_core.normal_stiffness``) or with an underscore in place of the
dot (``core_core_normal_stiffness``, the seed paper's Table 1 names). The run's seed picks
the specimen packing; ``bond_radius_ratio`` (λ of every pair) and ``particle_friction``
(the particles' Coulomb coefficient), both ``material`` values, may be factors too. The
run's responses are ``peak_force_n``, ``displacement_at_peak_m``,
``initial_stiffness_n_per_m``, ``first_peak_force_n`` and ``displacement_at_first_peak_m``
(the highest point before the curve's first drop; the peak itself on a one-peak curve),
``failed`` (1 or 0: a run that did not fail within its travel has its peak censored) and,
for a failed run, ``work_to_failure_j``; the failure
mode and location and the quasi-static run control are in the curve's diagnostics.
"""

from __future__ import annotations

import dataclasses

from dem_core import DemError, InvalidSpecError
from dem_core.model import BOND_FIELDS, PAIRS, Effects, bond_sets
from dem_core.rigs import RigSpec
from dem_core.simulate import DEFAULT_FIDELITY, ENGINE_VERSION, RunSpec, run_simulation, spec_for
from dem_core.specimen import SpecimenSpec
from service.runner.simulation import SimulationError, SimulationOutput, SimulationRequest

EFFECT_NAMES = {f"{effect}.{parameter}"
                for effect, parameters in dataclasses.asdict(Effects()).items()
                for parameter in parameters}
PARAMETER_NAMES = {f"{pair}.{quantity}" for pair in PAIRS for quantity in BOND_FIELDS}
# Run-level parameters that may also be factors: λ of every pair at once, the particles'
# Coulomb friction coefficient.
RUN_FACTORS = {"bond_radius_ratio", "particle_friction"}


def dem_name(factor: str) -> str:
    """The dem_core name of a factor: ``core_core_normal_stiffness`` or
    ``core_core.normal_stiffness`` → ``core_core.normal_stiffness``."""
    if factor in PARAMETER_NAMES or factor in EFFECT_NAMES:
        return factor
    for name in PARAMETER_NAMES | EFFECT_NAMES:
        if name.replace(".", "_") == factor:
            return name
    raise InvalidSpecError(f"factor {factor}", "is neither a bond parameter "
                           "(e.g. core_core.normal_stiffness) nor an effect parameter")


def run_parameter_name(factor: str) -> str:
    """The dem_core name of a factor, or the factor itself when it names nothing of
    dem_core (a run-level parameter, or a stand-in simulator's own factor)."""
    try:
        return dem_name(factor)
    except InvalidSpecError:
        return factor


def _fields(cls, values: dict, where: str) -> dict:
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidSpecError(f"{where}.{unknown[0]}", f"unknown; known: {sorted(known)}")
    return values


def run_spec(request: SimulationRequest) -> RunSpec:
    """The dem_core run specification of a service run."""
    study = request.study or {}
    specimen = dict(study.get("specimen") or {})
    rig = dict(study.get("rig") or {})
    material = dict(study.get("material") or {})
    parameters = dict(material.pop("parameters", {}) or {})
    effects = dict(material.pop("effects", {}) or {})
    for factor, value in request.actual.items():
        if factor in RUN_FACTORS:
            material[factor] = float(value)
            continue
        name = dem_name(factor)
        (effects if name in EFFECT_NAMES else parameters)[name] = float(value)
    fidelity = specimen.pop("fidelity", DEFAULT_FIDELITY)
    base = spec_for(rig.get("kind", "three-point-bending"), fidelity, seed=request.seed,
                    parameters=parameters, effects=effects, threads=1)
    overrides = _fields(RunSpec, material, "material")
    return dataclasses.replace(
        base,
        specimen=dataclasses.replace(base.specimen, **_fields(SpecimenSpec, specimen,
                                                              "specimen"),
                                     seed=request.seed),
        rig=dataclasses.replace(base.rig, **_fields(RigSpec, rig, "rig")),
        **overrides)


def parameter_value(study: dict, actual: dict, name: str) -> float:
    """The value of the model parameter ``name`` (``pair.field``, a factor's name or a
    run-level one such as ``particle_friction``) in a run of ``study`` at ``actual``:
    the value given, else dem_core's default (the seed's bonds, skin–core from skin–skin),
    before any moisture scaling."""
    spec = run_spec(SimulationRequest(0, 1, {}, actual, 0, study))
    if name in RUN_FACTORS:
        return float(getattr(spec, name))
    pair, _, quantity = dem_name(name).partition(".")
    unscaled = dataclasses.replace(spec.effects, moisture=Effects().moisture)
    sets = bond_sets(spec.parameters, unscaled, spec.bond_radius_ratio)
    return float(getattr(sets[pair], quantity))


def simulate(request: SimulationRequest, progress) -> SimulationOutput:
    """Run ``request`` on dem_core; bad input and blow-ups fail the run (not retried)."""
    try:
        result = run_simulation(run_spec(request), progress)
    except DemError as err:
        raise SimulationError(str(err)) from err
    curve = {"displacement_m": result.curve["displacement_m"],
             "force_n": result.curve["force_n"],
             "diagnostics": {**result.diagnostics, "failure": result.failure}}
    return SimulationOutput(result.responses, engine_version=ENGINE_VERSION, curve=curve,
                            bond_breaks=result.bonds_broken)
