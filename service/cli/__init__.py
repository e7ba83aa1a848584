"""The ``bondcal`` command line, one module per command group (``main`` builds the parser).

It talks to a running service through :mod:`service.cli.client`, or starts one
(``serve``, ``demo``)."""
