"""The layout is the architecture: what may import what, and no import cycles (CONTRIBUTING.md)."""

import ast
from pathlib import Path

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


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imports() -> dict[str, set[str]]:
    """Return {module: package modules it imports}, at any depth (imports in functions too)."""
    modules = {module_name(p): p for p in PACKAGE.rglob('*.py')}
    graph = {}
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
                candidates = [f'{target}.{alias.name}' for alias in node.names] + [target]
            elif isinstance(node, ast.Import):
                candidates = [alias.name for alias in node.names]
            else:
                continue
            for candidate in candidates:
                if candidate in modules and candidate != name:
                    found.add(candidate)
                    break
        graph[name] = found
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


def test_no_import_cycles():
    graph = imports()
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
    assert not cycles, f'import cycles: {cycles}'


def test_the_cycle_check_finds_a_cycle(tmp_path, monkeypatch):
    # The check itself: two modules importing each other inside functions are a cycle.
    package = tmp_path / 'sma_laguerre_control'
    (package / 'core').mkdir(parents=True)
    (package / '__init__.py').write_text('')
    (package / 'core' / '__init__.py').write_text('')
    (package / 'core' / 'a.py').write_text('def f():\n    from .b import g\n')
    (package / 'core' / 'b.py').write_text('def g():\n    from . import a\n')
    monkeypatch.setattr(__import__(__name__), 'PACKAGE', package)
    try:
        test_no_import_cycles()
    except AssertionError as error:
        assert 'sma_laguerre_control.core.a' in str(error)
    else:
        raise AssertionError('a cycle was not found')
