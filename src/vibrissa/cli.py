"""Command line: ``vibrissa {analyze,simulate,reproduce,sweep,plot-sweep}``."""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import NoReturn, Sequence

from vibrissa.model.parameters import ADAPTORS
from vibrissa.options import add_solver_arguments, check_cli_args
from vibrissa.scenario import PAPER_MODES, Scenario, read_scenario

#: The top-level ``--help`` text (plain text: argparse shows it as it is).
DESCRIPTION = ("An animal whisker under adaptive lambda-tracking control: normal-form analysis, "
               "simulation, the paper's figures, parameter sweeps and their figures.")
EPILOG = ("Progress goes to stderr (-q: warnings only, -v: debug); results to stdout or files. "
          "'vibrissa COMMAND --help' describes a command; the docs site describes them all.")


class _Parser(argparse.ArgumentParser):
    """argparse with every command-line error as one line on stderr (exit 2), naming the
    flag, instead of the usage followed by the error. A value that starts like a negative
    number (``--gamma -1,2``, ``--k0 -1e-3``, ``--k-max -inf``) is a value, not an unknown
    flag: no flag of the command starts with a digit, ``inf`` or ``nan``."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # argparse's own test, widened to -.5 and -inf / -nan (refused then by the value check)
        self._negative_number_matcher = re.compile(r"^-(\.?\d|inf|nan)", re.IGNORECASE)

    def error(self, message: str) -> NoReturn:
        m = re.match(r"argument (\S+): (.*)", message, re.S)
        if m and m.group(2).startswith(m.group(1).split("/")[0] + " "):
            message = m.group(2)  # the value check already names the flag
        message = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The scenario of --scenario (a JSON file) or of the paper's --mode (default passive),
    with --mode, --adaptor and --plant, where given, applied on top of the file."""
    for flag in ("scenario", "plant"):
        if getattr(args, flag, None) == "":
            raise ValueError(f"--{flag} must not be empty")
    changes: dict[str, object] = {}
    if args.mode is not None:
        changes["ref_amp"], changes["ref_freq"] = PAPER_MODES[args.mode]
    if args.adaptor is not None:
        changes["adaptor"] = args.adaptor
    if getattr(args, "plant", None):
        changes["plant"] = args.plant
    if getattr(args, "scenario", None):
        return read_scenario(args.scenario, "--scenario").replace(**changes)
    return Scenario.paper("passive").replace(**changes)


def _add_case_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mode", choices=sorted(PAPER_MODES), default=None,
                   help="paper mode of operation (default: passive; with --scenario: sets the "
                        "file's reference to the mode's)")
    p.add_argument("--adaptor", choices=ADAPTORS, default=None,
                   help="adaptor law: monotone (3), decay (9), dual (two exponents); default: "
                        "monotone, or the --scenario file's")
    p.add_argument("--scenario", metavar="FILE",
                   help="a scenario JSON file; --mode, --adaptor and --plant, where given, change it")
    p.add_argument("--plant", metavar="NAME",
                   help="the plant: rod (eq. (1), the default), elastic:N (N segments), elastic:N:tip "
                        "(tip-angle output); replaces a --scenario file's plant")


def cmd_analyze(args: argparse.Namespace) -> int:
    from vibrissa._logging import get_logger
    from vibrissa.model.report import analysis_report, format_report, format_sliding, plant_report

    scenario = _scenario_from_args(args)
    if scenario.plant == "rod":
        report = analysis_report(scenario)
        print(json.dumps(report, indent=2) if args.json else format_report(report))
        return 0
    from vibrissa.runtime_build import check_state_size

    # as simulate does: past the integrator's state size the symbolic check takes minutes
    # (elastic:10: > 1 min) for a plant nothing here can integrate
    check_state_size(scenario.plant, scenario.layout)
    if scenario.plant_model.n >= 5:  # elastic:5 ... 7: 12, 18-24 and ~100 s here (docs/plants.md)
        get_logger("vibrissa.cli").info(
            "checking class (2) of %s (%d coordinates): the symbolic check grows steeply with the "
            "coordinates and takes from seconds to minutes here", scenario.plant, scenario.plant_model.n)
    check = scenario.plant_model.check(scenario.plant_values)
    report = plant_report(check, scenario)
    print(json.dumps(report, indent=2) if args.json
          else "\n".join([check.summary()] + format_sliding(report["sliding"])))
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from vibrissa.options import solver_options_from_args
    from vibrissa.provenance import printable
    from vibrissa.simulation import simulate
    from vibrissa.trajectory import SimulationError, SimulationInterrupted, check_save_path

    if args.out is not None:
        try:
            check_save_path(args.out)  # before the run, not after it
        except ValueError as exc:
            raise ValueError(f"--out: {exc}") from None
    scenario = _scenario_from_args(args)
    options = solver_options_from_args(args)
    def save_partial(part) -> None:
        if args.out and part is not None:
            t = float(part.t[-1]) if part.t.size else 0.0
            print(f"wrote the trajectory up to t = {t:.6g} s to {printable(part.save(args.out))}",
                  file=sys.stderr)

    from vibrissa._background import DeferredInterrupt, TerminateAsInterrupt, in_background

    try:
        with TerminateAsInterrupt():  # a SIGTERM stops the run as a Ctrl-C does
            traj = simulate(scenario, options=options)
    except SimulationInterrupted as exc:  # Ctrl-C, SIGTERM: keep what was computed, then exit 130
        save_partial(exc.trajectory)
        raise
    except SimulationError as exc:
        print(f"vibrissa simulate: error: simulation failed ({exc.reason}): {exc}", file=sys.stderr)
        save_partial(exc.trajectory)
        return 1  # a run that stopped with a status, as in every command (2: bad input)
    summary = {
        "t_end": float(traj.t[-1]), "k_final": float(traj.k[-1]), "k_max": float(np.max(traj.k)),
        "max_abs_u": float(np.max(np.abs(traj.u))), "entries": len(traj.entries),
        "exits": len(traj.exits), "decay_starts": len(traj.decay_starts), "stats": traj.stats,
    }
    print(json.dumps(summary, indent=2))
    if args.out is not None:
        # a first Ctrl-C (or SIGTERM) while the finished run is written lets the write end
        with DeferredInterrupt("vibrissa simulate: {what} received; finishing the write of the "
                               "trajectory (press Ctrl-C again to stop at once)") as guard:
            written = in_background(lambda: traj.save(args.out))
        print(f"wrote {printable(written)}", file=sys.stderr)  # stdout holds the summary alone
        if guard.pending:
            raise KeyboardInterrupt
    return 0


