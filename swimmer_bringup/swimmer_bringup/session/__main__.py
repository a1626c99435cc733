"""`python -m swimmer_bringup.session FILE [--check] [--set KEY=VALUE ...]`: the session runner."""

import sys

from swimmer_bringup.session.runner import main

sys.exit(main())
