"""URDF, TF and markers against the state and the parameters (frames, quaternions, axes)."""

import math
import os
import xml.etree.ElementTree as ET

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

from paduav_control.core import so3
from paduav_control.core.params import load_params
from paduav_sim import visualization as vis

HERE = os.path.dirname(os.path.abspath(__file__))
SHIPPED_URDF = os.path.join(HERE, '..', 'urdf', 'paduav.urdf')

angle = st.floats(-math.pi, math.pi, allow_nan=False)
coord = st.floats(-50.0, 50.0, allow_nan=False)


@pytest.fixture(scope='module')
def vehicle():
    return load_params().vehicle


def _quat(msg):
    return np.array([msg.x, msg.y, msg.z, msg.w])


def _vec(msg):
    return np.array([msg.x, msg.y, msg.z])


def _state(roll, pitch, yaw, b1, b2):
    q = np.asarray(so3.matrix_to_quat(so3.euler_zyx_to_matrix(roll, pitch, yaw)))
    return q, np.array([b1, b2])


class _TF:
    """Stand-in with the TFMessage layout, for installations without tf2_msgs."""

    def __init__(self):
        self.transforms = []


def _compose(transforms, child):
    """World pose (R, t) of ``child`` by chaining the (parent, child, t, q) list."""
    by_child = {c: (parent, t, q) for parent, c, t, q in transforms}
    R, t = np.eye(3), np.zeros(3)
    while child in by_child:
        parent, tc, qc = by_child[child]
        Rc = so3.quat_to_matrix(qc)
        R, t = Rc @ R, Rc @ t + tc
        child = parent
    assert child == 'world'
    return R, t


@settings(max_examples=200, deadline=None)
@given(x=coord, y=coord, z=coord, roll=angle, pitch=st.floats(-1.5707963, 1.5707963),
       yaw=angle, b1=angle, b2=angle, T1=st.floats(0.0, 40.0), T2=st.floats(0.0, 40.0))
