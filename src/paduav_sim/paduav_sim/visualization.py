"""The vehicle in 3-D: URDF, TF transforms, RViz/Foxglove markers, from the plant's state.

Pure functions, no node: the plant node calls them at ``nodes.plant.visualization_rate`` and
publishes the results; the recorder writes them into the bag. Frames and conventions are those
of ``docs/conventions.md``:

- ``world`` (ENU) -> ``base_link`` (FLU, the central frame): translation ``p``, rotation ``q``
  (x, y, z, w), body to world;
- ``base_link`` -> ``subplane{i}``: translation ``p_ci = (+d, 0, 0)`` for i = 1 and
  ``(-d, 0, 0)`` for i = 2 (``d = vehicle.arm_length``), rotation ``Ry(beta_i)``: the revolute
  joint ``beta{i}`` about body +y (the names of ``/paduav/joint_states``);
- thrust ``T_i`` along the subplane's +z.

:func:`urdf` writes the same tree as a URDF (body, two subplanes on revolute joints about y,
four rotors each), with the masses, inertias and arm length of the parameters, so
``robot_state_publisher``, RViz's RobotModel and Foxglove's URDF layer draw the vehicle that is
simulated. The box and rotor sizes are for display only (not in the paper).

Message builders take the message classes from their packages; ``tf2_msgs`` is not on PyPI,
so :data:`TFMessage` is None where it is not installed (the plant then publishes no ``/tf``;
the markers, in ``world``, need no TF).
"""

import math
from xml.sax.saxutils import escape

from geometry_msgs.msg import Point, TransformStamped
import numpy as np
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from paduav_control.core import so3
from paduav_control.nodes.conversions import BODY_FRAME, JOINT_NAMES, WORLD_FRAME
from paduav_control.nodes.timing import ns_to_stamp

try:  # part of every ROS 2 installation (tf2), not of the PyPI wheels
    from tf2_msgs.msg import TFMessage
except ImportError:  # pragma: no cover - depends on the installation
    TFMessage = None

SUBPLANE_FRAMES = ('subplane1', 'subplane2')
MARKER_NS = 'paduav'

# Display geometry [m] (not in the paper; chosen to look like two 1.25 kg quadrotors)
BODY_BOX = (0.14, 0.10, 0.06)         # central frame
ROTOR_OFFSET = 0.15                   # rotor centre from the quadrotor centre, along x and y
ROTOR_RADIUS = 0.09
ROTOR_HEIGHT = 0.03                   # rotor plane above the quadrotor centre (along its +z)
FRAME_BOX = (2.0 * math.sqrt(2.0) * ROTOR_OFFSET, 0.03, 0.02)  # each crossed arm, rotor to rotor
THRUST_SCALE = 0.02                   # m of arrow per N of thrust (hover 18.4 N -> 0.37 m)

COLORS = {
    'body': (0.35, 0.35, 0.40, 1.0), 'hinge': (0.2, 0.2, 0.2, 1.0),
    'subplane1': (0.95, 0.55, 0.10, 1.0), 'subplane2': (0.55, 0.30, 0.75, 1.0),
    'rotor': (0.15, 0.15, 0.15, 0.6), 'thrust': (0.85, 0.10, 0.10, 1.0),
    'reference': (0.10, 0.70, 0.20, 0.8),
}


def subplane_offsets(arm_length):
    """Positions (2, 3) [m, base_link] of the subplane centres (on their hinge axes)."""
    d = float(arm_length)
    return np.array([[d, 0.0, 0.0], [-d, 0.0, 0.0]])


def transforms(p, q, beta, arm_length):
    """The TF tree of a state: a list of ``(parent, child, translation (3,), quat (4,))``.

    Parameters
    ----------
    p : (3,) body centre [m, world]
    q : (4,) attitude (x, y, z, w), body to world
    beta : (2,) joint angles [rad] about body +y
    arm_length : d [m]

    Returns
    -------
    ``world -> base_link`` then ``base_link -> subplane1``, ``base_link -> subplane2``;
    quaternions (x, y, z, w), normalised.
    """
    q = np.asarray(q, dtype=float)
    out = [(WORLD_FRAME, BODY_FRAME, np.asarray(p, dtype=float), q / np.linalg.norm(q))]
    for frame, offset, b in zip(SUBPLANE_FRAMES, subplane_offsets(arm_length), beta):
        out.append((BODY_FRAME, frame, offset, np.asarray(so3.matrix_to_quat(so3.Ry(b)))))
    return out


