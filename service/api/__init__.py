"""The HTTP layer: the FastAPI app (``app``), its request bodies (``schemas``) and the
translation of a design request into runs (``designs``)."""

API_PREFIX = "/api/v1"  # the REST API's path; the web app's pages are outside it
