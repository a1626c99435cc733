"""`python -m swimmer_model`: the command line (cli.py)."""

from swimmer_model.cli import main

raise SystemExit(main())
