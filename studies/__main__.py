"""`python -m studies` is the `flex3rrr` command."""
import sys

from studies.cli import main

sys.exit(main())
