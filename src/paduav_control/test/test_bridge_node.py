"""The mavlink_bridge node as a real process, against two simulated autopilots on 127.0.0.1.

Needs rclpy and the built paduav_msgs (``source install/setup.bash``); without them the test is
reported as skipped with the reason.
"""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy not available: source install/setup.bash')
paduav_msgs = pytest.importorskip('paduav_msgs.msg', reason='paduav_msgs not built')

from paduav_control.bridge.testing.harness import LOOPBACK_TREE, wait_for  # noqa: E402
from paduav_control.bridge.testing.sim_autopilot import SimAutopilot  # noqa: E402
from paduav_control.bridge.transport import free_udp_ports  # noqa: E402

PKG_ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))


def _start_bridge(name, ports, *params):
    """Start the bridge node as a process on a leased ROS domain of its own, and a test node.

    ``params`` are ``name:=value`` overrides after the two subplane URLs. Returns
    ``(process, lease, test node, its executor)``; :func:`_stop` ends them.
    """
    from rclpy.executors import SingleThreadedExecutor

    from paduav_control.domain_lease import lease_domain

    lease = lease_domain()   # exclusive: the values checked come from the topics
    env = dict(os.environ)
    env['PYTHONPATH'] = PKG_ROOT + os.pathsep + env.get('PYTHONPATH', '')
    env['ROS_DOMAIN_ID'] = str(lease.domain_id)
    cmd = [sys.executable, '-m', 'paduav_control.nodes.mavlink_bridge', '--ros-args',
           '-p', f'subplane1.url:=udpin:127.0.0.1:{ports[0]}',
           '-p', f'subplane2.url:=udpin:127.0.0.1:{ports[1]}']
    # the autopilots are threads of this process, on the wall clock: like Loopback, no silence
    # verdict from a loaded machine's stall (silence is tested on the simulated clock)
    for key, value in LOOPBACK_TREE.items():
        cmd += ['-p', f'{key}:={value}']
    for param in params:
        cmd += ['-p', param]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    rclpy.init(args=None, domain_id=lease.domain_id)
    node = rclpy.create_node(name)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    return proc, lease, node, ex


def _autopilots(ports):
    """One simulated autopilot per port (system ids 1, 2), started."""
    return [SimAutopilot(f'udpout:127.0.0.1:{p}', sysid=i + 1).start()
            for i, p in enumerate(ports)]


def _stop(node, proc, sims, lease):
    """Tear a node test down: the test node, the bridge process (SIGINT), the autopilots.

    Returns the bridge's output.
    """
    node.destroy_node()
    rclpy.try_shutdown()
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=15.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    for sim in sims:
        sim.stop()
    lease.release()
    return out


