"""Parameters of several joints: ``joints`` and the per-joint ``<joint>.<name>`` settings."""

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.ros]
"""Nodes made in this process (rclpy, a DDS participant each)."""

DOMAIN = 171


def node_with(args, params):
    import rclpy
    from sma_laguerre_control.nodes.parameters import ParameterizedNode
    rclpy.init(args=['--ros-args', *args], domain_id=DOMAIN)
    try:
        node = ParameterizedNode('probe_node', params)
        return dict(node.values), node
    except BaseException:
        rclpy.try_shutdown()
        raise


def test_joints_unset_is_one_joint_and_a_list_names_them():
    import rclpy
    from sma_laguerre_control.nodes.schema import JOINTS
    values, node = node_with([], (JOINTS,))
    assert values['joints'] == []
    node.destroy_node()
    rclpy.try_shutdown()
    values, node = node_with(['-p', 'joints:=[thumb, index_2]'], (JOINTS,))
    assert values['joints'] == ['thumb', 'index_2']
    node.destroy_node()
    rclpy.try_shutdown()


@pytest.mark.parametrize('names, reason', [
    ('[Thumb]', 'not a joint name'), ('[thumb, thumb]', 'named twice'),
    ('[2nd]', 'not a joint name')])
def test_bad_joint_names_are_refused_with_the_reason(names, reason):
    import rclpy
    from sma_laguerre_control.nodes.parameters import ConfigurationError
    from sma_laguerre_control.nodes.schema import JOINTS
    with pytest.raises(ConfigurationError, match=reason):
        node_with(['-p', f'joints:={names}'], (JOINTS,))
    rclpy.try_shutdown()


def test_a_joint_setting_defaults_to_the_nodes_and_a_file_sets_one_joint(tmp_path):
    import rclpy
    from sma_laguerre_control.nodes.parameters import ConfigurationError
    from sma_laguerre_control.nodes.schema import JOINTS, Param
    gain = Param('static_gain', 1e-3, 'a gain', 0.0, 1.0, read_only=True, unit='m/V')
    file = tmp_path / 'hand.yaml'
    file.write_text('/**:\n  ros__parameters:\n    joints: [thumb, index, ring]\n'
                    '    static_gain: 0.002\n    index:\n      static_gain: 0.0005\n')
    values, node = node_with(['--params-file', str(file)], (JOINTS, gain))
    assert node.declare_joints(values['joints'], [gain]) == {
        'static_gain': [0.002, 0.0005, 0.002]}
    node.destroy_node()
    rclpy.try_shutdown()
    file.write_text('/**:\n  ros__parameters:\n    joints: [thumb]\n    thumb:\n'
                    '      static_gain: 7.0\n')  # out of the range of static_gain
    values, node = node_with(['--params-file', str(file)], (JOINTS, gain))
    with pytest.raises(ConfigurationError, match='thumb.static_gain'):
        node.declare_joints(values['joints'], [gain])
    node.destroy_node()
    rclpy.try_shutdown()
