"""``python -m haql_core.experiments 6.2.1 ...`` = ``haql-grid reproduce 6.2.1 ...``."""

import sys

from .reproduce_cli import main

sys.exit(main())
