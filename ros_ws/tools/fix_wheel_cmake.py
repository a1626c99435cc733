"""Rewrite the build machine's Python paths baked into the ROS 2 wheels' CMake exports.

The ros-jazzy-* wheels on PyPI are built in a manylinux container whose Python lives at
/opt/python/cp311-cp311. Their exported CMake targets (share/*/cmake/*.cmake) name that
interpreter's include directory and site-packages (for numpy's headers) as
INTERFACE_INCLUDE_DIRECTORIES, and CMake refuses to configure a package that links
against targets with non-existent include paths. This is the one place that fixes it:
every such path is rewritten to this venv's own interpreter, once, idempotently.

Usage: python fix_wheel_cmake.py VENV_PREFIX
"""

import sys
import sysconfig
from pathlib import Path

BUILD_PYTHON = '/opt/python/cp311-cp311'
BUILD_INCLUDE = f'{BUILD_PYTHON}/include/python3.11'
BUILD_SITE = f'{BUILD_PYTHON}/lib/python3.11/site-packages'


def rewrite(prefix: Path) -> int:
    """Rewrite the paths under prefix/share; return how many files changed."""
    include = sysconfig.get_paths()['include']
    site = str(prefix / 'lib' / 'python3.11' / 'site-packages')
    changed = 0
    for path in (prefix / 'share').glob('*/cmake/*.cmake'):
        text = path.read_text()
        if BUILD_PYTHON not in text:
            continue
        # Longest paths first, so the site-packages rewrite does not see a half-rewritten string.
        text = text.replace(BUILD_SITE, site).replace(BUILD_INCLUDE, include)
        path.write_text(text)
        changed += 1
    return changed


if __name__ == '__main__':
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    print(f'fixed build-machine Python paths in {rewrite(Path(sys.argv[1]))} CMake files')