def _set_transform(msg, parent, child, translation, quat, stamp):
    msg.header.stamp = stamp
    msg.header.frame_id = parent
    msg.child_frame_id = child
    t, r = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(x) for x in translation)
    r.x, r.y, r.z, r.w = (float(x) for x in quat)
    return msg


def tf_message(ns, p, q, beta, arm_length, joints=True, msg_type=None):
    """``tf2_msgs/TFMessage`` of :func:`transforms` stamped ``ns`` [ns of sim time].

    ``joints=False`` keeps only ``world -> base_link`` (the joint transforms then come from
    ``robot_state_publisher`` fed with the joint states). ``msg_type`` defaults to
    :data:`TFMessage`; a ValueError when tf2_msgs is not installed.
    """
    msg_type = msg_type or TFMessage
    if msg_type is None:
        raise ValueError('tf2_msgs is not installed: no /tf (the markers need none)')
    stamp = ns_to_stamp(ns)
    items = transforms(p, q, beta, arm_length)
    if not joints:
        items = items[:1]
    msg = msg_type()
    msg.transforms = [_set_transform(TransformStamped(), *item, stamp) for item in items]
    return msg


def _color(name):
    return ColorRGBA(r=COLORS[name][0], g=COLORS[name][1], b=COLORS[name][2],
                     a=COLORS[name][3])


def _pose(marker, position, quat):
    pos, ori = marker.pose.position, marker.pose.orientation
    pos.x, pos.y, pos.z = (float(x) for x in position)
    ori.x, ori.y, ori.z, ori.w = (float(x) for x in quat)


def _marker(stamp, mid, kind, color, scale, position=(0.0, 0.0, 0.0), quat=(0, 0, 0, 1)):
    m = Marker()
    m.header.stamp = stamp
    m.header.frame_id = WORLD_FRAME
    m.ns = MARKER_NS
    m.id = int(mid)
    m.type = kind
    m.action = Marker.ADD
    m.frame_locked = False
    m.scale.x, m.scale.y, m.scale.z = (float(x) for x in scale)
    m.color = _color(color)
    _pose(m, position, quat)
    return m


def _point(x):
    return Point(x=float(x[0]), y=float(x[1]), z=float(x[2]))


def vehicle_geometry(p, q, beta, thrust, arm_length):
    """World poses of the drawn parts of a state (ROS-free; what :func:`marker_array` draws).

    Returns a dict: ``body`` (p, q); ``subplanes``: per subplane ``(centre (3,),
    quat (4,), thrust axis (3,), rotor centres (4, 3))`` [m, world]; ``thrust_tips``: (2, 3),
    the end points ``centre + THRUST_SCALE T_i z_i`` of the thrust arrows.
    """
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float) / np.linalg.norm(q)
    R = so3.quat_to_matrix(q)
    subs, tips = [], []
    for offset, b, T in zip(subplane_offsets(arm_length), beta, thrust):
        Rs = R @ so3.Ry(b)                      # subplane to world
        centre = p + R @ offset
        axis = Rs[:, 2]
        a = ROTOR_OFFSET
        rotors = np.array([centre + Rs @ np.array([sx * a, sy * a, ROTOR_HEIGHT])
                           for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))])
        subs.append((centre, np.asarray(so3.matrix_to_quat(Rs)), axis, rotors))
        tips.append(centre + THRUST_SCALE * max(float(T), 0.0) * axis)
    return {'body': (p, q), 'subplanes': subs, 'thrust_tips': np.array(tips)}


