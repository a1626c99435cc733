"""The layout is the architecture: rclpy only in nodes/ and ros/ folders, ruff clean.

The import graph is read from the sources (no module is imported), so a module that would
pull rclpy in through another project module is found as surely as a direct import.
"""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ('swimmer_model', 'swimmer_driver', 'swimmer_bringup')
ROS_FOLDERS = ('nodes', 'ros')  # the only folders whose modules may import rclpy
ROS_ROOTS = ('rclpy',)


def project_modules() -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the three Python packages."""
    modules = {}
    for package in PACKAGES:
        source = ROOT / package / package
        for path in source.rglob('*.py'):
            parts = path.relative_to(ROOT / package).with_suffix('').parts
            if parts[-1] == '__init__':
                parts = parts[:-1]
            modules['.'.join(parts)] = path
    return modules


def imports_of(path: Path, module: str, is_package: bool) -> set[str]:
    """Every module name the file imports, anywhere in it (function-level imports too)."""
    found = set()
    package = module if is_package else module.rpartition('.')[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[: len(package.split('.')) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            found.add(base)
            found.update(f'{base}.{alias.name}' for alias in node.names)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = project_modules()
    graph = {}
    for name, path in modules.items():
        raw = imports_of(path, name, path.name == '__init__.py')
        edges = set()
        for imported in raw:
            if imported.split('.')[0] in ROS_ROOTS:
                edges.add('rclpy')
            # a project module and each package on its way (their __init__ runs too)
            parts = imported.split('.')
            edges.update(
                '.'.join(parts[:i])
                for i in range(1, len(parts) + 1)
                if '.'.join(parts[:i]) in modules
            )
        graph[name] = edges - {name}
    return graph


def reaches_rclpy(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """For each module that reaches rclpy, one import chain that does."""
    chains: dict[str, list[str]] = {}

    def visit(name: str, seen: frozenset) -> list[str] | None:
        if name == 'rclpy':
            return ['rclpy']
        if name in chains:
            return chains[name]
        for nxt in sorted(graph.get(name, ())):
            if nxt not in seen and (tail := visit(nxt, seen | {nxt})):
                return [name, *tail]
        return None

    for name in graph:
        if chain := visit(name, frozenset({name})):
            chains[name] = chain
    return chains


def in_ros_folder(module: str) -> bool:
    return any(part in ROS_FOLDERS for part in module.split('.')[1:])


def test_the_graph_sees_the_nodes_import_rclpy():
    # the check below means something only if it finds the imports that are there
    chains = reaches_rclpy(import_graph())
    assert 'swimmer_driver.nodes.servo_driver' in chains
    assert 'swimmer_model.ros.node_main' in chains
    assert 'swimmer_model.physics.connection' not in chains


def test_rclpy_only_in_nodes_and_ros_folders():
    chains = reaches_rclpy(import_graph())
    wrong = {m: ' -> '.join(c) for m, c in chains.items() if not in_ros_folder(m)}
    assert not wrong, 'modules outside nodes/ and ros/ that import rclpy:\n' + '\n'.join(
        f'  {m}: {c}' for m, c in sorted(wrong.items())
    )


LAYERS = ('swimmer_model', 'swimmer_driver', 'swimmer_bringup')  # lower to higher


def test_no_package_imports_a_higher_one():
    wrong = [
        f'{module} imports {imported}'
        for module, edges in import_graph().items()
        for imported in edges
        if imported != 'rclpy'
        and LAYERS.index(imported.split('.')[0]) > LAYERS.index(module.split('.')[0])
    ]
    assert not wrong, 'imports from a higher layer:\n' + '\n'.join(sorted(wrong))


def test_ruff_check_and_format_clean():
    ruff = [sys.executable, '-m', 'ruff']
    check = subprocess.run(
        [*ruff, 'check', '--no-cache', str(ROOT)], capture_output=True, text=True
    )
    assert check.returncode == 0, check.stdout + check.stderr
    fmt = subprocess.run(
        [*ruff, 'format', '--check', '--no-cache', str(ROOT)], capture_output=True, text=True
    )
    assert fmt.returncode == 0, fmt.stdout + fmt.stderr


# Inside each package, its folders (and top-level modules) from the lowest to the highest: a
# module imports only from its own folder or a lower one, so the folders form no circle.
FOLDER_ORDER = {
    'swimmer_model': (
        'units', 'thread_priority', 'trust', 'supervisor_lines', 'gaits', 'physics', 'config',
        'control', 'gait_generator', 'recording', 'theory', 'ros', 'analysis', 'nodes', 'cli',
        '__main__',
    ),
    'swimmer_driver': ('natnet', 'servo', 'mocap', 'sim', 'nodes'),
    'swimmer_bringup': (
        'recording', 'view', 'session', 'bringup', 'experiments', 'nodes',
        'preflight', 'calibrate', 'bind', 'recover',
    ),
}  # fmt: skip


def folder_of(module: str) -> str | None:
    """The folder (or top-level module) of a package module; None for the package itself."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else None


def test_every_folder_has_its_place_in_the_order():
    modules = project_modules()
    found = {(m.split('.')[0], f) for m in modules if (f := folder_of(m)) is not None}
    missing = sorted(f'{p}.{f}' for p, f in found if f not in FOLDER_ORDER[p])
    assert not missing, f'folders without a place in FOLDER_ORDER: {missing}'


def test_no_folder_imports_a_higher_one():
    wrong = []
    for module, edges in import_graph().items():
        package, folder = module.split('.')[0], folder_of(module)
        if folder is None:
            continue
        order = FOLDER_ORDER[package]
        for imported in edges:
            target = folder_of(imported)
            if imported.split('.')[0] != package or target is None:
                continue
            if order.index(target) > order.index(folder):
                wrong.append(f'{module} ({folder}) imports {imported} ({target})')
    assert not wrong, 'imports from a higher folder:\n' + '\n'.join(sorted(wrong))
