"""A run recorded to a rosbag2 bag (rosbags library) gives back the same scenario outputs.

The bag is a standard rosbag2 bag (metadata.yaml, MCAP or sqlite3 storage, message
definitions), readable by ``ros2 bag`` on a ROS installation; here it is read back with
``rosbags`` and turned into trajectory.csv, summary.json and the plots.
"""

import os

import numpy as np
import pytest
from stack_support import read_outputs, require_ros, run_stack
import yaml


@pytest.mark.parametrize('storage,layout', [('mcap', 'processes'), ('sqlite3', 'composed')])
def test_recorded_bag_reproduces_the_outputs(tmp_path, storage, layout):
    require_ros()
    pytest.importorskip('rosbags')
    from rosbags.rosbag2 import Reader

    from paduav_control.nodes.recording import read_bag
    from paduav_sim.plant_outputs import outputs_from_bag
    out, bag = tmp_path / 'run', tmp_path / 'bag'
    extra = ['--composed'] if layout == 'composed' else []
    code, text = run_stack('--scenario', 'case2', '--duration', 3.0, '--seed', 4, '--out', out,
                           '--no-plots', '--record', bag, '--bag-storage', storage, *extra)
    assert code == 0, text[-4000:]
    assert os.path.isfile(bag / 'metadata.yaml')
    with open(bag / 'metadata.yaml', 'r', encoding='utf-8') as stream:
        info = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert info['storage_identifier'] == storage
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    steps = 600
    # One command and one true state per step, stamped t_k. A step the plant sent again (a
    # message late on a loaded machine: `step_resends`) is in the bag twice, with the same
    # content (the nodes repeat their cached answer): count the stamps, not the messages.
    stamps = [k * 5_000_000 for k in range(steps)]
    data = read_bag(bag)
    assert sorted(data['truth']) == stamps
    assert sorted(data['commands'][1]) == sorted(data['commands'][2]) == stamps
    assert counts['/paduav/subplane1/command'] >= steps
    assert counts['/paduav/odom'] >= steps + 2  # and the priming sample, before and after t_0
    _check_3d_view(bag, counts)
    # WHEN the outputs are made from the bag, THEN they equal the plant's own
    from_bag = tmp_path / 'from_bag'
    summary = outputs_from_bag(bag, from_bag, scenario='case2', plots=True)
    assert summary['control_steps'] == steps
    _, plant_table = read_outputs(out)
    _, bag_table = read_outputs(from_bag)
    for column in plant_table:
        if column == 'valid':
            continue
        np.testing.assert_allclose(bag_table[column], plant_table[column], rtol=0, atol=1e-12,
                                   err_msg=column)
    assert any(name.endswith('.png') for name in os.listdir(from_bag))


def _check_3d_view(bag, counts):
    """The bag holds the plant's 3-D view: the URDF once, markers that match the true state."""
    from rosbags.rosbag2 import Reader

    from paduav_control.nodes.recording import make_typestore
    assert counts['/robot_description'] == 1
    assert counts['/paduav/visualization'] > 0
    try:
        import tf2_msgs  # noqa: F401
        assert counts['/tf'] > 0
    except ImportError:   # the PyPI wheels have no tf2_msgs: no /tf, the markers need none
        assert '/tf' not in counts
    store = make_typestore()
    truth, markers = {}, []
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == '/robot_description':
                assert '<robot name="paduav">' in store.deserialize_cdr(raw, conn.msgtype).data
            elif conn.topic == '/paduav/sim/ground_truth/odom':
                msg = store.deserialize_cdr(raw, conn.msgtype)
                pose = msg.pose.pose
                truth[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = (
                    [pose.position.x, pose.position.y, pose.position.z],
                    [pose.orientation.x, pose.orientation.y, pose.orientation.z,
                     pose.orientation.w])
            elif conn.topic == '/paduav/visualization':
                markers.append(store.deserialize_cdr(raw, conn.msgtype))
    for arr in markers:
        body = next(m for m in arr.markers if m.id == 0)
        assert body.header.frame_id == 'world'
        ns = body.header.stamp.sec * 10**9 + body.header.stamp.nanosec
        p, q = truth[ns]
        np.testing.assert_allclose([body.pose.position.x, body.pose.position.y,
                                    body.pose.position.z], p, rtol=0, atol=1e-12)
        np.testing.assert_allclose([body.pose.orientation.x, body.pose.orientation.y,
                                    body.pose.orientation.z, body.pose.orientation.w], q,
                                   rtol=0, atol=1e-12)