def test_node_process_streams_arms_and_reports():
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from paduav_msgs.msg import BridgeStatus, SubplaneCommand

    ports = free_udp_ports(2)
    proc, lease, node, ex = _start_bridge(
        'bridge_node_test', ports, 'subplane1.thrust_calibration.type:=linear',
        'subplane1.thrust_calibration.thrust_max_n:=40.0',
        'subplane2.thrust_calibration.type:=linear',
        'subplane2.thrust_calibration.thrust_max_n:=40.0', 'ack_timeout_s:=0.3')
    sims = []
    try:
        sims = _autopilots(ports)
        sims[0].q = [math.cos(0.25), 0.0, math.sin(0.25), 0.0]   # NED pitch +0.5 rad
        statuses, joints, diags = {}, [], []
        node.create_subscription(BridgeStatus, '/paduav/subplane1/bridge_status',
                                 lambda m: statuses.__setitem__(1, m), 10)
        node.create_subscription(BridgeStatus, '/paduav/subplane2/bridge_status',
                                 lambda m: statuses.__setitem__(2, m), 10)
        node.create_subscription(JointState, '/paduav/bridge/joint_states', joints.append, 10)
        node.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
        pubs = {i: node.create_publisher(SubplaneCommand, f'/paduav/subplane{i}/command', 10)
                for i in (1, 2)}
        odom_pub = node.create_publisher(Odometry, '/paduav/odom', 10)
        arm = node.create_client(Trigger, '/mavlink_bridge/arm')

        def spin(t):
            end = time.monotonic() + t
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)

        def publish_odom():
            o = Odometry()
            o.pose.pose.orientation.z = math.sin(math.pi / 4)   # body facing north, level
            o.pose.pose.orientation.w = math.cos(math.pi / 4)
            odom_pub.publish(o)

        def publish_commands():
            publish_odom()
            for i in (1, 2):
                m = SubplaneCommand()
                m.header.frame_id = f'subplane{i}'
                m.subplane = i
                m.thrust = 10.0 * i
                m.orientation_desired.w = 1.0
                m.angular_velocity_desired.x = 0.1
                pubs[i].publish(m)

        end = time.monotonic() + 30.0
        while time.monotonic() < end and not (
                all(i in statuses and statuses[i].streaming for i in (1, 2))):
            publish_commands()
            spin(0.02)
            assert proc.poll() is None, proc.stdout.read()
        assert statuses[1].link_up and statuses[2].link_up
        assert statuses[1].streaming and statuses[2].streaming
        t0 = time.monotonic()
        for _ in range(50):
            publish_commands()
            spin(0.02)
        for i, sim in zip((1, 2), sims):
            frames = sim.messages('SET_ATTITUDE_TARGET', t0)
            assert frames, f'no setpoints at subplane {i}'
            assert all(abs(m.thrust - 10.0 * i / 40.0) < 0.02 for m in frames), \
                [m.thrust for m in frames[:5]]
        assert arm.wait_for_service(timeout_sec=10.0)
        future = arm.call_async(Trigger.Request())
        while not future.done() and time.monotonic() - t0 < 30.0:
            publish_commands()
            spin(0.02)
        assert future.result().success, future.result().message
        assert sims[0].armed and sims[1].armed
        spin(0.5)
        assert wait_for(lambda: (publish_odom(), spin(0.05),
                                 joints and math.isfinite(joints[-1].position[0]))[2], 10.0)
        # Subplane 1 at FRD/NED pitch +0.5 rad (nose up), body level: nose up is a negative
        # rotation about FLU +y (left), so beta1 = -0.5 rad.
        assert abs(joints[-1].position[0] + 0.5) < 0.05, joints[-1].position
        assert abs(joints[-1].position[1]) < 0.05, joints[-1].position
        assert statuses[1].armed and statuses[1].mode == 'POSCTL'
        # Commands stop: the node reports the safe action within a generous window.
        assert wait_for(lambda: (spin(0.05), statuses[1].safe_action_active)[1], 10.0)
        assert 'stale' in statuses[1].safe_reason
        # A NaN command is rejected and counted, and switches subplane 1 to its safe action.
        bad = SubplaneCommand()
        bad.subplane = 1
        bad.thrust = float('nan')
        bad.orientation_desired.w = 1.0
        pubs[1].publish(bad)
        assert wait_for(lambda: (spin(0.05), statuses[1].commands_rejected >= 1)[1], 10.0)
        assert statuses[1].safe_action_active
        assert wait_for(lambda: (spin(0.05), len(diags) > 1)[1], 10.0)
        keys = {kv.key for kv in diags[-1].status[0].values}
        assert {'heartbeat_age_s', 'drops', 'rx.HEARTBEAT.rate_hz'} <= keys, keys
        assert np.isfinite(float(next(kv.value for kv in diags[-1].status[0].values
                                      if kv.key == 'heartbeat_age_s')))
    finally:
        out = _stop(node, proc, sims, lease)
    assert proc.returncode == 0, out


