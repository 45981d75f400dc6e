"""Manual check: the bridge through an independent router (MAVProxy) to simulated autopilots.

Topology per subplane (all UDP on 127.0.0.1)::

    SimAutopilot --udpout--> MAVProxy (--master udpin:A) --out udpout:B--> Bridge (udpin:B)

MAVProxy is not a dependency of the stack: install it anywhere (for instance
``python3 -m venv /tmp/mp && /tmp/mp/bin/pip install MAVProxy``) and run::

    python3 -m paduav_control.bridge.testing.router_check --mavproxy /tmp/mp/bin/mavproxy.py

It streams commands, arms both subplanes, switches both to OFFBOARD, checks what the autopilots
decoded, stops the commands, and prints one line per check; exit code 0 when all passed.
"""

import argparse
import math
import subprocess
import sys
import tempfile
import time

import numpy as np

from paduav_control.bridge.bridge import Bridge
from paduav_control.bridge.config import config_from_tree
from paduav_control.bridge.modes import px4_custom_mode
from paduav_control.bridge.testing.harness import BASE_TREE, BODY_NORTH, deep_update, wait_for
from paduav_control.bridge.testing.sim_autopilot import SimAutopilot
from paduav_control.bridge.transport import free_udp_ports
from paduav_control.core.types import SubplaneCommand


def main(argv=None):
    """Run the check; return 0 when every check passed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--mavproxy', required=True, help='path of mavproxy.py')
    ap.add_argument('--duration', type=float, default=3.0, help='s of streaming')
    args = ap.parse_args(argv)
    masters, outs = free_udp_ports(2), free_udp_ports(2)
    tree = deep_update(BASE_TREE, {
        'ack_timeout_s': 0.5,
        'subplane1': {'url': f'udpin:127.0.0.1:{outs[0]}', 'rate_feedforward': True},
        'subplane2': {'url': f'udpin:127.0.0.1:{outs[1]}', 'rate_feedforward': True}})
    bridge = Bridge(config_from_tree(tree))
    bridge.start()
    logdir = tempfile.mkdtemp(prefix='router_check_')
    procs = [subprocess.Popen(
        [args.mavproxy, f'--master=udpin:127.0.0.1:{m}', f'--out=udpout:127.0.0.1:{o}',
         '--daemon', '--non-interactive', '--nowait', '--default-modules=',
         f'--state-basedir={logdir}'],
        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT) for m, o in zip(masters, outs)]
    sims = [SimAutopilot(f'udpout:127.0.0.1:{m}', sysid=i + 1).start()
            for i, m in enumerate(masters)]
    results = []

    def check(name, ok, detail=''):
        results.append(bool(ok))
        print(f'{"PASS" if ok else "FAIL"} {name} {detail}', flush=True)

    try:
        check('links up through MAVProxy',
              wait_for(lambda: all(lk.link_up for lk in bridge.links), 20.0))
        q = np.array([0.0, math.sin(-0.3), 0.0, math.cos(-0.3)])   # pitch -0.6 rad about FLU y

        stop = [False]

        def feed():
            bridge.set_body_attitude(BODY_NORTH)     # the odometry: heading offsets known
            for i in (1, 2):
                bridge.submit_command(SubplaneCommand(subplane=i, thrust=20.0, q_d=q,
                                                      omega_d=np.array([0.1, 0.2, 0.3])))

        t0 = time.monotonic()
        end = t0 + args.duration
        while time.monotonic() < end:
            feed()
            time.sleep(0.02)
        n = [len(s.messages('SET_ATTITUDE_TARGET', t0)) for s in sims]
        rate = [k / args.duration for k in n]
        check('setpoints streamed', min(rate) > 20.0, f'rates {rate[0]:.1f} {rate[1]:.1f} Hz')
        m = sims[0].messages('SET_ATTITUDE_TARGET', t0)[-1]
        check('decoded thrust', abs(m.thrust - 0.5) < 1e-6, f'{m.thrust:.4f}')
        check('decoded rates FRD', np.allclose(
            [m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate], [0.1, -0.2, -0.3]))
        import threading
        th = threading.Thread(target=lambda: [(feed(), time.sleep(0.02)) for _ in range(400)
                                              if not stop[0]], daemon=True)
        th.start()
        ok, msg = bridge.arm()
        check('arm both', ok and all(s.armed for s in sims), msg)
        ok, msg = bridge.set_offboard()
        check('offboard both', ok and all(s.in_offboard for s in sims), msg)
        sims[1].refuse_arm = 'Arming denied: router check'
        bridge.disarm()
        ok, msg = bridge.arm()
        check('arm both-or-neither', not ok and not any(s.armed for s in sims), msg)
        stop[0] = True
        th.join(10.0)
        land = px4_custom_mode(4, 6)
        check('both to AUTO.LAND after commands stop (pair policy)',
              wait_for(lambda: all(s.custom_mode == land for s in sims), 5.0))
        st = bridge.status(1)
        print(f'info subplane 1: rx_foreign={st.rx_foreign} drops={st.drops} '
              f'setpoints_sent={st.setpoints_sent}', flush=True)
    finally:
        bridge.stop()
        for s in sims:
            s.stop()
        for p in procs:
            p.terminate()
            try:
                p.wait(5.0)
            except subprocess.TimeoutExpired:
                p.kill()
    print(f'{sum(results)} passed, {len(results) - sum(results)} failed')
    return 0 if all(results) else 1


if __name__ == '__main__':
    sys.exit(main())
