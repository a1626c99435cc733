"""`python -m swimmer_bringup.recover FILE`: see swimmer_bringup.recording.recover."""

import sys

from swimmer_bringup.recording.recover import main

if __name__ == '__main__':
    sys.exit(main())