def _offscreen_figures() -> None:
    """The command line draws into files only: the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")


def cmd_reproduce(args: argparse.Namespace) -> int:
    from vibrissa.reproduce import reproduce

    from vibrissa._files import output_folder

    out = output_folder(args.out, "--out")  # the flag named in the error, before anything runs
    _offscreen_figures()
    if args.extended:
        reproduce(out, quick=args.quick, extended=True)
    else:
        reproduce(out, quick=args.quick)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from vibrissa.sweeps.cli import run_sweep_command

    return run_sweep_command(args)


def cmd_plot_sweep(args: argparse.Namespace) -> int:
    from vibrissa.sweeps.cli import run_plot_sweep_command

    _offscreen_figures()
    return run_plot_sweep_command(args)


def build_parser() -> argparse.ArgumentParser:
    from vibrissa import __version__

    parser = _Parser(prog="vibrissa", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"vibrissa {__version__}")
    verbosity = parser.add_mutually_exclusive_group()
    verbosity.add_argument("-v", "--verbose", action="count", default=0,
                           help="more log output on stderr (repeatable: -vv)")
    verbosity.add_argument("-q", "--quiet", action="count", default=0, dest="quiet_log",
                           help="less log output on stderr: -q warnings and errors only, -qq errors only")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("analyze", help="normal-form report of a scenario's plant")
    _add_case_arguments(p)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("simulate", help="simulate one scenario")
    _add_case_arguments(p)
    p.add_argument("--out", metavar="FILE", help="save the trajectory: FILE.npz, or FILE.nc (netCDF, CF conventions)")
    add_solver_arguments(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("reproduce", help="reproduce the paper's figures and summary")
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out)")
    p.add_argument("--quick", action="store_true", help="shortened horizons (for tests)")
    p.add_argument("--extended", action="store_true",
                   help="also the elastic vibrissa (elastic:2, elastic:3) next to the rod in the paper's modes, "
                        "monotone and two-exponent adaptors: extra figures and extended.md")
    p.set_defaults(func=cmd_reproduce)

    try:
        from vibrissa.sweeps.cli import add_sweep_parsers
    except ImportError:
        pass
    else:
        add_sweep_parsers(sub, cmd_sweep, cmd_plot_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``vibrissa`` command with ``argv`` (default ``sys.argv[1:]``); returns the
    exit status: 0; 1 for a computation that stopped with a status (a failed simulation,
    an aborted sweep, a failed case of the reproduction; 130 after Ctrl-C); 2 for an
    invalid argument or input, reported in one line on stderr (argparse's own errors exit
    2 through SystemExit)."""
    from vibrissa import _logging, provenance
    from vibrissa.runtime_build import CompilerError
    from vibrissa.trajectory import SimulationError

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    _logging.configure(args.verbose - args.quiet_log)
    try:
        check_cli_args(args)  # every flag's value, before anything runs
        with provenance.recording_command(argv):
            code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return code
    except BrokenPipeError:
        return _broken_pipe()
    except (ValueError, TypeError, OSError, CompilerError) as exc:  # CompilerError: no usable C compiler
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"vibrissa {args.command}: error: {text}", file=sys.stderr)
        return 2
    except SimulationError as exc:  # a run that stopped: a status, not bad input
        print(f"vibrissa {args.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def _broken_pipe() -> int:
    """The reader of stdout went away (``vibrissa analyze | head -1``): stop quietly, like
    other Unix tools. stdout is pointed at /dev/null so that the interpreter's final flush
    does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is not a real file (a test's capture)
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
