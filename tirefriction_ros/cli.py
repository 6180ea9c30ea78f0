"""The `tirefriction` command and its subcommands (simulate, evaluate, accuracy, ...)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tirefriction_ros.core.errors import ConfigError, TireFrictionError
from tirefriction_ros.core.params import CLASSIFIER_METHODS
from tirefriction_ros.resources import (
    campaign_path,
    default_campaign_path,
    find_share,
    share_candidates,
)

#: The scenarios of `tirefriction accuracy` (tools/accuracy.py), without importing it.
ACCURACY_SCENARIOS = ('paper', 'all_wheel_reference', 'all_wheel_torque', 'observer_only',
                      'traction_fwd', 'surface_change')
#: The further vehicles of `tirefriction accuracy`: config/campaign_NAME.yaml.
ACCURACY_VEHICLES = ('suv', 'compact')

if TYPE_CHECKING:
    from collections.abc import Sequence

    from tirefriction_ros.core.params import EstimatorConfig
    from tirefriction_ros.tools.evaluate import BagResult, FleetEvaluation

def expand_bags(paths: Sequence[Path]) -> list[Path]:
    """Bags named on the command line; a folder of bags stands for every bag under it.

    A folder without ``metadata.yaml`` is searched recursively: each rosbag2
    directory in it (not searched further) and each lone ``.mcap`` file is a
    bag, in sorted path order. A sub-folder that holds ``.mcap`` files and no
    folder is a recording whose writer died before its ``metadata.yaml``: it
    counts as a bag, so that it is reported, not passed over. A folder with
    no bag in it stays as it is, for the reader to refuse.
    """
    out: list[Path] = []
    for path in paths:
        out.extend(_bags_under(path) or [path])
    return out


def _bags_under(path: Path) -> list[Path]:
    if not path.is_dir() or (path / 'metadata.yaml').exists():
        return []
    found: list[Path] = []
    for child in sorted(path.iterdir()):
        if child.is_dir() and ((child / 'metadata.yaml').exists() or _cut_short(child)):
            found.append(child)
        elif child.is_dir():
            found.extend(_bags_under(child))
        elif child.suffix == '.mcap':
            found.append(child)
    return found


def _cut_short(folder: Path) -> bool:
    """A folder of ``.mcap`` files only: a rosbag2 bag whose writer died."""
    children = list(folder.iterdir())
    return any(c.suffix == '.mcap' for c in children) and not any(c.is_dir() for c in children)


def _shipped(relative: str) -> Path:
    """A file shipped in the share directory (or the source tree)."""
    found = find_share(relative)
    if found is None:
        looked = [str(p) for p in share_candidates(relative)]
        msg = f'{relative} is not installed; looked in {looked!r}'
        raise TireFrictionError(msg)
    return found


def _config(params: Path | None) -> EstimatorConfig:
    from tirefriction_ros.core.paramfile import load_config

    return load_config(params)


def _with_method(config: EstimatorConfig, method: str | None) -> EstimatorConfig:
    """The config with ``--method`` as its ``classifier.method``, when given."""
    if method is None:
        return config
    import dataclasses

    return config.replace(classifier=dataclasses.replace(config.classifier, method=method))


def _labels(path: Path | None) -> dict[str, dict[str, Any]] | None:
    if path is None:
        return None
    from tirefriction_ros.tools.simulate import read_labels

    return read_labels(path)


def _write_json(path: Path, document: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2, allow_nan=False, default=_jsonable) + '\n')


def _jsonable(value: Any) -> Any:
    if isinstance(value, tuple):
        return list(value)
    msg = f'cannot write {type(value).__name__} to JSON'
    raise TypeError(msg)


def _clean(document: Any) -> Any:
    """Replace NaN and inf by None, so the JSON is standard."""
    if isinstance(document, dict):
        return {k: _clean(v) for k, v in document.items()}
    if isinstance(document, (list, tuple)):
        return [_clean(v) for v in document]
    if isinstance(document, float) and not math.isfinite(document):
        return None
    return document


def cmd_simulate(args: argparse.Namespace) -> int:
    """Write one bag per event of a campaign."""
    from tirefriction_ros.sim.scenario import load_campaign, with_overrides
    from tirefriction_ros.tools.simulate import simulate_campaign, simulate_drive

    campaign = with_overrides(
        load_campaign(args.campaign), args.seed, False if args.no_truth else None
    )
    if args.drive:
        labels = simulate_drive(campaign, args.out, gap_s=args.gap, jobs=args.jobs,
                                quiet=args.quiet, only=args.events)
        print(f'wrote a drive of {len(labels)} brakings, {args.out / campaign.name}, '
              f'and labels.json to {args.out}')
        return 0
    labels = simulate_campaign(campaign, args.out, jobs=args.jobs, quiet=args.quiet,
                               only=args.events)
    print(f'wrote {len(labels)} bags and labels.json to {args.out}')
    return 0


def _evaluate(args: argparse.Namespace, config: EstimatorConfig) -> FleetEvaluation:
    """Evaluate the bags; each bad one gets one line on stderr."""
    from tirefriction_ros.tools.evaluate import default_workers, evaluate_fleet

    fleet = evaluate_fleet(
        expand_bags(args.bags), config, labels=_labels(args.labels), quiet=args.quiet,
        strict=args.strict, wheel_topic=args.wheel_topic, imu_topic=args.imu_topic,
        workers=args.workers or default_workers(), scheduler=args.scheduler,
        carry_rings=args.carry_rings,
    )
    for failure in fleet.failures:
        print(f'tirefriction: {failure.line()}', file=sys.stderr)
    return fleet


def cmd_evaluate(args: argparse.Namespace) -> int:
    """Run the estimator on bags and print the decisions; exit status 1 if a bag was bad."""
    from tirefriction_ros.tools.evaluate import evaluation_document, format_summary, format_table

    config = _with_method(_config(args.params), args.method)
    fleet = _evaluate(args, config)
    if args.strict and fleet.failures:
        return 1
    results = fleet.results
    document = _clean(evaluation_document(results, config, fleet.failures))
    print(format_table(document['events']))
    print(format_summary(document['summary']))
    if args.json is not None:
        _write_json(args.json, document)
        print(f'JSON: {args.json}')
    if args.report is not None:
        from tirefriction_ros.tools.evaluate import write_estimate_bags
        from tirefriction_ros.tools.report import write_report

        for path in write_report(results, config.classifier, args.report):
            print(f'plot: {path}')
        for path in write_estimate_bags(results, args.report):
            print(f'estimates: {path}')
    return 1 if fleet.failures else 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit thresholds from bags, with truth or without; exit status 1 if a bag was bad."""
    import dataclasses

    from tirefriction_ros.tools.calibrate import (
        calibrate,
        calibrate_without_labels,
        format_radius,
        rolling_radius,
        write_calibration,
    )
    config = _with_method(_config(args.params), args.method)
    if args.unlabelled and args.sensitivity:
        msg = '--sensitivity scores the decisions against the truth: not with --unlabelled'
        raise ConfigError(msg)
    if args.unlabelled:
        args.labels = None  # no --labels, and the truth topic is never read
    fleet = _evaluate(args, config)
    if fleet.failures and (args.strict or not fleet.results):
        return 1  # nothing good to calibrate from: each bad bag has had its line
    radius = rolling_radius(fleet.results)
    configured = config.vehicle
    if args.fit_radius:
        if radius.recordings == 0:
            msg = ('--fit-radius: no bag shows the rolling radius (no IMU, or no free-rolling '
                   'reference wheels)')
            raise ConfigError(msg)
        # the estimator again, with the radius the bags show
        config = config.replace(vehicle=dataclasses.replace(
            config.vehicle, wheel_radius_m=round(radius.radius_m, 4)))
        fleet = dataclasses.replace(fleet, results=_evaluate_again(args, config, fleet.results))
    if args.unlabelled:
        calibrated, report = calibrate_without_labels(fleet.results, config)
    else:
        calibrated, report = calibrate(fleet.results, config)
        if args.sensitivity:
            report += '\n' + _sensitivity(args, calibrated, fleet.results)
    report += '\n' + format_radius(radius, configured, fitted=args.fit_radius)
    if fleet.failures:
        skipped = ', '.join(f.bag for f in fleet.failures)
        report += f'\n  skipped, as bad: {skipped}'
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_calibration(args.out, calibrated, report)
    print(report)
    print(f'parameters: {args.out}')
    return 1 if fleet.failures else 0


