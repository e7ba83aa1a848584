"""Multi-stage workflows: the driver (``driver``), calibration campaigns
(``calibration``), discrepancy analyses (``discrepancy``) and the design factory that
turns their points into runs (``design_factory``)."""
