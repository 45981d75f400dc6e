"""Command-line conventions shared by the two runners (``scenario`` headless and ``stack``).

ROS-free. Exit codes (``docs/scenarios.md``):

====  ===========================================================================
0     the run completed
1     an internal error (a bug: please report it with the output)
2     a user error: a bad option, file, key or value (one line on stderr, no traceback)
3     the run diverged (``summary.json`` says when and why)
4     the lockstep stack aborted: the nodes stopped answering (command timeouts)
5     a node process of the stack died
130   interrupted (Ctrl-C, SIGTERM)
====  ===========================================================================

Outputs go to ``out/<scenario>-<controller>`` unless ``--out`` is given; before a run the
previous outputs there (``trajectory.csv``, ``summary.json``, ``params.yaml``,
``scenario.yaml``, ``*.png``) are
removed, and at the end the run says where it wrote and prints its summary metrics.
Parameter overrides use the ROS habit after the runner's own arguments:
``--ros-args -p NAME:=VALUE`` (or ``--param``), validated like the parameter file.
"""

import argparse
import glob
import json
import math
import os
import sys

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USER = 2
EXIT_DIVERGED = 3
EXIT_ABORTED = 4
EXIT_NODE_DIED = 5
EXIT_INTERRUPTED = 130

OUTPUT_FILES = ('trajectory.csv', 'summary.json', 'params.yaml', 'scenario.yaml')
SUMMARY_KEYS = ('scenario', 'controller', 'seed', 'duration_simulated', 'diverged',
                'diverged_at', 'rms_position_error', 'max_position_error',
                'final_x_axis_error_deg', 'final_attitude_error_deg', 'min_thrust', 'max_thrust',
                'real_time_factor')


class UserError(ValueError):
    """A mistake of the user (option, file, value): reported in one line, exit code 2."""


class Parser(argparse.ArgumentParser):
    """``argparse`` that reports a bad option in one line (``prog: error: ...``), exit 2."""

    def error(self, message):
        """One line on stderr, exit code 2 (no usage block)."""
        print(f'{self.prog}: error: {message} (see --help)', file=sys.stderr)
        raise SystemExit(EXIT_USER)


def positive_seconds(text):
    """Argparse type: a finite number > 0 [s]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}')
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'must be a finite number of seconds > 0, got {text}')
    return value


def integer_in(low, high, name):
    """Argparse type: an integer in ``[low, high]`` (``name``: how argparse calls it)."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected an integer >= {low}, got {text!r}')
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'must be in [{low}, {high}], got {text}')
        return value
    parse.__name__ = name
    return parse


#: Argparse type: an integer seed in [0, 2^31 - 1].
seed = integer_in(0, 2 ** 31 - 1, 'seed')


BRIDGE_PROFILES = ('attitude_thrust', 'rates_thrust', 'actuator_controls')


def add_run_arguments(ap, scenario_default=None, actuation=None, actuation_help='',
                      tune_help='tune in config/autopilot.yaml (hinged: the hinged vehicle '
                                'gains and companion shaping; stock: PX4 defaults)'):
    """Add the run arguments both runners share (``scenario`` headless and ``stack``).

    ``--scenario`` (required unless ``scenario_default``), ``--controller``, ``--duration``,
    ``--seed``, ``--ideal``, ``--config``, ``--out``, ``--no-plots``; with ``actuation`` (the
    runner's name of the way through the bridge: ``autopilot`` or ``mavlink``) also
    ``--actuation direct|<actuation>``, ``--profile`` (the bridge output profile) and
    ``--tune``.
    """
    ap.add_argument('--scenario', required=scenario_default is None, default=scenario_default,
                    help='name in config/scenarios or a path')
    ap.add_argument('--controller', default=None, choices=('singularity_free', 'baseline'),
                    help='default: nodes.controller of the configuration')
    ap.add_argument('--duration', type=positive_seconds, default=None,
                    help="simulated time [s] (default: the scenario's)")
    ap.add_argument('--seed', type=seed, default=0)
    ap.add_argument('--ideal', action='store_true',
                    help='no noise, delays, disturbance or rotor lag')
    ap.add_argument('--config', default=None,
                    help='a (partial) parameter file merged over config/paduav.yaml')
    ap.add_argument('--out', default=None,
                    help='output directory (default: out/<scenario>-<controller>)')
    ap.add_argument('--no-plots', action='store_true')
    if actuation:
        ap.add_argument('--actuation', default='direct', choices=('direct', actuation),
                        help=actuation_help)
        ap.add_argument('--profile', default='attitude_thrust', choices=BRIDGE_PROFILES,
                        help=f'bridge output profile (with --actuation {actuation})')
        ap.add_argument('--tune', default='hinged', help=tune_help)


