"""`python -m scopt ...`: the scopt command line."""

import sys

from .cli import main

sys.exit(main())
