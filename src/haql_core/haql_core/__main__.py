"""``python -m haql_core`` = ``haql-grid``."""

import sys

from .cli import main

sys.exit(main())
