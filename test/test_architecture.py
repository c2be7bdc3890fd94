"""The layout is the architecture: what may import what, and no import cycles (CONTRIBUTING.md)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'sma_laguerre_control'

ALLOWED = {
    'contract': set(),
    'resources': set(),
    'text': set(),
    'core': set(),
    'plant': set(),
    'safety': {'plant'},
    'hardware': {'plant', 'scenario', 'safety'},  # the emulator; the driver's safety layer
    'scenario': {'plant', 'resources'},
    'analysis': {'contract', 'text'},
    'experiments': {'core', 'plant', 'scenario', 'analysis'},
    'nodes': {'core', 'plant', 'scenario', 'contract', 'resources', 'safety', 'hardware'},
    'cli': {'core', 'plant', 'scenario', 'analysis', 'experiments', 'nodes', 'contract',
            'resources', 'text', 'safety', 'hardware'},
}
"""Each part of the package (a sub-package or a top-level module) and what it may import."""


def module_name(path: Path, root: Path = PACKAGE) -> str:
    parts = list(path.relative_to(root.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


DYNAMIC = {
    ('sma_laguerre_control.nodes.recorder', "f'{package}.{kind}'"):
        'message classes of ROS packages, by type name',
}
"""The ``import_module`` calls that name no module of this package: (module, argument)."""


def _dynamic(node, package, modules):
    """
    Return the package modules an ``import_module(...)`` call may import, or None if unknown.

    A constant name is that module (relative to ``package=`` when it starts with a dot); an
    f-string ``f'{__package__}.{name}'`` may be any module of that package, so the check takes
    every one of them (it cannot tell which).
    """
    argument = node.args[0] if node.args else None
    if isinstance(argument, ast.Constant) and isinstance(argument.value, str):
        name = argument.value
        if name.startswith('.'):
            anchor = [k.value for k in node.keywords if k.arg == 'package']
            if not anchor or not isinstance(anchor[0], ast.Constant):
                return None  # relative to what, the check cannot tell
            name = anchor[0].value + name
        return {name} & set(modules) or None
    if isinstance(argument, ast.JoinedStr) and argument.values:
        head = argument.values[0]
        if (isinstance(head, ast.FormattedValue) and isinstance(head.value, ast.Name)
                and head.value.id in ('__package__', '__name__')):
            rest = ''.join(v.value for v in argument.values[1:] if isinstance(v, ast.Constant))
            prefix = package + rest if rest.endswith('.') else package + '.'
            return {m for m in modules if m.startswith(prefix)}
    return None


def _is_import_module(node):
    function = node.func
    name = function.attr if isinstance(function, ast.Attribute) else getattr(function, 'id', '')
    return name in ('import_module', '__import__')


def imports(package_root=None):
    """
    Return {module: package modules it imports}, at any depth (imports in functions too).

    Every name of ``from . import a, b`` that is a module counts, and so does every
    ``importlib.import_module`` of a package module (``_dynamic``); a dynamic import the check
    cannot resolve fails it, unless ``DYNAMIC`` says what it imports instead.
    """
    root = PACKAGE if package_root is None else package_root
    modules = {module_name(p, root): p for p in root.rglob('*.py')}
    graph = {}
    unknown = []
    for name, path in modules.items():
        package = name if path.name == '__init__.py' else name.rpartition('.')[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split('.')
                    base = base[:len(base) - node.level + 1]
                    target = '.'.join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ''
                named = {f'{target}.{alias.name}' for alias in node.names}
                found |= named & set(modules)
                if named - set(modules):  # names of the module target itself
                    found |= {target} & set(modules)
            elif isinstance(node, ast.Import):
                found |= {alias.name for alias in node.names} & set(modules)
            elif isinstance(node, ast.Call) and _is_import_module(node):
                targets = _dynamic(node, package, modules)
                if targets is None:
                    if (name, ast.unparse(node.args[0]) if node.args else '') not in DYNAMIC:
                        unknown.append(f'{name}:{node.lineno}')
                    continue
                found |= targets
        graph[name] = found - {name}
    assert not unknown, f'dynamic imports the check cannot see: {unknown} (say so in DYNAMIC)'
    return graph


def part(module: str) -> str:
    return module.split('.')[1] if '.' in module else ''


def test_every_part_is_known():
    assert {part(m) for m in imports()} - {''} == set(ALLOWED)


def test_each_part_imports_only_what_it_may():
    wrong = []
    for module, targets in sorted(imports().items()):
        if module == 'sma_laguerre_control':
            continue
        for target in sorted(targets):
            if part(target) != part(module) and part(target) not in ALLOWED[part(module)]:
                wrong.append(f'{module} imports {target}')
    assert not wrong, '\n'.join(wrong)


def cycles_of(graph):
    """Return the import cycles of a graph (strongly connected components of two or more)."""
    # A package's __init__ re-exporting its modules is not a cycle of the architecture.
    edges = {m: {t for t in ts if not m.startswith(t + '.')} for m, ts in graph.items()}
    cycles = []
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:  # Tarjan's strongly connected components
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in edges[node]:
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return cycles


def test_no_import_cycles():
    cycles = cycles_of(imports())
    assert not cycles, f'import cycles: {cycles}'


def planted(tmp_path, files):
    """Write a package of ``files`` ({relative path: source}); return its folder."""
    package = tmp_path / 'sma_laguerre_control'
    for relative, source in {'__init__.py': '', **files}.items():
        path = package / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(source)
    return package


@pytest.mark.parametrize('files', [
    # imports inside functions
    {'core/__init__.py': '', 'core/a.py': 'def f():\n    from .b import g\n',
     'core/b.py': 'def g():\n    from . import a\n'},
    # the second name of ``from . import x, y`` (the settings <-> controller kind)
    {'nodes/__init__.py': '', 'nodes/c.py': 'from . import d\n',
     'nodes/settings.py': 'def tables():\n    from . import a, b, c\n',
     'nodes/a.py': '', 'nodes/b.py': '', 'nodes/d.py': 'from .settings import tables\n'},
    # an import_module of a package module, by a name built from __package__
    {'nodes/__init__.py': '', 'nodes/registry.py':
     "import importlib\n\ndef load(name):\n    return importlib.import_module(f'{__package__}"
     ".{name}')\n", 'nodes/node.py': 'from . import registry\n'},
], ids=['in functions', 'second name', 'import_module'])
def test_the_cycle_check_finds_a_planted_cycle(tmp_path, files):
    cycles = cycles_of(imports(planted(tmp_path, files)))
    assert cycles, 'a planted cycle was not found'


def test_an_unresolvable_dynamic_import_is_refused(tmp_path):
    package = planted(tmp_path, {'core/__init__.py': '', 'core/a.py':
                                 'import importlib\n\ndef f(x):\n'
                                 '    return importlib.import_module(x)\n'})
    with pytest.raises(AssertionError, match='cannot see'):
        imports(package)
