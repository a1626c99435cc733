"""`python -m swimmer_bringup.recover FILE`: the command of swimmer_model.recording.recover."""

import sys

from swimmer_model.recording.recover import main

if __name__ == '__main__':
    sys.exit(main())
