"""``python -m service.cli``: the ``bondcal`` command line."""

import sys

from service.cli.main import main

sys.exit(main())