def test_node_reports_a_mode_change_at_once_and_acts_on_the_other():
    """RC mode change on subplane 1 in flight: reported at once, subplane 2 to AUTO.LAND.

    ERROR on /diagnostics, bridge_status and the log, the latency measured from the stand-in's
    HEARTBEAT that shows the change.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from std_srvs.srv import SetBool, Trigger

    from paduav_msgs.msg import BridgeStatus, SubplaneCommand

    ports = free_udp_ports(2)
    proc, lease, node, ex = _start_bridge('bridge_fault_test', ports, 'ack_timeout_s:=0.3')
    sims = []
    try:
        sims = _autopilots(ports)
        statuses, errors = {}, []

        def on_status(m):
            statuses[m.subplane] = m
            if m.safe_reason.startswith('ERROR') and not any(e[0] == 'status' for e in errors):
                errors.append(('status', time.monotonic(), m.safe_reason))

        def on_diag(arr):
            for st in arr.status:
                if st.name.endswith('subplane1') and st.level == bytes([2]) \
                        and 'mode_left' in st.message:
                    errors.append(('diag', time.monotonic(), st.message))

        for i in (1, 2):
            node.create_subscription(BridgeStatus, f'/paduav/subplane{i}/bridge_status',
                                     on_status, 10)
        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
        pubs = {i: node.create_publisher(SubplaneCommand, f'/paduav/subplane{i}/command', 10)
                for i in (1, 2)}
        odom_pub = node.create_publisher(Odometry, '/paduav/odom', 10)
        clients = {n: node.create_client(Trigger, f'/mavlink_bridge/{n}')
                   for n in ('arm', 'set_offboard')}
        emergency = node.create_client(SetBool, '/mavlink_bridge/emergency_disarm')

        def tick():
            o = Odometry()
            o.pose.pose.orientation.z = math.sin(math.pi / 4)   # facing north, as the sims
            o.pose.pose.orientation.w = math.cos(math.pi / 4)
            odom_pub.publish(o)
            for i in (1, 2):
                m = SubplaneCommand()
                m.subplane = i
                m.thrust = 18.0
                m.orientation_desired.w = 1.0
                pubs[i].publish(m)
            ex.spin_once(timeout_sec=0.02)
            assert proc.poll() is None, proc.stdout.read()

        def until(pred, timeout):
            end = time.monotonic() + timeout
            while time.monotonic() < end and not pred():
                tick()
            return pred()

        def call(client, request):
            assert client.wait_for_service(timeout_sec=10.0)
            fut = client.call_async(request)
            assert until(fut.done, 30.0)
            return fut.result()

        assert until(lambda: all(i in statuses and statuses[i].streaming for i in (1, 2)), 30.0)
        until(lambda: False, 1.5)                       # heading offsets and parameters known
        for name in ('arm', 'set_offboard'):
            res = call(clients[name], Trigger.Request())
            assert res.success, (name, res.message)
        assert sims[0].in_offboard and sims[1].in_offboard and sims[0].armed
        t_change = time.monotonic()
        sims[0].rc_mode_change('POSCTL')
        assert until(lambda: {e[0] for e in errors} >= {'diag', 'status'}, 15.0), errors
        t_frame = sims[0].first_sent('HEARTBEAT', t_change, lambda a, m: m == 3 << 16)
        lat = {kind: t - t_frame for kind, t, _ in errors if kind in ('diag', 'status')}
        print(f'node report latency (wall, loaded machine): /diagnostics '
              f'{lat["diag"] * 1e3:.1f} ms, bridge_status {lat["status"] * 1e3:.1f} ms')
        # Far below the 3 s heartbeat timeout: the fault path reported it, not the link loss.
        assert 0.0 <= lat['diag'] < 3.0 and 0.0 <= lat['status'] < 3.0, lat
        assert until(lambda: sims[1].custom_mode == (6 << 24) | (4 << 16), 10.0)   # AUTO.LAND
        # Emergency disarm: refused without the confirmation, both disarmed with it.
        res = call(emergency, SetBool.Request(data=False))
        assert not res.success and sims[1].armed
        res = call(emergency, SetBool.Request(data=True))
        assert res.success, res.message
        assert not sims[0].armed and not sims[1].armed
    finally:
        out = _stop(node, proc, sims, lease)
    assert proc.returncode == 0, out
    assert 'ERROR mode_left' in out, out[-2000:]


def test_node_rate_feedback_shapes_rates_thrust_with_the_measurement_of_the_stamp():
    """``rate_feedback: true``: subplane 1 (``rates_thrust``) gets omega_d + K log(R_s^T R_d).

    Body level facing east, beta1 = 0.2 rad measured (``/paduav/joint_states``), q_d = the
    identity: R_s^T R_d = Ry(-0.2), so omega_sp = omega_d + K (0, -0.2, 0) FLU, on the wire
    FRD (x, -y, -z). Each step's odometry, joint states and commands share a stamp and are
    published commands first: the bridge holds a command until its measurement has been read.
    Subplane 2 (``attitude_thrust``) is not shaped.
    """
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from paduav_msgs.msg import BridgeStatus, SubplaneCommand

    ports = free_udp_ports(2)
    proc, lease, node, ex = _start_bridge(
        'bridge_rate_feedback_test', ports, 'subplane1.profile:=rates_thrust',
        'rate_feedback:=true', 'rate_feedback_k:=[3.0,6.5,2.0]')
    sims = []
    try:
        sims = _autopilots(ports)
        statuses = {}
        node.create_subscription(BridgeStatus, '/paduav/subplane1/bridge_status',
                                 lambda m: statuses.__setitem__(1, m), 10)
        pubs = {i: node.create_publisher(SubplaneCommand, f'/paduav/subplane{i}/command', 10)
                for i in (1, 2)}
        odom_pub = node.create_publisher(Odometry, '/paduav/odom', 10)
        joint_pub = node.create_publisher(JointState, '/paduav/joint_states', 10)
        step = [0]

        def spin(t):
            end = time.monotonic() + t
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)

        def publish_step():
            step[0] += 1
            sec, nsec = divmod(step[0] * 5_000_000, 1_000_000_000)
            for i in (1, 2):
                m = SubplaneCommand()
                m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                m.subplane = i
                m.thrust = 10.0
                m.orientation_desired.w = 1.0
                m.angular_velocity_desired.x = 0.1
                pubs[i].publish(m)
            o = Odometry()
            o.header.stamp.sec, o.header.stamp.nanosec = sec, nsec
            o.pose.pose.orientation.w = 1.0
            odom_pub.publish(o)
            js = JointState()
            js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
            js.name, js.position, js.velocity = ['beta1', 'beta2'], [0.2, -0.3], [0.0, 0.0]
            joint_pub.publish(js)

        end = time.monotonic() + 30.0
        while time.monotonic() < end and not (1 in statuses and statuses[1].streaming):
            publish_step()
            spin(0.02)
            assert proc.poll() is None, proc.stdout.read()
        t0 = time.monotonic()
        for _ in range(30):
            publish_step()
            spin(0.02)
        got = sims[0].messages('SET_ATTITUDE_TARGET', t0)
        assert got, 'no setpoints at subplane 1'
        for m in got:
            assert m.type_mask == 128
            np.testing.assert_allclose([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate],
                                       [0.1, 6.5 * 0.2, 0.0], atol=1e-6)
        other = sims[1].messages('SET_ATTITUDE_TARGET', t0)
        assert other and all(m.type_mask == 7 for m in other)   # attitude_thrust, unshaped
    finally:
        out = _stop(node, proc, sims, lease)
    assert proc.returncode == 0, out
