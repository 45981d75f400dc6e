"""Campaign runs: a spec expanded into keyed runs, their execution, the resume journal.

Backends: in process, a process pool or a Dask cluster.

Run ``i`` of a group is fully determined by its row (:func:`expand_runs`); each finished run
is appended to ``journal.jsonl`` under its key (:func:`run_all`), so a second invocation
skips it. :func:`execute` is the worker function of every backend.
"""

import hashlib
import json
import os
import time
import zlib

import numpy as np

from paduav_control.core.params import load_tree, params_from_tree
from paduav_control.core.schema import ConfigError

from . import scenario as scenario_mod
from .campaign_metrics import metrics_from_run
from .campaign_spec import _unknown, apply_values, draw, resolve_run, SpecError, valid_paths

# Bump when metrics_from_run (or a metric's definition) changes: it is part of every run key.
METRICS_VERSION = 1
# Simulator sources that decide a run (campaign*.py, plots*.py and the ROS node do not; the
# compiled kernel _physics.c gives the bits of dynamics.py + integrator.py, a tested identity,
# and is not installed).
SIM_SOURCES = ('__init__.py', 'dynamics.py', 'integrator.py', 'world.py', 'plant_truth.py',
               'feedback_delays.py', 'scenario.py')


def code_fingerprint():
    """SHA-256 of the sources a run depends on: the control core and the simulator.

    Every ``.py`` of ``paduav_control.core`` and :data:`SIM_SOURCES` of ``paduav_sim``, plus
    :data:`METRICS_VERSION`; part of every run key, so a changed controller or plant never
    reuses a journal entry.
    """
    import paduav_control.core as core
    h = hashlib.sha256(f'metrics {METRICS_VERSION}'.encode())
    for folder, names in ((os.path.dirname(core.__file__), None),
                          (os.path.dirname(scenario_mod.__file__), SIM_SOURCES)):
        for name in sorted(os.listdir(folder)):
            if name.endswith('.py') and names is None or names and name in names:
                with open(os.path.join(folder, name), 'rb') as stream:
                    h.update(name.encode() + b'\0' + stream.read() + b'\0')
    return h.hexdigest()


def _canonical(x):
    return json.dumps(x, sort_keys=True, separators=(',', ':'), allow_nan=True)


def expand_runs(spec_path, groups, config_path=None, scenario_dir=None, runs_limit=None):
    """Every run of the spec, in table order: dicts with the drawn values and the inputs.

    Each run: ``group``, ``index``, ``seed`` (simulation), ``controller``, ``values``
    (path -> float or list), ``scenario`` (the mapping as written with the values set),
    ``source`` (its file), ``params`` (the parameter tree: ``config/paduav.yaml`` with the
    partial ``config_path`` merged, validated), ``metrics`` (settings), ``key`` (SHA-256 of all
    of it and the code). Every run is resolved here as a worker will resolve it.

    Raises
    ------
    SpecError
        For a scenario or parameter file that does not load, a path that does not exist, or
        a drawn value the scenario schema refuses (naming the run and its values).
    """
    try:
        tree = load_tree(config_path)
        params = params_from_tree(tree)
    except ConfigError as exc:
        raise SpecError(f'{spec_path}: --config: {exc}') from exc
    code = code_fingerprint()
    out = []
    for g in groups:
        where = f'{spec_path}: groups ({g["name"]})'
        try:
            doc = scenario_mod.load_scenario(g['scenario'], scenario_dir)
            if g['duration'] is not None:
                doc['duration'] = g['duration']
            base = scenario_mod.resolve(doc, params=params)
        except ConfigError as exc:
            raise SpecError(f'{where}.scenario: {exc}') from exc
        defaults = valid_paths(base, doc)
        for p in g['parameters']:
            if p not in defaults or defaults[p] is None:
                raise _unknown(spec_path, f'groups ({g["name"]}).parameters.', p,
                               sorted(k for k, v in defaults.items() if v is not None))
        if base.duration < g['metrics']['final_window']:
            raise SpecError(f'{where}.metrics.final_window: longer than the duration '
                            f'{base.duration:g} s')
        # plant paths last: their default (scale) is the controller's model of this run
        order = sorted(g['parameters'], key=lambda p: p.startswith('plant.'))
        n = g['runs'] if runs_limit is None else min(g['runs'], runs_limit)
        for i in range(n):
            values, run_defaults = {}, defaults
            run = {'group': g['name'], 'index': i, 'seed': g['seed'] + i,
                   'scenario_name': g['scenario'], 'controller': g['controller'],
                   'source': doc.path, 'params': tree, 'metrics': g['metrics']}
            try:
                for p in order:
                    if p.startswith('plant.') and run_defaults is defaults and values:
                        run_defaults = valid_paths(resolve_run(
                            dict(run, scenario=apply_values(doc, values))), doc)
                    rng = np.random.default_rng(np.random.SeedSequence(
                        [g['seed'], i, zlib.crc32(p.encode())]))
                    try:
                        values[p] = draw(g['parameters'][p], run_defaults[p], rng)
                    except ValueError as exc:
                        raise SpecError(f'{where}.parameters.{p}: {exc}') from exc
                run['values'] = {p: values[p] for p in g['parameters']}
                run['scenario'] = apply_values(doc, values)
                resolve_run(run)
            except ConfigError as exc:
                raise SpecError(f'{where}, run {i}: the drawn values {values} are '
                                f'refused: {exc}') from exc
            run['key'] = hashlib.sha256(_canonical(
                [run['scenario'], tree, run['controller'], run['seed'], run['metrics'],
                 code]).encode()).hexdigest()
            out.append(run)
    return out


