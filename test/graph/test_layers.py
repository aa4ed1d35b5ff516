"""
The layers of the package, as docs/architecture.md's "Layers" section draws and tabulates them.

Every import of one package module by another is an edge of the section's table, every edge of
the table is taken, and the picture names every layer; nothing outside ``platoon_ros/cli/`` (the
package, launch/, bench/, examples/) imports ``platoon_ros.cli``; no ``cli/`` module defines a ROS
node (a Node subclass or ``create_node``): the command line is a face over ``platoon_ros.graph``.
"""
import ast
from pathlib import Path
import re

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / 'platoon_ros'
#: Python sources outside the package that use it as a library.
USERS = ('launch', 'bench', 'examples')


def layers_section():
    text = (REPO / 'docs' / 'architecture.md').read_text()
    return text.split('\n## Layers\n', 1)[1].split('\n## ', 1)[0]


def layer_table():
    """Return ``{layer: layers it may import}`` from the section's table."""
    table = {}
    for layer, imports in re.findall(r'^\| `(\w+)` \| (.+) \|$', layers_section(), re.M):
        table[layer] = set(re.findall(r'`(\w+)`', imports))
    return table


def layer_of(path):
    """Return the layer of a package module: its subpackage, or a top-level module's name."""
    return path.relative_to(PACKAGE).parts[0].removesuffix('.py')


def package_imports(path):
    """Return the layers of the package that the module at ``path`` imports (at any depth)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == 'platoon_ros':
                found.update(alias.name for alias in node.names)
            elif node.module.startswith('platoon_ros.'):
                found.add(node.module.split('.')[1])
        elif isinstance(node, ast.Import):
            found.update(alias.name.split('.')[1] for alias in node.names
                         if alias.name.startswith('platoon_ros.'))
    return found


def package_modules():
    return [p for p in sorted(PACKAGE.rglob('*.py')) if p != PACKAGE / '__init__.py']


def test_every_import_between_layers_is_an_edge_of_the_documented_table():
    table = layer_table()
    assert {'core', 'nodes', 'graph', 'cli', 'bag', 'report'} <= set(table), table
    taken, wrong = set(), []
    for path in package_modules():
        layer = layer_of(path)
        assert layer in table, f'{path}: layer {layer} is not in docs/architecture.md, Layers'
        for imported in package_imports(path) - {layer}:
            taken.add((layer, imported))
            if imported not in table[layer]:
                wrong.append(f'{path.relative_to(REPO)} ({layer}) imports {imported}')
    assert not wrong, '\n'.join(wrong)
    documented = {(layer, imported) for layer, imports in table.items() for imported in imports}
    assert documented == taken, f'documented but not taken: {sorted(documented - taken)}'


def test_the_picture_names_every_layer_of_the_table():
    picture = re.search(r'```\n(.*?)```', layers_section(), re.S).group(1)
    assert [layer for layer in layer_table() if not re.search(rf'\b{layer}\b', picture)] == []


def test_nothing_outside_cli_imports_cli():
    sources = [p for p in package_modules() if layer_of(p) != 'cli']
    sources += [p for name in USERS for p in sorted((REPO / name).rglob('*.py'))]
    assert len(sources) > 50
    importers = [str(p.relative_to(REPO)) for p in sources if 'cli' in package_imports(p)]
    assert importers == []


def test_no_cli_module_defines_a_ros_node():
    nodes = []
    for path in sorted((PACKAGE / 'cli').glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ClassDef) and any(
                    ast.unparse(base).split('.')[-1] == 'Node' for base in node.bases):
                nodes.append(f'{path.name}: class {node.name}')
            if isinstance(node, ast.Call) and ast.unparse(node.func).split('.')[-1] in (
                    'create_node', 'Node'):
                nodes.append(f'{path.name}:{node.lineno}: {ast.unparse(node.func)}()')
    assert nodes == []
