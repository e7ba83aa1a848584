"""The HTTP layer: the FastAPI app (``app``), its request bodies (``schemas``) and the
translation of a design request into runs (``designs``)."""