def _evaluate_again(args: argparse.Namespace, config: EstimatorConfig,
                    good: Sequence[BagResult]) -> list[BagResult]:
    """The bags already found good, in order, evaluated again with ``config``, quietly."""
    from tirefriction_ros.core.errors import EstimationError
    from tirefriction_ros.tools.evaluate import default_workers, evaluate_fleet

    fleet = evaluate_fleet(
        [result.path for result in good], config, labels=_labels(args.labels), quiet=True,
        strict=True, wheel_topic=args.wheel_topic, imu_topic=args.imu_topic,
        workers=args.workers or default_workers(), scheduler=args.scheduler,
        carry_rings=args.carry_rings)
    if fleet.failures:
        raise EstimationError(fleet.failures[0].line())
    return fleet.results


def _sensitivity(args: argparse.Namespace, calibrated: EstimatorConfig,
                 good: Sequence[BagResult]) -> str:
    """`calibrate --sensitivity`: the calibrated decisions with each vehicle parameter off."""
    from tirefriction_ros.tools.calibrate import (
        SENSITIVITY_PARAMETERS,
        format_sensitivity,
        sensitivity,
    )
    from tirefriction_ros.tools.progress import Progress

    bar = None if args.quiet else Progress('sensitivity', 1 + 2 * len(SENSITIVITY_PARAMETERS))
    nominal, rows = sensitivity(lambda config: _evaluate_again(args, config, good), calibrated,
                                advance=None if bar is None else bar.advance)
    return format_sensitivity(nominal, rows)


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Regenerate the paper's numbers from the simulator, beside the paper's."""
    from tirefriction_ros.sim.scenario import load_campaign
    from tirefriction_ros.tools.reproduce import format_rows, reproduce, write_reproduce_report

    campaign = load_campaign(args.campaign or default_campaign_path())
    document, run = reproduce(campaign, _config(args.params), jobs=args.jobs, quiet=args.quiet,
                              repeats=args.repeats)
    document = _clean(document)
    print(format_rows(document['table']))
    if args.json is not None:
        _write_json(args.json, document)
        print(f'JSON: {args.json}')
    if args.report is not None:
        for path in write_reproduce_report(document, run, args.report):
            print(f'plot: {path}')
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    """Every method side by side on the same seeded scenarios."""
    from tirefriction_ros.sim.scenario import load_campaign
    from tirefriction_ros.tools.accuracy import (
        CALIBRATION_SEED,
        DRIVES,
        METHODS,
        SCENARIOS,
        accuracy,
        draw_caption,
        draw_table_rows,
        drive_summary,
        format_table,
        write_accuracy_report,
    )

    campaign = load_campaign(args.campaign or default_campaign_path())
    seeds = [campaign.seed + i for i in range(args.seeds)]
    calibration_seed = (CALIBRATION_SEED if args.calibration_seed is None
                        else args.calibration_seed)
    names = [v for v in (args.vehicle or ACCURACY_VEHICLES) if v != 'none']
    vehicles = {name: load_campaign(campaign_path(name)) for name in dict.fromkeys(names)}
    scenarios = args.scenario or (*SCENARIOS, DRIVES)
    drives = None
    if DRIVES in scenarios:
        drives = load_campaign(args.drives or _shipped('config/campaign_surface_change.yaml'))
    document = _clean(accuracy(
        campaign, _config(args.params), seeds=seeds, scenarios=scenarios,
        methods=args.method or METHODS, jobs=args.jobs, quiet=args.quiet, drives=drives,
        vehicles=vehicles, calibration_seed=calibration_seed,
        drive_seeds=None if drives is None else [drives.seed + i for i in range(args.seeds)],
        calibration_draws=args.calibration_draws,
        **({} if args.unlabelled_campaigns is None
           else {'unlabelled_campaigns': args.unlabelled_campaigns}),
    ))
    print(format_table(document['table']))
    if document.get('traction_table'):
        print()
        print(format_table(document['traction_table']))
    if caption := draw_caption(document):
        print()
        print(caption)
        print(format_table(draw_table_rows(document)))
    if summary := drive_summary(document):
        print(summary)
    if args.json is not None:
        _write_json(args.json, document)
        print(f'JSON: {args.json}')
    if args.report is not None:
        for path in write_accuracy_report(document, args.report):
            print(f'report: {path}')
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the live pipeline on the paper campaign, then evaluate its recording offline."""
    from tirefriction_ros.sim.scenario import load_campaign
    from tirefriction_ros.tools.demo import demo, prepare
    from tirefriction_ros.tools.evaluate import format_summary, format_table
    from tirefriction_ros.tools.report import write_report

    out: Path = args.out
    prepare(out)
    campaign = load_campaign(default_campaign_path())
    config = _config(args.params)
    events = len(campaign.events())
    print(f'live: vehicle_sim_node plays the paper campaign ({events} brakings) at '
          f'{args.rate:g}x real time into tirefriction_pipeline; bag_recorder_node records')
    document, result = demo(out, config, events, args.rate, args.params)
    document = _clean(document)
    _write_json(out / 'evaluation.json', document)
    plots = write_report([result], config.classifier, out / 'report')
    summary = document['summary']
    print()
    print(format_table(document['events']))
    print(format_summary(summary))
    print(f"live decisions equal to the offline evaluation of the recorded bag: "
          f"{summary['live_equals_offline']}/{summary['compared']}")
    print(f'\nbag: {out / "recording"}\nresults: {out / "evaluation.json"}')
    print(f'plots: {", ".join(str(p) for p in plots)}\nlogs: {out / "logs"}')
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Publish a recorded bag's topics with their original timing."""
    from tirefriction_ros.tools.replay import run_replay

    return run_replay(args)


