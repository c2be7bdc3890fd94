"""
config/ and --help come from the parameter declarations (nodes.schema), entry by entry.

test_docs checks that the comments of config/ are what tools/docgen.py writes.
"""

from pathlib import Path
import subprocess
import sys

from helpers import tool
import pytest
from sma_laguerre_control.nodes.composed import node_class
from sma_laguerre_control.nodes.graph import executable
from sma_laguerre_control.nodes.joints.settings import PER_JOINT
from sma_laguerre_control.nodes.schema import Param, usage
import yaml

DOCGEN = tool('docgen')
node_params, render_config = DOCGEN.node_params, DOCGEN.render_config

CONFIG = Path(__file__).resolve().parents[1] / 'config'
FILES = sorted(CONFIG.glob('*.yaml'))


def section_params(section, params):
    """
    Return {node: parameters} of the nodes a section is for: /** every node, /**/<node> one.

    rcl matches /** with any namespace and node, /**/plant with a node named plant in any
    namespace; a bare plant would reach only the root's plant (test_namespaces.py).
    """
    if section == '/**':
        return params
    node = section.removeprefix('/**/')
    assert section.startswith('/**/') and node in params, f'{section!r} names no node'
    return {node: params[node]}


@pytest.mark.parametrize('path', FILES, ids=[p.name for p in FILES])
def test_config_values_are_valid_for_their_declaration(path):
    params = node_params()
    for section, body in yaml.safe_load(path.read_text()).items():
        nodes = section_params(section, params)
        entries = body['ros__parameters']
        joints = entries.get('joints', [])
        for name, value in entries.items():
            if name in joints:  # a joint's own settings (config/hand.yaml): each as the node's
                assert isinstance(value, dict), f'{path.name}: {name}: {value!r}'
                assert set(value) <= set(PER_JOINT), f'{path.name}: {name}: {sorted(value)}'
                checks = value.items()
            else:
                checks = [(name, value)]
            for key, item in checks:
                found = []  # by equality: a declaration shared by several nodes is one
                for p in (p for ps in nodes.values() for p in ps if p.name == key):
                    if p not in found:
                        found.append(p)
                assert len(found) == 1, f'{path.name}: {section}.{key} is not one parameter'
                p = found[0]
                assert type(item) is type(p.default), f'{path.name}: {key}: {item!r}'
                assert p.check(item) is None, f'{path.name}: {key}: {p.check(item)}'
                if p.low is not None:
                    assert p.low <= item <= p.high, f'{path.name}: {key} = {item!r}'


def test_a_changed_description_changes_the_config():
    # The check above can fail: a declaration that differs from the file's comment.
    params = node_params()
    changed = {name: tuple(Param(p.name, p.default, p.description + ' (changed)', p.low, p.high,
                                 p.choices, p.read_only, unit=p.unit) for p in ps)
               for name, ps in params.items()}
    text = (CONFIG / 'single_wire.yaml').read_text()
    assert render_config(text, changed) != text


def test_a_key_that_is_no_parameter_is_refused():
    with pytest.raises(ValueError, match='declared 0 times'):
        render_config('/**/plant:\n  ros__parameters:\n    rigg: single_wire\n')


@pytest.mark.parametrize('section, words', [
    ('plant', ("'plant' names no node", 'write /**/plant')),  # the root's plant alone
    ('/**/planter', ("'/**/planter' names no node", '/**/<node>')),
    ('/w1/plant', ("'/w1/plant' names no node",)),
    ('/*/plant', ("'/*/plant' names no node",)),
])
def test_a_section_that_names_no_node_in_any_namespace_is_refused(section, words):
    for text in (f'{section}:\n  ros__parameters:\n    rig: single_wire\n',
                 f'{section}:\n  ros__parameters: {{}}\n'):  # even without a key
        with pytest.raises(ValueError) as refused:
            render_config(text)
        assert all(word in str(refused.value) for word in words), str(refused.value)


def test_every_node_section_is_for_that_node_in_any_namespace():
    nodes = node_params()
    for path in FILES:
        for section in yaml.safe_load(path.read_text()):
            assert section == '/**' or section in {f'/**/{node}' for node in nodes}, (
                f'{path.name}: {section}')


@pytest.mark.parametrize('node', sorted(node_params()))
def test_help_lists_every_parameter_as_declared(node):
    params = node_params()[node]
    done = subprocess.run([executable(node), '--help'], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    module = sys.modules[node_class(node).__module__]  # the node's own module
    assert done.stdout.strip() == usage(module.__doc__ or '', params).strip()
    for p in params:
        assert p.help_line() in done.stdout.splitlines(), p.name