def marker_array(ns, p, q, beta, thrust, arm_length, reference=None):
    """``visualization_msgs/MarkerArray`` of the vehicle, its thrusts and the reference.

    All markers are in ``world`` (no TF needed), namespace ``paduav``, ids stable from call
    to call (each call replaces the previous drawing):

    - 0: the body (cube at p, q); 1: the hinge bar between the subplane centres;
    - 10 + i, 12 + i (i = 0, 1): the two crossed arms of subplane i+1 (its attitude
      ``R Ry(beta_i)``); 20 + 4 i + k: its rotors (discs in the rotor plane);
    - 30 + i: thrust arrow of subplane i+1, from its centre along its +z, ``THRUST_SCALE`` m/N;
    - 40: the reference position (sphere), 41: the reference body x axis
      ``Rz(psi) Ry(theta) e1`` (arrow, 0.4 m), when ``reference`` is given.

    Parameters
    ----------
    ns : stamp [ns of sim time]
    p, q, beta : state (m world; (x, y, z, w) body to world; rad)
    thrust : (2,) T_1, T_2 [N] as applied
    arm_length : d [m]
    reference : None or ``(p_d (3,) [m, world], theta [rad], psi [rad])``
    """
    stamp = ns_to_stamp(ns)
    geo = vehicle_geometry(p, q, beta, thrust, arm_length)
    body_p, body_q = geo['body']
    out = MarkerArray()
    m = out.markers
    m.append(_marker(stamp, 0, Marker.CUBE, 'body', BODY_BOX, body_p, body_q))
    bar = _marker(stamp, 1, Marker.LINE_LIST, 'hinge', (0.015, 0.0, 0.0))
    bar.points = [_point(geo['subplanes'][0][0]), _point(geo['subplanes'][1][0])]
    m.append(bar)
    for i, (centre, quat, axis, rotors) in enumerate(geo['subplanes']):
        name = SUBPLANE_FRAMES[i]
        Rs = so3.quat_to_matrix(quat)
        for j, yaw in enumerate((math.pi / 4, -math.pi / 4)):   # X frame: arms at +-45 deg
            arm_q = so3.matrix_to_quat(Rs @ so3.Rz(yaw))
            m.append(_marker(stamp, 10 + 2 * j + i, Marker.CUBE, name, FRAME_BOX, centre,
                             arm_q))
        for k, rc in enumerate(rotors):
            m.append(_marker(stamp, 20 + 4 * i + k, Marker.CYLINDER, 'rotor',
                             (2 * ROTOR_RADIUS, 2 * ROTOR_RADIUS, 0.005), rc, quat))
        arrow = _marker(stamp, 30 + i, Marker.ARROW, 'thrust', (0.02, 0.04, 0.06))
        arrow.points = [_point(centre), _point(geo['thrust_tips'][i])]
        m.append(arrow)
    if reference is not None:
        p_d, theta, psi = reference
        m.append(_marker(stamp, 40, Marker.SPHERE, 'reference', (0.06, 0.06, 0.06), p_d))
        x_ref = so3.Rz(psi) @ so3.Ry(theta) @ np.array([1.0, 0.0, 0.0])
        arrow = _marker(stamp, 41, Marker.ARROW, 'reference', (0.015, 0.03, 0.05))
        arrow.points = [_point(p_d), _point(np.asarray(p_d, dtype=float) + 0.4 * x_ref)]
        m.append(arrow)
    return out


def robot_description(vehicle):
    """``std_msgs/String`` holding :func:`urdf` of ``vehicle`` (for ``/robot_description``)."""
    return String(data=urdf(vehicle))


# ------------------------------------------------------------------------------------ URDF
def _fmt(x):
    return repr(float(x))


def _xyz(v):
    return ' '.join(_fmt(x) for x in v)


def _inertial(mass, inertia):
    ixx, iyy, izz = (float(x) for x in inertia)
    return (f'    <inertial>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <mass value="{_fmt(mass)}"/>\n'
            f'      <inertia ixx="{_fmt(ixx)}" ixy="0" ixz="0" iyy="{_fmt(iyy)}" iyz="0" '
            f'izz="{_fmt(izz)}"/>\n    </inertial>\n')