def cmd_reindex(args: argparse.Namespace) -> int:
    """Rebuild the MCAP summary and metadata.yaml of a bag whose writer died."""
    from tirefriction_ros.bagio import reindex

    print('\n'.join(reindex(args.bag).lines()))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Measure the estimator and simulator against real time."""
    from tirefriction_ros.tools.bench import format_bench, run_bench

    document = run_bench(
        repeats=args.repeats, quick=args.quick, live=not args.no_live,
        messages=args.messages, rates_hz=args.rates, layouts=args.layouts,
        tone_ring=args.tone_ring,
    )
    print(format_bench(document))
    if args.json is not None:
        _write_json(args.json, _clean(document))
        print(f'JSON: {args.json}')
    return 0


def _positive(text: str) -> int:
    """A count of at least 1, for ``--workers``."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        msg = f'expected a whole number of at least 1, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return value


def _indices(text: str) -> list[int]:
    """``'0,1,18'`` -> [0, 1, 18], for ``--events``."""
    try:
        return [int(part) for part in text.split(',')]
    except ValueError:
        msg = f'expected event indices like 0,1,18, got {text!r}'
        raise argparse.ArgumentTypeError(msg) from None


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(
        prog='tirefriction',
        description='Estimate the maximum tire-road friction from wheel speeds '
        '(Mueller, Uchanski, Hedrick 2003).',
    )
    sub = parser.add_subparsers(dest='command', required=True, metavar='SUBCOMMAND')

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument('--quiet', action='store_true', help='draw no progress bar')

    def input_topics(p: argparse.ArgumentParser) -> None:
        p.add_argument('--wheel-topic', metavar='TOPIC',
                       help='wheel-speed topic (default: /vehicle/wheel_speeds, else the '
                       'one topic of a mapped wheel-report type)')
        p.add_argument('--imu-topic', metavar='TOPIC',
                       help='IMU topic (default: /vehicle/imu, else the one topic of type '
                       'sensor_msgs/msg/Imu)')

    p = sub.add_parser('simulate', help='write one rosbag2 (MCAP) per braking event')
    p.add_argument('campaign', type=Path, metavar='CAMPAIGN.yaml')
    p.add_argument('--out', type=Path, required=True, metavar='DIR')
    p.add_argument('--seed', type=int, help="override the campaign's seed")
    p.add_argument('--no-truth', action='store_true', help='leave out /vehicle/truth/mu_max')
    p.add_argument('--jobs', type=int, help='processes to use (default: all cores)')
    p.add_argument('--events', type=_indices, metavar='I,J,...',
                   help="only these events, by index in the campaign (default: all); they "
                   "keep their parameters and names")
    p.add_argument('--drive', action='store_true',
                   help='write every event into one bag, one after another, named after '
                   'the campaign')
    p.add_argument('--gap', type=float, default=1.0, metavar='S',
                   help='with --drive: time between one braking and the next, s (default 1)')
    common(p)
    p.set_defaults(func=cmd_simulate)

    for name, helptext in (('evaluate', 'run the estimator on bags'),
                           ('calibrate', "fit the vehicle's thresholds from bags with truth")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument('bags', type=Path, nargs='+', metavar='BAG',
                       help='rosbag2 directory, .mcap file, or a folder of bags')
        p.add_argument('--params', type=Path, metavar='P.yaml', help='ROS 2 parameter file')
        p.add_argument('--labels', type=Path, metavar='labels.json',
                       help='truth for bags without /vehicle/truth/mu_max')
        input_topics(p)
        p.add_argument('--strict', action='store_true',
                       help='stop at the first bad bag (default: skip it, evaluate the rest, '
                       'exit status 1)')
        p.add_argument('--method', choices=CLASSIFIER_METHODS,
                       help="classifier.method: 'paper' is the paper's threshold on k_cut")
        p.add_argument('--workers', type=_positive, metavar='N',
                       help='processes to evaluate the bags on (default: all cores)')
        p.add_argument('--scheduler', metavar='ADDRESS',
                       help='evaluate on the workers of this Dask distributed scheduler, e.g. '
                       'tcp://host:8786 (bag paths as the workers see them; docs/FLEET.md)')
        p.add_argument('--carry-rings', action='store_true',
                       help="the bags are one vehicle's, in order: with "
                       'observer.tone_ring_correction its tone rings learnt from each bag '
                       'carry to the next (one process); without it, each bag starts '
                       'from the rings of observer.tone_ring_state_file if it names a '
                       "file the node wrote (read only), else afresh")
        common(p)
        if name == 'evaluate':
            p.add_argument('--json', type=Path, metavar='OUT')
            p.add_argument('--report', type=Path, metavar='DIR', help='write PNG plots here')
            p.set_defaults(func=cmd_evaluate)
        else:
            p.add_argument('--out', type=Path, required=True, metavar='P.yaml')
            p.add_argument('--unlabelled', action='store_true',
                           help='learn the classes from ordinary brakings on unknown surfaces; '
                           'ignores /vehicle/truth/mu_max')
            p.add_argument('--fit-radius', action='store_true',
                           help='calibrate with the rolling radius the bags\' IMU shows, and '
                           'write it (vehicle.wheel_radius_m)')
            p.add_argument('--sensitivity', action='store_true',
                           help='also report how the decisions move with the vehicle mass, CG '
                           'height, wheel radius and inertia 10%% off (runs the estimator 9 '
                           'times; needs truth)')
            p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser('reproduce', help="regenerate the paper's figures from the simulator")
    p.add_argument('--json', type=Path, metavar='OUT')
    p.add_argument('--report', type=Path, metavar='DIR')
    p.add_argument('--campaign', type=Path, help='campaign (default: the paper campaign)')
    p.add_argument('--repeats', type=int, default=4, metavar='N',
                   help='further campaigns with other seeds, for the spread (default 4)')
    p.add_argument('--params', type=Path, metavar='P.yaml')
    p.add_argument('--jobs', type=int)
    common(p)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser('accuracy', help='every method side by side on the same seeded data')
    p.add_argument('--json', type=Path, metavar='OUT')
    p.add_argument('--report', type=Path, metavar='DIR', help='write the plot and table here')
    p.add_argument('--campaign', type=Path, help='campaign (default: the paper campaign)')
    p.add_argument('--seeds', type=int, default=5, metavar='N',
                   help="test campaigns: the campaign's seed and the N-1 after it (default 5)")
    p.add_argument('--calibration-seed', type=int, metavar='SEED',
                   help='seed of the labelled calibration campaign (default 1; the '
                   'label-free method sees it without its labels)')
    p.add_argument('--calibration-draws', type=int, default=1, metavar='N',
                   help='also calibrate the paper protocol and each further vehicle on the '
                   'N-1 calibration campaigns after that seed, each scored on the same test '
                   'seeds, and report the means over the N draws (default 1: none)')
    p.add_argument('--unlabelled-campaigns', type=int, metavar='N',
                   help='campaigns whose brakings the label-free method learns from, without '
                   'their truth: the calibration campaign and the N-1 after it (default 9)')
    p.add_argument('--scenario', action='append', choices=ACCURACY_SCENARIOS,
                   help='run only this scenario (repeatable; default all); surface_change: '
                   'the fused road belief on dry -> soapy -> dry drives')
    p.add_argument('--drives', type=Path, metavar='CAMPAIGN',
                   help='surface-change campaign (default: config/campaign_surface_change.yaml)')
    p.add_argument('--method', action='append', choices=(*CLASSIFIER_METHODS, 'unlabelled'),
                   help='run only this method (repeatable; default all)')
    p.add_argument('--vehicle', action='append', choices=(*ACCURACY_VEHICLES, 'none'),
                   help='further vehicle under the paper protocol, config/campaign_NAME.yaml '
                   "(repeatable; default all; 'none' for the paper vehicle alone)")
    p.add_argument('--params', type=Path, metavar='P.yaml')
    p.add_argument('--jobs', type=int)
    common(p)
    p.set_defaults(func=cmd_accuracy)

    p = sub.add_parser('replay', help="publish a bag's topics with their original timing")
    p.add_argument('bag', type=Path, metavar='BAG', help='rosbag2 directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1.0)')
    p.add_argument('--mapping', type=Path, metavar='MAP.yaml',
                   help='foreign wheel-speed type mapping (default: the shipped one)')
    p.add_argument('--clock', action='store_true', help='also publish /clock (use_sim_time)')
    input_topics(p)
    common(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser('reindex', help='as `ros2 bag reindex`: rebuild the MCAP summary and '
                       'metadata.yaml of a bag whose writer died')
    p.add_argument('bag', type=Path, metavar='BAG',
                   help='rosbag2 directory with one .mcap file, or a lone .mcap file')
    p.set_defaults(func=cmd_reindex)

    p = sub.add_parser('demo', help='the live pipeline end to end on the embedded campaign')
    p.add_argument('--out', type=Path, default=Path('out/demo'), metavar='DIR')
    p.add_argument('--rate', type=float, default=8.0, help='times real time (default 8)')
    p.add_argument('--params', type=Path, metavar='P.yaml', help='ROS 2 parameter file')
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser('bench', help='performance figures')
    p.add_argument('--json', type=Path, metavar='OUT')
    p.add_argument('--repeats', type=int, default=3, help='runs of each offline figure')
    p.add_argument('--quick', action='store_true',
                   help='a short run: one braking, 100 Hz and 1 kHz, fewer messages')
    p.add_argument('--no-live', action='store_true', help='only the offline figures')
    p.add_argument('--messages', type=int, metavar='N', help='messages per offered rate')
    p.add_argument('--rates', type=float, nargs='+', metavar='HZ', help='offered rates, Hz')
    p.add_argument('--layouts', nargs='+', metavar='NAME',
                   choices=('relay', 'composed', 'separate', 'composed_dds',
                            'composed_uncorrected', 'composed_known_rings'),
                   help='live layouts to measure (default: all but composed_uncorrected and '
                        'composed_known_rings)')
    p.add_argument('--tone-ring', action='store_true',
                   help="what the tone-ring correction costs: also measure evaluate, the "
                        'scaling and the composed pipeline with the measurement refinements '
                        'off (config/uncorrected_params.yaml), side by side, and the shipped '
                        "ones once more with the vehicle's rings known")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; a user's mistake gives one line on stderr and exit status 1."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except TireFrictionError as err:
        print(f'tirefriction: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('tirefriction: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