def split_ros_args(argv):
    """Split ``argv`` at ``--ros-args``: (own arguments, ``-p`` overrides, other ROS args).

    The overrides are the texts ``NAME:=VALUE`` of ``-p`` / ``--param``; ``--params-file F``
    is returned among them as ``('file', F)``; anything else after ``--ros-args`` (``-r``
    remaps, ``--log-level``...) is passed through to the nodes.
    """
    argv = list(argv)
    if '--ros-args' not in argv:
        return argv, [], []
    i = argv.index('--ros-args')
    own, rest = argv[:i], argv[i + 1:]
    overrides, other = [], []
    k = 0
    while k < len(rest):
        arg = rest[k]
        if arg in ('-p', '--param', '--params-file'):
            if k + 1 >= len(rest):
                raise UserError(f'--ros-args {arg}: expected a value after it')
            overrides.append(('file', rest[k + 1]) if arg == '--params-file'
                             else ('param', rest[k + 1]))
            k += 2
            continue
        if arg == '--ros-args':
            k += 1
            continue
        if arg == '--':
            k += 1
            continue
        other.append(arg)
        k += 1
    return own, overrides, other


def default_out_dir(scenario_name, controller):
    """``out/<scenario>-<controller>`` (relative to the working directory)."""
    return os.path.join('out', f'{scenario_name}-{controller}')


def prepare_out_dir(path):
    """Create ``path`` and remove the outputs of a previous run in it; returns its abspath.

    Raises
    ------
    UserError
        When ``path`` is an existing file or cannot be created.
    """
    path = os.path.abspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise UserError(f'--out {path}: exists and is not a directory')
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise UserError(f'--out {path}: cannot create it: {exc.strerror or exc}') from exc
    stale = [os.path.join(path, f) for f in OUTPUT_FILES] + glob.glob(os.path.join(path,
                                                                                    '*.png'))
    for file in stale:
        if os.path.isfile(file):
            try:
                os.remove(file)
            except OSError as exc:
                raise UserError(f'--out {path}: cannot remove the old {os.path.basename(file)}'
                                f': {exc.strerror or exc}') from exc
    return path


def summary_metrics(summary):
    """The summary's headline metrics as a dict (the keys of :data:`SUMMARY_KEYS`)."""
    return {k: summary.get(k) for k in SUMMARY_KEYS}


def report(out_dir, summary, stream=None, prefix=''):
    """Print where the run wrote and its headline metrics (one JSON line)."""
    stream = stream or sys.stdout
    print(f'{prefix}wrote {out_dir}', file=stream)
    print(prefix + json.dumps(summary_metrics(summary), default=str), file=stream, flush=True)


def exit_code_of(summary):
    """3 when ``summary`` says the run diverged, 4 when it was aborted, else 0."""
    if summary.get('aborted'):
        return EXIT_ABORTED
    return EXIT_DIVERGED if summary.get('diverged') else EXIT_OK


def read_summary(out_dir):
    """``summary.json`` of ``out_dir`` as a dict, or None."""
    try:
        with open(os.path.join(out_dir, 'summary.json'), 'r', encoding='utf-8') as stream:
            return json.load(stream)
    except (OSError, ValueError):
        return None