def _box(size, xyz=(0, 0, 0), rpy=(0, 0, 0), material='body'):
    return (f'    <visual>\n      <origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>\n'
            f'      <geometry><box size="{_xyz(size)}"/></geometry>\n'
            f'      <material name="{material}"/>\n    </visual>\n')


def _disc(xyz):
    return (f'    <visual>\n      <origin xyz="{_xyz(xyz)}" rpy="0 0 0"/>\n'
            f'      <geometry><cylinder radius="{_fmt(ROTOR_RADIUS)}" length="0.005"/>'
            f'</geometry>\n      <material name="rotor"/>\n    </visual>\n')


def urdf(vehicle):
    """URDF text of the PADUAV with the dimensions of ``vehicle`` (VehicleParams, Table 1).

    Links ``base_link`` (mass_body, inertia_body), ``subplane1``, ``subplane2``
    (mass_subplane, inertia_subplane, each an X-frame quadrotor with four rotor discs); joints
    ``beta1``, ``beta2``: revolute about +y (axis ``0 1 0``) at ``(+d, 0, 0)`` and
    ``(-d, 0, 0)``, effort limit ``torque_max[1]`` (the joint input tau_iy), angle limits
    +-pi (mechanically unbounded in the model). Inertias are about each link's origin, which
    is its centre of mass (docs/conventions.md).
    """
    d = float(vehicle.arm_length)
    lines = ['<?xml version="1.0"?>\n',
             '<!-- PADUAV: body and two quadrotors on passive revolute joints about body y.\n'
             '     Generated by paduav_sim.visualization.urdf() from config/paduav.yaml\n'
             '     (vehicle: masses, inertias, arm_length, torque_max); regenerate it with\n'
             '     the main of paduav_sim/visualization.py. Display sizes are not in the\n'
             '     paper. Frames: base_link FLU; subplane{1,2} FLU at (+-arm_length, 0, 0),\n'
             '     R_body_subplane = Ry(beta). -->\n',
             '<robot name="paduav">\n']
    for name, (r, g, b, a) in COLORS.items():
        lines.append(f'  <material name="{escape(name)}"><color rgba="{r} {g} {b} {a}"/>'
                     '</material>\n')
    lines.append('  <link name="base_link">\n')
    lines.append(_inertial(vehicle.mass_body, vehicle.inertia_body))
    lines.append(_box(BODY_BOX))
    lines.append(_box((2.0 * d, 0.015, 0.015), material='hinge'))
    lines.append('  </link>\n')
    for i, (frame, offset) in enumerate(zip(SUBPLANE_FRAMES, subplane_offsets(d))):
        lines.append(f'  <link name="{frame}">\n')
        lines.append(_inertial(vehicle.mass_subplane, vehicle.inertia_subplane))
        for yaw in (math.pi / 4, -math.pi / 4):
            lines.append(_box(FRAME_BOX, rpy=(0.0, 0.0, yaw), material=frame))
        a = ROTOR_OFFSET
        for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
            lines.append(_disc((sx * a, sy * a, ROTOR_HEIGHT)))
        lines.append('  </link>\n')
        lines.append(
            f'  <joint name="{JOINT_NAMES[i]}" type="revolute">\n'
            f'    <parent link="base_link"/>\n    <child link="{frame}"/>\n'
            f'    <origin xyz="{_xyz(offset)}" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n'
            f'    <limit lower="{_fmt(-math.pi)}" upper="{_fmt(math.pi)}" '
            f'effort="{_fmt(vehicle.torque_max[1])}" velocity="100.0"/>\n'
            '  </joint>\n')
    lines.append('</robot>\n')
    return ''.join(lines)


def main(argv=None):
    """``python -m paduav_sim.visualization --urdf [--config PATH]``: print the URDF."""
    import argparse

    from paduav_control.core.params import load_params
    ap = argparse.ArgumentParser(description='Print the PADUAV URDF for a parameter file.')
    ap.add_argument('--urdf', action='store_true', required=True)
    ap.add_argument('--config', default=None, help='paduav.yaml (default: located)')
    args = ap.parse_args(argv)
    print(urdf(load_params(args.config).vehicle), end='')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
