"""`python -m flapmav_env` is the `flapmav` command."""

import sys

from flapmav_env.cli import main

sys.exit(main())
