"""`python -m swimmer_model`: the command line (cli.py)."""

from .cli import main

raise SystemExit(main())