def test_tf_and_markers_match_the_state(vehicle, x, y, z, roll, pitch, yaw, b1, b2, T1, T2):
    """TF and markers place each subplane where the state puts it.

    Through TF, subplane i is at p + R p_ci with attitude R Ry(beta_i); its thrust arrow
    points along that attitude's +z with T_i THRUST_SCALE m; the markers agree with TF.
    """
    p = np.array([x, y, z])
    q, beta = _state(roll, pitch, yaw, b1, b2)
    R = so3.quat_to_matrix(q)
    d = vehicle.arm_length
    msg = vis.tf_message(123456789, p, q, beta, d, msg_type=_TF)
    items = [(tr.header.frame_id, tr.child_frame_id, _vec(tr.transform.translation),
              _quat(tr.transform.rotation)) for tr in msg.transforms]
    assert [(a, b) for a, b, *_ in items] == [('world', 'base_link'), ('base_link', 'subplane1'),
                                              ('base_link', 'subplane2')]
    for tr in msg.transforms:
        assert tr.header.stamp.sec == 0 and tr.header.stamp.nanosec == 123456789
        assert abs(np.linalg.norm(_quat(tr.transform.rotation)) - 1.0) < 1e-12
    np.testing.assert_allclose(items[0][2], p)
    np.testing.assert_allclose(so3.quat_to_matrix(items[0][3]), R, atol=1e-12)
    markers = {m.id: m for m in vis.marker_array(5, p, q, beta, (T1, T2), d).markers}
    for i, (frame, sign, b, T) in enumerate((('subplane1', 1.0, b1, T1),
                                             ('subplane2', -1.0, b2, T2))):
        Rw, tw = _compose(items, frame)
        np.testing.assert_allclose(tw, p + R @ np.array([sign * d, 0.0, 0.0]), atol=1e-9)
        np.testing.assert_allclose(Rw, R @ so3.Ry(b), atol=1e-12)
        # the joint axis: the subplane rotates about body +y, thrust stays in the body x-z
        Rj = so3.quat_to_matrix(items[i + 1][3])
        np.testing.assert_allclose(Rj @ [0.0, 1.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(Rj @ [0.0, 0.0, 1.0], [math.sin(b), 0.0, math.cos(b)],
                                   atol=1e-12)
        arrow = markers[30 + i]
        start, tip = _vec(arrow.points[0]), _vec(arrow.points[1])
        np.testing.assert_allclose(start, tw, atol=1e-9)
        np.testing.assert_allclose(tip - start, vis.THRUST_SCALE * T * Rw[:, 2], atol=1e-9)
    body = markers[0]
    np.testing.assert_allclose(_vec(body.pose.position), p)
    np.testing.assert_allclose(so3.quat_to_matrix(_quat(body.pose.orientation)), R, atol=1e-12)


def test_markers_frames_ids_and_reference(vehicle):
    q, beta = _state(0.0, math.pi / 2, 0.3, -math.pi / 2, -math.pi / 2)
    arr = vis.marker_array(10, [0.0, 0.0, 1.0], q, beta, (18.4, 18.4), vehicle.arm_length,
                           reference=([0.0, 0.0, 1.0], math.pi / 2, 0.3))
    ids = [m.id for m in arr.markers]
    assert len(ids) == len(set(ids))
    assert {0, 1, 30, 31, 40, 41} <= set(ids)
    for m in arr.markers:
        assert m.header.frame_id == 'world' and m.ns == 'paduav'
        assert abs(np.linalg.norm(_quat(m.pose.orientation)) - 1.0) < 1e-12
    ref_arrow = next(m for m in arr.markers if m.id == 41)
    direction = _vec(ref_arrow.points[1]) - _vec(ref_arrow.points[0])
    np.testing.assert_allclose(direction / np.linalg.norm(direction), [0.0, 0.0, -1.0],
                               atol=1e-12)   # the vertical: reference body x points down
    # vertical configuration (body x down, beta = -90 deg): subplane 1 below, subplane 2
    # above, both level, so both thrusts point up (docs/conventions.md: hover there)
    geo = vis.vehicle_geometry([0.0, 0.0, 1.0], q, beta, (18.4, 18.4), vehicle.arm_length)
    (c1, _, a1, _), (c2, _, a2, _) = geo['subplanes']
    assert c1[2] < 1.0 < c2[2]
    np.testing.assert_allclose(a1, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(a2, [0.0, 0.0, 1.0], atol=1e-12)


def test_tf_without_joints_and_without_tf2(vehicle):
    q, beta = _state(0.1, 0.2, 0.3, 0.4, 0.5)
    msg = vis.tf_message(0, [0, 0, 1], q, beta, vehicle.arm_length, joints=False,
                         msg_type=_TF)
    assert [t.child_frame_id for t in msg.transforms] == ['base_link']
    if vis.TFMessage is None:
        with pytest.raises(ValueError, match='tf2_msgs'):
            vis.tf_message(0, [0, 0, 1], q, beta, vehicle.arm_length)


def _parse(text):
    root = ET.fromstring(text)
    assert root.tag == 'robot'
    links = {e.get('name'): e for e in root.findall('link')}
    joints = {e.get('name'): e for e in root.findall('joint')}
    return links, joints


def test_urdf_matches_the_parameters(vehicle):
    links, joints = _parse(vis.urdf(vehicle))
    assert set(links) == {'base_link', 'subplane1', 'subplane2'}
    assert set(joints) == {'beta1', 'beta2'}   # the names of /paduav/joint_states
    for name, sign, child in (('beta1', 1.0, 'subplane1'), ('beta2', -1.0, 'subplane2')):
        j = joints[name]
        assert j.get('type') == 'revolute'
        assert j.find('parent').get('link') == 'base_link'
        assert j.find('child').get('link') == child
        assert [float(x) for x in j.find('axis').get('xyz').split()] == [0.0, 1.0, 0.0]
        xyz = [float(x) for x in j.find('origin').get('xyz').split()]
        assert xyz == [sign * vehicle.arm_length, 0.0, 0.0]
        assert [float(x) for x in j.find('origin').get('rpy').split()] == [0.0, 0.0, 0.0]
        assert float(j.find('limit').get('effort')) == vehicle.torque_max[1]
    for name, mass, inertia in (('base_link', vehicle.mass_body, vehicle.inertia_body),
                                ('subplane1', vehicle.mass_subplane, vehicle.inertia_subplane),
                                ('subplane2', vehicle.mass_subplane, vehicle.inertia_subplane)):
        inertial = links[name].find('inertial')
        assert float(inertial.find('mass').get('value')) == mass
        i = inertial.find('inertia')
        assert [float(i.get(k)) for k in ('ixx', 'iyy', 'izz')] == list(inertia)
        assert [float(i.get(k)) for k in ('ixy', 'ixz', 'iyz')] == [0.0, 0.0, 0.0]
    assert len(links['subplane1'].findall('visual')) == 2 + 4   # two arms, four rotors


def test_shipped_urdf_is_the_generated_one(vehicle):
    """urdf/paduav.urdf is what the generator makes of config/paduav.yaml."""
    with open(SHIPPED_URDF, encoding='utf-8') as stream:
        shipped = stream.read()
    assert shipped == vis.urdf(vehicle), (
        'urdf/paduav.urdf is stale: python -m paduav_sim.visualization --urdf > '
        'src/paduav_sim/urdf/paduav.urdf')
    assert vis.robot_description(vehicle).data == shipped


CONFIG = os.path.abspath(os.path.join(HERE, '..', '..', '..', 'config'))


def _layout_topics():
    """Topics named by config/paduav.rviz and config/paduav_foxglove.json."""
    import json

    import yaml
    if not os.path.isdir(CONFIG):
        pytest.skip('config/ is not here (package tested outside the repository)')
    with open(os.path.join(CONFIG, 'paduav.rviz'), encoding='utf-8') as stream:
        rviz = yaml.safe_load(stream)
    manager = rviz['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'world'
    rviz_topics = set()
    for display in manager['Displays']:
        for key in ('Topic', 'Description Topic'):
            if key in display:
                rviz_topics.add(display[key]['Value'])
    with open(os.path.join(CONFIG, 'paduav_foxglove.json'), encoding='utf-8') as stream:
        fox = json.load(stream)
    panels = fox['configById']
    fox_topics = set()
    for pid, cfg in panels.items():
        fox_topics.update(cfg.get('topics', {}))
        for layer in cfg.get('layers', {}).values():
            if layer.get('sourceType') == 'topic':
                fox_topics.add(layer['topic'])
        for path in cfg.get('paths', []):
            fox_topics.add(path['value'].split('.')[0])
        if 'topicToRender' in cfg:
            fox_topics.add(cfg['topicToRender'])
    assert panels['3D!paduav']['followTf'] == 'world'

    def leaves(node):
        if isinstance(node, str):
            return {node}
        return leaves(node['first']) | leaves(node['second'])
    assert leaves(fox['layout']) == set(panels)   # every panel is placed, none is missing
    return rviz_topics, fox_topics


def test_layouts_show_recorded_topics():
    """The RViz and Foxglove layouts name only topics the recorder writes to the bag."""
    from paduav_control.nodes.recording import RECORD_TOPICS
    from paduav_control.nodes.topics import TOPICS
    recorded = {topic for topic, _ in RECORD_TOPICS}
    rviz_topics, fox_topics = _layout_topics()
    assert rviz_topics == {TOPICS['visualization'], TOPICS['robot_description']}
    assert {TOPICS['visualization'], TOPICS['robot_description']} <= fox_topics
    assert rviz_topics | fox_topics <= recorded
