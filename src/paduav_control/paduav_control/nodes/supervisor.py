"""Supervision of the stack's processes: start them, forward their output, stop them cleanly.

ROS-free. :class:`Supervisor` starts each ``(name, argv)`` of
:func:`paduav_control.nodes.stack.process_commands`, forwards its output line by line with a
``[name]`` prefix, ends the run when the plant exits (the recorder is given time to drain) or a
process dies, and stops the rest with SIGINT, then SIGTERM, then SIGKILL after grace periods.
"""

import signal
import subprocess
import sys
import threading
import time

from paduav_control.cli import EXIT_INTERRUPTED, EXIT_NODE_DIED

RECORDER_DRAIN_WAIT = 15.0  # s (wall): the recorder's own drain, at most 10 s, plus margin


class Supervisor:
    """Start processes, forward their output with a prefix, stop them all cleanly."""

    def __init__(self, commands, env=None, out=None, grace=8.0):
        self.commands = commands
        self.grace = float(grace)
        self.env = env
        self.out = out or sys.stdout
        self.procs = {}
        self._threads = []
        self._lock = threading.Lock()
        self.stop_requested = None

    def log(self, text):
        """Print one supervisor line."""
        with self._lock:
            print(f'[stack] {text}', file=self.out, flush=True)

    def _forward(self, name, stream):
        for line in iter(stream.readline, ''):
            with self._lock:
                self.out.write(f'[{name}] {line}' if line.endswith('\n') else
                               f'[{name}] {line}\n')
                self.out.flush()
        stream.close()

    def start(self):
        """Start every process (each in its own session, so only we signal it)."""
        for name, argv in self.commands:
            proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, text=True, bufsize=1,
                                    env=self.env, start_new_session=True)
            self.procs[name] = proc
            thread = threading.Thread(target=self._forward, args=(name, proc.stdout),
                                      daemon=True)
            thread.start()
            self._threads.append(thread)
            self.log(f'started {name} (pid {proc.pid})')

    def request_stop(self, signum, frame=None):
        """Signal handler: remember the request; the supervision loop stops everything."""
        self.stop_requested = signum

    def wait(self, main='plant', poll=0.1):
        """Supervise until ``main`` exits, another process dies, or a stop is requested.

        Returns
        -------
        int
            The exit code of the run (see the module docstring).
        """
        while True:
            if self.stop_requested is not None:
                self.log(f'signal {self.stop_requested}: stopping every process')
                self.stop_all()
                return EXIT_INTERRUPTED
            for name, proc in self.procs.items():
                code = proc.poll()
                if code is None:
                    continue
                if name == main or len(self.procs) == 1:
                    self.log(f'{name} finished with exit code {code}')
                    rec = self.procs.get('recorder')
                    if rec is not None and name != 'recorder':
                        # it writes what is still queued and closes the bag by itself once
                        # the run's end is announced; a signal only if it does not
                        try:
                            rec.wait(timeout=RECORDER_DRAIN_WAIT)
                        except subprocess.TimeoutExpired:
                            self.log('recorder still running: stopping it')
                    self.stop_all(first=[n for n in self.procs if n == 'recorder'])
                    return code
                self.log(f'ERROR: {name} died with exit code {code}; stopping the run')
                self.stop_all(first=[main] if main in self.procs else [])
                return EXIT_NODE_DIED
            time.sleep(poll)

    def stop_all(self, first=(), grace=None):
        """Stop every live process: SIGINT (``first`` ones first), then SIGTERM, then SIGKILL.

        The ``first`` group (the plant, so that it writes its outputs, or the recorder, so that
        it closes its bag) is signalled and waited for before the others.
        """
        grace = self.grace if grace is None else grace
        groups = [[n for n in first if n in self.procs],
                  [n for n in self.procs if n not in first]]
        for group in groups:
            for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, 3.0),
                              (signal.SIGKILL, 3.0)):
                live = [n for n in group if self.procs[n].poll() is None]
                if not live:
                    break
                if sig != signal.SIGINT:
                    self.log(f'sending {signal.Signals(sig).name} to {", ".join(live)}')
                for name in live:
                    try:
                        self.procs[name].send_signal(sig)
                    except ProcessLookupError:
                        pass
                deadline = time.monotonic() + wait
                for name in live:
                    self._wait_one(name, max(0.0, deadline - time.monotonic()))
        for thread in self._threads:
            thread.join(timeout=2.0)

    def _wait_one(self, name, timeout):
        try:
            self.procs[name].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
