"""Reports of campaigns: their content, figures and HTML (``render``, ``templates/``)."""
