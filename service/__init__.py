"""The bondcal service, one subpackage per role (see docs/architecture.md).

``api`` (the HTTP app) and ``cli`` (the ``bondcal`` command line) use ``reports``,
``workflows`` and ``runner``; ``workflows`` use ``runner``'s simulator protocol, ``doe``
and ``storage``; ``runner`` dispatches runs to the simulators on Dask workers.  Nothing
below imports upward.  ``seed_paper/`` holds the seed paper's tables and campaign.
"""
