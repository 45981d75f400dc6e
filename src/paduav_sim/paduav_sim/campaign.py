"""Monte Carlo campaigns: many headless runs of scenarios under drawn parameters, scored.

Usage::

    campaign SPEC [--out DIR] [--workers N | --scheduler ADDRESS] [--format csv|parquet]
             [--runs N] [--groups A,B] [--fresh] [--no-plots] [--no-progress]

``SPEC`` is a name in ``config/campaigns/`` (or a path to a YAML file). The format, every
key and the metrics are documented in ``docs/campaigns.md``; in short::

    campaign: stressed              # name (default: the file's stem)
    interval: wilson                # 95 % interval of the success rates: wilson | clopper_pearson
    runs: 100                       # per group; run i has the simulation seed `seed + i`
    parameters:                     # dotted path -> value or distribution, drawn per run
      params.delays.position: {scale: {uniform: [1.0, 2.0]}}   # controller model and plant
      plant.vehicle.mass_body: {scale: {uniform: [0.9, 1.1]}}  # plant truth only
      initial.roll_deg: {uniform: [-60, 60]}                   # the scenario mapping
    criteria:                       # metric -> bound; a run passes when it meets all of them
      diverged: false
      final_position_error: {max: 0.1}
    groups:                         # each inherits the keys above and may override them
      - {name: case1, scenario: case1}
      - {name: case2, scenario: case2}

Determinism: run ``i`` of a group is fully determined by its row: the simulation seed
``seed + i`` and the values drawn for it, each from its own generator
``SeedSequence([seed, i, crc32(path)])`` (independent of the other parameters, the worker
count and the order of completion; groups with the same seed get the same draws, a paired
design). The table is sorted by group and run index, so 1 worker, N workers or a Dask cluster
write the same bytes.

Resume: every finished run is appended to ``DIR/journal.jsonl`` under a SHA-256 key of its
full description (the scenario mapping with the drawn values set, the validated parameter
tree, controller, seed, metric settings and a fingerprint of the simulator and control-core
sources). A second invocation skips the runs whose key is in the journal; a changed spec,
parameter file or code gives new keys, so stale results are never reused. Criteria and
targets are applied when the table is written, so changing them re-scores without re-running.

A drawn run becomes a flight the one way every scenario does: :func:`apply_values` sets the
dotted paths in the scenario mapping as written, :func:`paduav_sim.scenario.resolve` validates
it over the campaign's parameter tree (:func:`resolve_run`), :func:`paduav_sim.scenario.run`
flies it (:func:`execute`).

The code, by responsibility: :mod:`paduav_sim.campaign_spec` (the spec, its distributions and
the scenario adapter), :mod:`paduav_sim.campaign_metrics` (the metrics and criteria),
:mod:`paduav_sim.campaign_runs` (expansion into keyed runs, execution, the journal),
:mod:`paduav_sim.campaign_table` (table, summary, intervals) and
:mod:`paduav_sim.campaign_plots` (figures); this module is the command line and re-exports
their public names (``campaign.load_spec``, ``campaign.execute``, ...).
"""

import argparse
import json
import os
import sys

from paduav_control.core.schema import ConfigError

from .campaign_metrics import (  # noqa: F401 - re-exported: the campaign API
    BOOL_METRICS,
    evaluate,
    METRIC_DEFAULTS,
    METRICS,
    metrics_from_run,
    RECOVERY_ATTITUDES,
    recovery_time,
    reference_attitude_error,
)
from .campaign_plots import plot  # noqa: F401 - re-exported
from .campaign_runs import (  # noqa: F401 - re-exported
    code_fingerprint,
    execute,
    expand_runs,
    METRICS_VERSION,
    read_journal,
    run_all,
    SIM_SOURCES,
)
from .campaign_spec import (  # noqa: F401 - re-exported
    _unknown,
    apply_values,
    campaigns_dir,
    CONTROLLERS,
    DIST_KEYS,
    DIST_KINDS,
    draw,
    GROUP_KEYS,
    GROUP_ONLY_KEYS,
    INTERVALS,
    load_spec,
    parse_distribution,
    resolve_run,
    SpecError,
    TOP_KEYS,
    valid_paths,
)
from .campaign_table import (  # noqa: F401 - re-exported
    build_table,
    FORMATS,
    markdown,
    proportion_ci,
    summarize,
    value_columns,
    write_table,
)


