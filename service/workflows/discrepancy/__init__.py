"""The discrepancy workflow: where a calibrated model misses its measurements, and why.

Stages (a campaign whose settings, :class:`settings.DiscrepancySettings`, name the workflow
``discrepancy``):

1. ``signatures``: the calibrated model at every measured condition (and at the
   unmeasured ``extra_conditions``), once as it is and once per parameter of every
   candidate at its probe value.  Then :mod:`doe.discrepancy` compares the model with the
   measurements (residuals, Holm), fits each candidate's signature to the residual pattern
   and ranks the candidates; when two cannot be told apart it says which extra measurement
   would separate them.  Else the candidates to test are queued
   (:func:`workflow.candidate_queue`).  A null finding ends the workflow here.
2. ``calibration``: a design over the tested candidate's coded parameters (five levels for
   one, a face-centred central composite for two or more, with any re-tuned bond
   parameters); quadratic surfaces of every prediction, fitted to the measurements by
   bounded least squares, with Gauss–Newton intervals.
3. ``verification``: the model with the candidate at its calibrated value at every
   measured condition: the residuals after and how much the weighted RMS gap shrank
   against its noise floor.  A candidate that does not explain the disagreement
   (:func:`findings.confirms`) is followed by the next in the queue (stages
   ``calibration-2``, ``verification-2``, …); then the final finding
   (:func:`findings.tested`): the candidate named, or the disagreement not explained.

The candidates, physical effects and the model's own parameters, and their coding are in
:mod:`service.workflows.discrepancy.catalogue`.
"""

from service.workflows.discrepancy.evaluation import detection
from service.workflows.discrepancy.requests import DEFAULT_FEATURES, FEATURES
from service.workflows.discrepancy.settings import (
    STAGES,
    DiscrepancyError,
    DiscrepancySettings,
    condition_overrides,
    discrepancy_settings,
    measured_replicates,
    model_parameter_candidates,
)
from service.workflows.discrepancy.workflow import Discrepancy

__all__ = [
    "DEFAULT_FEATURES", "FEATURES", "STAGES", "Discrepancy", "DiscrepancyError",
    "DiscrepancySettings", "condition_overrides", "detection", "discrepancy_settings",
    "measured_replicates", "model_parameter_candidates",
]
