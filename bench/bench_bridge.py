"""Benchmark 4: the MAVLink bridge node with two 250 Hz command streams.

Processes: the bridge node (``bridge_node_probe.py``: the unchanged ``mavlink_bridge`` node
with two timestamps wrapped in, see there) with both links on ``udpin:127.0.0.1:0``, as shipped
(``send_on_arrival: true``: each command's setpoint leaves on arrival, the 50 Hz stream timer as
keep-alive) and with the stream timer alone at the command rate (``send_on_arrival: false``,
``stream_rate_hz: 250``, the design before send-on-arrival); this process publishes
``/paduav/subplane{1,2}/command`` at 250 Hz each (a distinct thrust per command identifies it)
and runs two simulated PX4 autopilots (``paduav_control.bridge.testing.sim_autopilot``) that
send heartbeats and receive the frames.

Measured over a window after a warm-up:

- latency from a ROS command reaching the bridge's subscription callback to the MAVLink frame
  encoded from it leaving the socket (``sendto`` returned), p50 and p99, per subplane and
  pooled; commands superseded by a newer one before they were sent are counted;
- the bridge process's CPU use: (user + system CPU time from ``/proc/PID/stat``) / wall time;
- the frame rates the autopilots received.

With the stream timer alone a command waits for the next stream tick, so the latency is mostly
the phase between the command stream and that timer (0 to one stream period, 4 ms at 250 Hz);
on arrival it is the callback's conversion, validation and encoding.

Usage (workspace venv, after ``source install/setup.bash``):
``python bench/bench_bridge.py [--seconds S] [--rate HZ]``.
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402


def proc_cpu_seconds(pid):
    """User + system CPU time [s] of process ``pid`` (all its threads)."""
    with open(f'/proc/{pid}/stat', 'r', encoding='utf-8') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    ticks = os.sysconf('SC_CLK_TCK')
    return (int(fields[11]) + int(fields[12])) / ticks


def run(seconds, rate, executor='shipped', arrival=True, warmup=1.5):
    work = tempfile.mkdtemp(prefix='paduav-bench-bridge-')
    domain = common.private_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    ports_file = os.path.join(work, 'ports.json')
    out_file = os.path.join(work, 'stamps.json')
    log_path = os.path.join(work, 'bridge.log')
    argv = [sys.executable, os.path.join(common.BENCH_DIR, 'bridge_node_probe.py'),
            '--out', out_file, '--ports', ports_file, '--executor', executor, '--ros-args',
            '-p', f'send_on_arrival:={"true" if arrival else "false"}',
            *(() if arrival else ('-p', f'stream_rate_hz:={float(rate)!r}')),
            '-p', 'subplane1.url:=udpin:127.0.0.1:0', '-p', 'subplane2.url:=udpin:127.0.0.1:0']
    log = open(log_path, 'w', encoding='utf-8')
    proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    res = {'rate_hz': rate, 'window_s': seconds, 'domain_id': domain, 'log': log_path,
           'executor': executor, 'send_on_arrival': arrival}
    sims = []
    node = None
    try:
        t_end = time.monotonic() + 60.0
        while not os.path.isfile(ports_file):
            if proc.poll() is not None or time.monotonic() > t_end:
                raise RuntimeError('bridge did not start; see ' + log_path)
            time.sleep(0.05)
        time.sleep(0.05)
        with open(ports_file, 'r', encoding='utf-8') as stream:
            ports = json.load(stream)['ports']

        os.environ['ROS_DOMAIN_ID'] = str(domain)
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from paduav_control.bridge.testing.sim_autopilot import SimAutopilot
        from paduav_msgs.msg import SubplaneCommand

        for i, port in enumerate(ports):
            sims.append(SimAutopilot(f'udpout:127.0.0.1:{port}', sysid=i + 1,
                                     autopilot='px4').start())
        rclpy.init()
        node = rclpy.create_node('bench_bridge_commands')
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pubs = [node.create_publisher(SubplaneCommand, f'/paduav/subplane{i}/command', qos)
                for i in (1, 2)]
        t_match = time.monotonic() + 20.0
        while any(p.get_subscription_count() == 0 for p in pubs):
            if time.monotonic() > t_match:
                raise RuntimeError('bridge subscriptions not matched')
            time.sleep(0.05)
        msgs = []
        for i in (1, 2):
            m = SubplaneCommand()
            m.subplane = i
            m.orientation_desired.w = 1.0
            msgs.append(m)
        period = 1.0 / rate
        k = 0
        t0 = time.perf_counter()
        t_win0 = t_win1 = None
        t_limit = t0 + 30.0
        cpu0 = cpu1 = None
        win = [None, None]
        while True:
            now = time.perf_counter()
            if t_win0 is None and all(sim.last_setpoint_t is not None for sim in sims):
                # both links up and streaming: warm up, then measure
                t_win0 = now + warmup
                t_win1 = t_win0 + seconds
            if t_win0 is None and now > t_limit:
                raise RuntimeError('the autopilots received no setpoint within 30 s')
            if t_win0 is None:
                pass
            elif cpu0 is None and now >= t_win0:
                cpu0, win[0] = proc_cpu_seconds(proc.pid), time.monotonic_ns()
                wall0 = now
            if t_win1 is not None and now >= t_win1:
                cpu1, win[1] = proc_cpu_seconds(proc.pid), time.monotonic_ns()
                wall1 = now
                break
            for m in msgs:
                m.thrust = 5.0 + 1e-4 * k
                pubs[m.subplane - 1].publish(m)
            k += 1
            target = t0 + k * period
            delay = target - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        res['commands_published_per_subplane'] = k
        res['publish_rate_hz'] = k / (time.perf_counter() - t0)
        res['bridge_cpu_s'] = cpu1 - cpu0
        res['bridge_cpu_fraction'] = (cpu1 - cpu0) / (wall1 - wall0)
        for i, sim in enumerate(sims):
            n = len(sim.messages('SET_ATTITUDE_TARGET', since=sim.t0 + 0.0))
            res[f'autopilot{i + 1}_setpoints_received'] = n
        time.sleep(0.1)
    except Exception as exc:  # noqa: BLE001 - report, do not crash the whole bench run
        res['error'] = f'{type(exc).__name__}: {exc}'
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()
        for sim in sims:
            sim.stop()
        if node is not None:
            node.destroy_node()
            rclpy.try_shutdown()
    if os.path.isfile(out_file) and 'error' not in res:
        with open(out_file, 'r', encoding='utf-8') as stream:
            stamps = json.load(stream)
        res.update(analyse(stamps, win))
    return res


def analyse(stamps, window):
    """Latencies [us] command arrival -> first frame from it leaving, inside ``window``."""
    first_send = {}
    frames = {1: 0, 2: 0}
    for sub, name, thrust, t in stamps['sends']:
        if window[0] <= t <= window[1] and name.startswith('SET_'):
            frames[sub] += 1
        if thrust is not None:
            first_send.setdefault((sub, thrust), t)
    lat = {1: [], 2: []}
    superseded = {1: 0, 2: 0}
    arrived = {1: 0, 2: 0}
    for sub, thrust, t in stamps['arrivals']:
        if not window[0] <= t <= window[1]:
            continue
        arrived[sub] += 1
        ts = first_send.get((sub, thrust))
        if ts is None or ts < t:
            superseded[sub] += 1
        else:
            lat[sub].append(ts - t)
    span = (window[1] - window[0]) / 1e9
    out = {'latency_us': {f'subplane{s}': common.summary(lat[s], 1e-3) for s in (1, 2)}}
    out['latency_us']['both'] = common.summary(lat[1] + lat[2], 1e-3)
    out['commands_arrived'] = {str(s): arrived[s] for s in (1, 2)}
    out['commands_superseded'] = {str(s): superseded[s] for s in (1, 2)}
    out['setpoint_frames_per_s'] = {str(s): frames[s] / span for s in (1, 2)}
    out['command_arrivals_per_s'] = {str(s): arrived[s] / span for s in (1, 2)}
    return out


LABELS = {'shipped': "as shipped (main()'s executor)", 'multi': 'MultiThreadedExecutor(4)',
          'events': 'EventsExecutor (experiment)'}


def render(all_res):
    runs = all_res['runs']
    heads = ['MAVLink bridge'] + [
        LABELS[r['executor']] + (', send on arrival' if r.get('send_on_arrival') else
                                 f', stream timer alone at {r["rate_hz"]:g} Hz') for r in runs]
    rows = []
    for key in ('subplane1', 'subplane2', 'both'):
        row = [f'arrival -> frame sent, {key}: p50 / p99 / max [us]']
        for r in runs:
            s = (r.get('latency_us') or {}).get(key) or {}
            row.append(f'{common.fmt(s.get("median"), 0)} / {common.fmt(s.get("p99"), 0)} / '
                       f'{common.fmt(s.get("max"), 0)}' if s.get('n') else '-')
        rows.append(row)

    def per(r, key, f):
        if 'error' in r:
            return 'failed: ' + r['error']
        return f(r)
    extra = (
        ('bridge process CPU (user+sys) / wall, % of one core',
         lambda r: f'{100.0 * r["bridge_cpu_fraction"]:.1f}'),
        ('commands published per s per subplane', lambda r: f'{r["publish_rate_hz"]:.0f}'),
        ('commands reaching the callback per s (1 / 2)',
         lambda r: ' / '.join(f'{r["command_arrivals_per_s"][s]:.0f}' for s in ('1', '2'))),
        ('setpoint frames sent per s (1 / 2)',
         lambda r: ' / '.join(f'{r["setpoint_frames_per_s"][s]:.0f}' for s in ('1', '2'))),
        ('arrived commands superseded before being sent (1 / 2)',
         lambda r: ' / '.join(str(r['commands_superseded'][s]) for s in ('1', '2'))),
    )
    for name, f in extra:
        rows.append([name] + [per(r, name, f) for r in runs])
    text = common.table(heads, rows)
    r0 = runs[0]
    text += (f'\n\nTwo {r0["rate_hz"]:g} Hz command streams (RELIABLE, depth 10), PX4 '
             f'attitude_thrust profile, UDP on 127.0.0.1, {r0["window_s"]:g} s window per '
             f'configuration. With the stream timer alone a command waits for its next tick '
             f'(up to one stream period, {1e3 / r0["rate_hz"]:.1f} ms); on arrival it leaves '
             f'from the subscription callback (at most max_send_rate_hz, 500 Hz). Commands '
             'that never reach the callback were dropped from the KEEP_LAST 10 subscription '
             'queue.')
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=8.0, help='measurement window [s]')
    ap.add_argument('--rate', type=float, default=250.0, help='command rate [Hz]')
    ap.add_argument('--configs', default='shipped:arrival,shipped:timer,events:arrival',
                    help="comma list of EXECUTOR:MODE, EXECUTOR shipped (main()'s executor), "
                         'multi or events, MODE arrival (send_on_arrival) or timer (the stream '
                         'timer alone at --rate)')
    args = ap.parse_args(argv)
    runs = []
    for spec in filter(None, args.configs.split(',')):
        executor, _, mode = spec.partition(':')
        runs.append(run(args.seconds, args.rate, executor, mode != 'timer'))
    res = {'runs': runs}
    common.emit('bridge', 'MAVLink bridge', render(res), res)
    return 0 if all('error' not in r for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())
