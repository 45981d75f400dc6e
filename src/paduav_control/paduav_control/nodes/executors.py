"""The ``main()`` of the node executables: executor choice, spinning, shutdown.

:func:`spin_nodes` runs one or several nodes in one process and executor with the Jazzy
shutdown pattern; :func:`run_single` is the ``main`` body of a one-node executable.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from paduav_control.core.schema import ConfigError
from paduav_control.nodes import local_bus
from paduav_control.nodes.timing import steady_clock
from paduav_control.nodes.topics import LOOP_TOPICS


def make_executor(kind='single'):
    """An executor by name: 'single' (SingleThreadedExecutor) or 'events' (EventsExecutor)."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    raise ValueError(f'--executor: unknown executor {kind!r} (single or events)')


def split_executor_arg(argv):
    """Remove ``--executor KIND`` from ``argv``; returns (kind, remaining argv)."""
    argv = list(argv)
    kind = 'single'
    for i, arg in enumerate(argv):
        if arg == '--executor' and i + 1 < len(argv):
            kind = argv[i + 1]
            del argv[i:i + 2]
            break
        if arg.startswith('--executor='):
            kind = arg.split('=', 1)[1]
            del argv[i]
            break
    return kind, argv


def wants_help(argv):
    """True when ``-h`` or ``--help`` is among the non-ROS arguments of ``argv``."""
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return '-h' in argv or '--help' in argv


def spin_nodes(factories, args=None, until_finished=False, help_text=None, direct=False):
    """Create nodes with ``factories`` in one process and one executor; spin; shut down.

    Parameters
    ----------
    factories : list of callables
        Each returns a node once ``rclpy.init`` has run.
    args : list of str, optional
        Command line (``sys.argv`` when None); ``--executor {single,events}`` is honoured.
    until_finished : bool
        Return as soon as any node sets ``finished`` (the plant at the end of a run) and every
        node with ``drains_after_run`` (the recorder) has finished too.
    help_text : str, optional
        Printed (and 0 returned, no node started) on ``-h`` / ``--help``.
    direct : bool
        Deliver the loop topics between these nodes in-process (:mod:`local_bus`); every
        publisher and subscriber of the loop must then be among ``factories``.

    Returns
    -------
    int
        Exit code: the first non-zero ``exit_code`` of a node, 1 on an exception, else 0.
    """
    argv = sys.argv if args is None else list(args)
    if wants_help(argv[1:]):
        print(help_text or 'PADUAV node: see docs/node_stack.md')
        print('options: --executor {single,events}; ROS arguments after --ros-args '
              '(--params-file config/paduav.yaml, -p name:=value, -r from:=to)')
        return 0
    kind, argv = split_executor_arg(argv)
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # noqa: BLE001 - rcl's RCLError, e.g. a malformed --params-file
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        print(f'error: cannot start the node: {reason}', file=sys.stderr)
        return 2
    nodes = []
    code = 0
    try:
        executor = make_executor(kind)
        bus = local_bus.install(local_bus.LocalBus(LOOP_TOPICS)) if direct else None
        nodes = [factory() for factory in factories]
        if bus is not None:
            local_bus.uninstall()
            bus.set_timer(nodes[0].create_timer(0.0, bus.drain, clock=steady_clock()))
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
            done = [getattr(n, 'finished', False) for n in nodes]
            if any(done):
                # a node that drains after the run (the recorder) is waited for
                draining = any(getattr(n, 'drains_after_run', False) and not d
                               for n, d in zip(nodes, done))
                if (until_finished and not draining) or all(done):
                    break
        codes = [getattr(n, 'exit_code', 0) for n in nodes]
        code = next((c for c in codes if c), 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as exc:   # a bad parameter or scenario: one line, exit 2
        print(f'error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except Exception as exc:  # noqa: BLE001 - report any start-up failure with its message
        print(f'error: {type(exc).__name__}: {exc}', file=sys.stderr, flush=True)
        code = 1
    finally:
        for node in nodes:
            close = getattr(node, 'close', None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # noqa: BLE001
                    print(f'error closing {node.get_name()}: {exc}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def run_single(node_cls, args=None, **kwargs):
    """``main`` body of a one-node executable; returns its exit code."""
    module = sys.modules.get(node_cls.__module__)
    return spin_nodes([lambda: node_cls(**kwargs)], args=args,
                      help_text=getattr(module, '__doc__', None))