def execute(run):
    """Run one campaign run in this process; returns ``{'key', 'metrics', 'error'}``.

    The worker function of every backend (in-process, process pool, Dask): the run dict holds
    every input (no file is read), so a worker on another machine needs only the packages.
    """
    try:
        scn = resolve_run(run)
        summary, table = scenario_mod.run(scn, run['controller'], seed=run['seed'])
        dt = 1.0 / float(scn.params.raw['sim']['control_rate_hz'])
        metrics = metrics_from_run(summary, table, run['metrics'],
                                   float(scn.plant.vehicle.torque_max[1]), dt)
        return {'key': run['key'], 'metrics': metrics, 'error': ''}
    except Exception as exc:  # noqa: BLE001 - recorded in the row, retried on resume
        return {'key': run['key'], 'metrics': {}, 'error': f'{type(exc).__name__}: {exc}'}


def _run_local(pending, workers, on_result):
    if workers == 1:
        for run in pending:
            on_result(execute(run))
        return
    import concurrent.futures as cf
    import multiprocessing
    ctx = multiprocessing.get_context('forkserver')
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(execute, run) for run in pending]
        try:
            for fut in cf.as_completed(futures):
                on_result(fut.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _run_dask(pending, address, on_result):
    try:
        from dask.distributed import as_completed, Client
    except ImportError as exc:
        raise SpecError('--scheduler needs dask.distributed (pip install distributed; pinned in '
                        'requirements/python.txt)') from exc
    with Client(address, timeout='30s') as client:
        futures = [client.submit(execute, run, key=f'campaign-{run["key"]}', pure=False)
                   for run in pending]
        for fut in as_completed(futures):
            on_result(fut.result())


def run_all(runs, out_dir, workers=1, scheduler=None, progress=True):
    """Execute the runs not yet in ``out_dir/journal.jsonl``; returns ``(results, stats)``.

    ``results``: key -> journal entry for every run of ``runs`` that has finished (now or in
    an earlier invocation). Each finished run is appended to the journal at once, so an
    interrupted campaign resumes where it stopped.
    """
    from tqdm import tqdm
    os.makedirs(out_dir, exist_ok=True)
    journal = os.path.join(out_dir, 'journal.jsonl')
    done = read_journal(journal)
    wanted = {r['key'] for r in runs}
    results = {k: v for k, v in done.items() if k in wanted}
    pending = [r for r in runs if r['key'] not in results]
    errors = []
    first = []      # wall time of each result [s from the start]
    t0 = time.perf_counter()
    bar = tqdm(total=len(runs), initial=len(runs) - len(pending), unit='run',
               disable=not progress, dynamic_ncols=True, desc='campaign')
    torn = False
    if os.path.isfile(journal) and os.path.getsize(journal):
        with open(journal, 'rb') as stream:
            stream.seek(-1, os.SEEK_END)
            torn = stream.read(1) != b'\n'
    with open(journal, 'a', encoding='utf-8') as stream:
        if torn:        # an interrupted write: end that line so the next entry parses
            stream.write('\n')

        def on_result(res):
            first.append(time.perf_counter() - t0)
            if res['error']:
                errors.append(res)
            else:
                stream.write(_canonical(res) + '\n')
                stream.flush()
                results[res['key']] = res
            bar.update(1)

        try:
            if pending and scheduler:
                _run_dask(pending, scheduler, on_result)
            elif pending:
                _run_local(pending, workers, on_result)
        finally:
            bar.close()
    elapsed = time.perf_counter() - t0
    stats = {'executed': len(pending), 'skipped': len(runs) - len(pending),
             'failed_to_run': len(errors), 'errors': [e['error'] for e in errors[:5]],
             'elapsed_s': elapsed, 'result_times_s': first,
             'workers': workers if not scheduler else None,
             'scheduler': scheduler,
             'runs_per_minute': 60.0 * len(pending) / elapsed if pending and elapsed > 0
             else None}
    error_keys = {e['key']: e['error'] for e in errors}
    return results, error_keys, stats


def read_journal(path):
    """Entries of a journal (key -> entry); a torn last line is ignored."""
    out = {}
    if not os.path.isfile(path):
        return out
    with open(path, 'r', encoding='utf-8') as stream:
        for line in stream:
            try:
                entry = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(entry, dict) and 'key' in entry and not entry.get('error'):
                out[entry['key']] = entry
    return out