def main(argv=None):
    """Entry point of the ``campaign`` executable.

    Exit status: 0 when every run finished (whatever the success rates), 1 when some runs
    raised (recorded in the summary, retried on the next invocation), 2 for a bad spec or
    command line (one line on stderr), 130 when interrupted (finished runs are kept).
    """
    parser = argparse.ArgumentParser(
        prog='campaign', description='Run a Monte Carlo campaign of headless PADUAV scenarios '
        '(spec format: docs/campaigns.md).')
    parser.add_argument('spec', help='name in config/campaigns or a path to a spec YAML')
    parser.add_argument('--out', default=None, help='output directory '
                        '(default: out/campaigns/<campaign>)')
    parser.add_argument('--workers', type=int, default=1, help='local worker processes')
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='run on a Dask cluster (tcp://host:8786) instead of local workers')
    parser.add_argument('--format', choices=FORMATS, default='csv', help='table format')
    parser.add_argument('--runs', type=int, default=None,
                        help='at most this many runs per group (the first ones)')
    parser.add_argument('--groups', default=None, help='comma-separated group names to run')
    parser.add_argument('--config', default=None, help='a partial parameter file merged over '
                        'config/paduav.yaml, as for the scenario runner')
    parser.add_argument('--scenario-dir', default=None)
    parser.add_argument('--fresh', action='store_true', help='discard the journal first')
    parser.add_argument('--no-plots', action='store_true')
    parser.add_argument('--no-progress', action='store_true')
    args = parser.parse_args(argv)
    try:
        if args.workers < 1:
            raise SpecError(f'--workers: must be >= 1, got {args.workers}')
        if args.runs is not None and args.runs < 1:
            raise SpecError(f'--runs: must be >= 1, got {args.runs}')
        spec_path, spec, groups = load_spec(args.spec)
        if args.groups:
            wanted = args.groups.split(',')
            known = [g['name'] for g in groups]
            for name in wanted:
                if name not in known:
                    raise _unknown(spec_path, '--groups ', name, known)
            groups = [g for g in groups if g['name'] in wanted]
        runs = expand_runs(spec_path, groups, args.config, args.scenario_dir, args.runs)
    except (SpecError, ConfigError, OSError) as exc:
        print(f'campaign: error: {exc}', file=sys.stderr)
        return 2
    out_dir = args.out or os.path.join('out', 'campaigns', spec['campaign'])
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        print(f'campaign: error: --out {out_dir}: exists and is not a directory',
              file=sys.stderr)
        return 2
    if args.fresh and os.path.exists(os.path.join(out_dir, 'journal.jsonl')):
        os.remove(os.path.join(out_dir, 'journal.jsonl'))
    interrupted = False
    try:
        results, errors, stats = run_all(runs, out_dir, args.workers, args.scheduler,
                                         progress=not args.no_progress)
    except SpecError as exc:
        print(f'campaign: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        interrupted = True
        results = read_journal(os.path.join(out_dir, 'journal.jsonl'))
        errors, stats = {}, {'interrupted': True}
    df = build_table(runs, results, errors, groups)
    table = write_table(df, out_dir, args.format)
    summary = summarize(spec, groups, df, runs, errors, stats)
    summary.update(spec=spec_path, table=os.path.basename(table))
    if not args.no_plots:
        summary['plots'] = [os.path.relpath(p, out_dir) for p in plot(df, groups, out_dir)]
    with open(os.path.join(out_dir, 'summary.json'), 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2, default=str)
    text = markdown(summary)
    with open(os.path.join(out_dir, 'summary.md'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    print(text, end='')
    rate = stats.get('runs_per_minute')
    print(f'campaign: {stats.get("executed", 0)} runs executed, {stats.get("skipped", 0)} '
          f'already done' + (f', {rate:.1f} runs/min' if rate else '') +
          f'; wrote {out_dir}/{{{os.path.basename(table)}, summary.json, summary.md}}')
    if interrupted:
        return 130
    if errors:
        first = next(iter(errors.values()))
        print(f'campaign: {len(errors)} runs raised (retried on the next invocation); first: '
              f'{first}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
