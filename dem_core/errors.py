"""Typed errors of dem_core; each names what is wrong, in SI units."""


class DemError(Exception):
    """Base class of every dem_core error."""


class InvalidSpecError(DemError, ValueError):
    """An input is out of range or unknown; ``field`` names it."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class UnstableTimeStepError(DemError):
    """An explicit time step lies above the stability limit of the scene."""

    def __init__(self, time_step_s: float, limit_s: float, mode: str):
        super().__init__(f"time_step_s={time_step_s:.4g} s exceeds the stability limit "
                         f"{limit_s:.4g} s set by the {mode}")
        self.time_step_s = time_step_s
        self.limit_s = limit_s
        self.mode = mode


class SimulationBlowUp(DemError):
    """The state stopped being finite or the kinetic energy outgrew the work put in."""

    def __init__(self, step: int, particle: int, reason: str):
        super().__init__(f"numerical blow-up at step {step}, particle {particle}: {reason}")
        self.step = step
        self.particle = particle
        self.reason = reason
