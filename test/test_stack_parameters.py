"""Parameters: declared with descriptors, validated on set, a bad value named in the message.

A node started with a bad value from the command line exits with a message that names it; a
running node refuses a bad value set through its parameter service (what ``ros2 param set``
calls) with a reason that names it, accepts a good one, and refuses read-only ones.
"""

import subprocess
import sys

from stack_support import CONFIG, private_env, Probe, Proc, require_ros


def test_bad_start_up_value_stops_the_node_with_its_name():
    require_ros()
    proc = Proc([sys.executable, '-m', 'paduav_control.nodes.position_controller',
                 '--ros-args', '--params-file', CONFIG, '-p', 'gains.k_p:=-1.0'], private_env())
    code = proc.wait(60)
    assert code != 0
    assert 'gains.k_p' in proc.text, proc.text


def _set(probe, node, name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, SetParameters
    client = probe.node.create_client(SetParameters, f'/{node}/set_parameters')
    assert client.wait_for_service(timeout_sec=30.0)
    pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
    future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name,
                                                                          value=pv)]))
    assert probe.spin_until(future.done, 30)
    describe = probe.node.create_client(DescribeParameters, f'/{node}/describe_parameters')
    assert describe.wait_for_service(timeout_sec=30.0)
    dfuture = describe.call_async(DescribeParameters.Request(names=[name]))
    assert probe.spin_until(dfuture.done, 30)
    return future.result().results[0], dfuture.result().descriptors[0]


def test_running_node_validates_parameter_changes():
    require_ros()
    env = private_env()
    proc = Proc([sys.executable, '-m', 'paduav_control.nodes.attitude_controller',
                 '--ros-args', '--params-file', CONFIG], env)
    probe = Probe(env)
    try:
        result, desc = _set(probe, 'attitude_controller', 'gains.k_xi', -2.0)
        assert not result.successful and 'gains.k_xi' in result.reason
        assert '[1/s^2]' in desc.description
        result, _ = _set(probe, 'attitude_controller', 'gains.k_xi', 3.0)
        assert result.successful
        result, desc = _set(probe, 'attitude_controller', 'delays.attitude', 0.5)
        assert not result.successful and desc.read_only
        result, _ = _set(probe, 'attitude_controller', 'gains.hysteresis_delta', 4.0)
        assert not result.successful and 'gains.hysteresis_delta' in result.reason
        # the cross-key rule (core.options.taper_rule_error), the same words as at the YAML
        result, _ = _set(probe, 'attitude_controller', 'control.force_taper_start_deg', 130.0)
        assert not result.successful
        assert ('control.force_taper_start_deg (130 deg) must be below '
                'control.force_taper_end_deg (120 deg)') in result.reason, result.reason
        result, _ = _set(probe, 'attitude_controller', 'control.force_taper_start_deg', 50.0)
        assert result.successful, result.reason
        assert proc.proc.poll() is None, proc.text
    finally:
        probe.close()
        proc.kill()


def test_malformed_params_file_is_one_clear_error(tmp_path):
    """A params file rcl cannot parse stops the node with exit 2 and the reason, no traceback."""
    require_ros()
    bad = tmp_path / 'malformed.yaml'
    bad.write_text('a: [\n')
    proc = subprocess.run(
        [sys.executable, '-m', 'paduav_control.nodes.position_controller', '--ros-args',
         '--params-file', str(bad)],
        env=private_env(), capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert 'error: cannot start the node' in proc.stderr and 'Traceback' not in proc.stderr
