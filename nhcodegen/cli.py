"""The ``nhcodegen`` command line: derive, simulate (and more as the project grows).

Errors the user can fix end with one line on stderr naming what is wrong, and exit status 2; a
sampled-data run that diverged is written, and exits with status 1.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from nhcodegen.errors import Interrupted, NhcodegenError


def cmd_derive(args: argparse.Namespace) -> int:
    """`nhcodegen derive`: derive the robots of ``args.derive_dir`` into ``args.out``; prints p and theta per robot. Returns 0."""
    from nhcodegen.commands.output_files import not_a_file
    from nhcodegen.pipeline import derive_all

    t0 = time.perf_counter()
    not_a_file(args.out, "derive --out")  # before the derivation, not after it
    if args.urdf is not None:
        results = _derive_urdf(args)
    else:
        for opt in ("name", "unknown", "controllers", "passive", "wheel_radius"):
            if getattr(args, opt):
                raise NhcodegenError(f"derive: --{opt.replace('_', '-')} goes with --urdf FILE")
        results = derive_all(Path(args.derive_dir), Path(args.out), args.robots or None, if_stale=args.if_stale,
                             config=args.config)
    if args.if_stale and not results:
        print(f"{args.out}/ is up to date (its digests match {args.derive_dir}/ and the toolchain)")
    for res in results:
        D = res.derivation
        if D is None:
            print(f"{res.spec.robot}: {len(res.files)} files in {Path(args.out) / res.spec.robot}")
            continue
        p = ", ".join(f"{k} = {v}" for k, v in D.p.items())
        th = ", ".join(f"{k} = {v}" for k, v in D.theta.items()) or "none"
        ctl = f" (controller {res.design.controller.name})" if res.design is not None else ""
        print(f"{res.spec.robot}: {len(res.files)} files in {Path(args.out) / res.spec.robot}{ctl}")
        if not args.quiet:
            print(f"  p:     {p}")
            print(f"  theta: {th}")
    if not args.quiet:
        print(f"derived {len(results)} robot(s) in {time.perf_counter() - t0:.2f} s")
    return 0


def _derive_urdf(args: argparse.Namespace) -> list:
    """`nhcodegen derive --urdf FILE`: the robot of a URDF file with the library's controllers; prints the
    front end's notes (merged links, axes taken as horizontal) before the usual lines."""
    from nhcodegen.pipeline import derive_urdf

    if args.robots:
        raise NhcodegenError(f"derive: --urdf derives one file; drop the robot name(s) {' '.join(args.robots)}")
    if args.if_stale:
        raise NhcodegenError("derive: --if-stale goes with derive/*.py descriptions, not with --urdf")
    radii: dict[str, float] = {}
    for item in args.wheel_radius:
        joint, eq, value = item.partition("=")
        try:
            radii[joint.strip()] = float(value)
        except ValueError:
            raise NhcodegenError(f"derive: --wheel-radius takes JOINT=R (R in m), got {item!r}") from None
        if not eq or not joint.strip():
            raise NhcodegenError(f"derive: --wheel-radius takes JOINT=R (R in m), got {item!r}")

    def names(text):
        return [n.strip() for n in text.split(",") if n.strip()] if text else None

    results, notes = derive_urdf(Path(args.urdf), Path(args.out), name=args.name, unknown=names(args.unknown),
                                 controllers=names(args.controllers), passive=names(args.passive),
                                 wheel_radius=radii, config=args.config)
    if not args.quiet:
        for note in notes:
            print(f"{Path(args.urdf).name}: {note}")
    return results


def cmd_list(args: argparse.Namespace) -> int:
    """`nhcodegen list`: print the available robots (controllers, parameters) and shipped scenarios. Returns 0."""
    from nhcodegen.commands.list_command import listing

    print(listing())
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """`nhcodegen simulate`: a plan-then-track scenario goes to nhcodegen.commands.plan_command, any other
    to nhcodegen.commands.simulate_command. Returns the exit status."""
    from nhcodegen.runtime.planner.plan_scenario import is_plan_scenario

    if is_plan_scenario(args.scenario):
        from nhcodegen.commands.plan_command import plan_track_command

        return plan_track_command(args)
    from nhcodegen.commands.simulate_command import simulate_command

    return simulate_command(args)


def cmd_identify(args: argparse.Namespace) -> int:
    """`nhcodegen identify`: see nhcodegen.commands.identify_command. Returns the exit status."""
    from nhcodegen.commands.identify_command import identify_command

    return identify_command(args)


def cmd_plan(args: argparse.Namespace) -> int:
    """`nhcodegen plan`: see nhcodegen.commands.plan_command. Returns the exit status."""
    from nhcodegen.commands.plan_command import plan_command

    return plan_command(args)


def cmd_sweep(args: argparse.Namespace) -> int:
    """`nhcodegen sweep`: see nhcodegen.commands.sweep_command. Returns the exit status."""
    from nhcodegen.commands.sweep_command import sweep_command

    return sweep_command(args)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (``nhcodegen: error: ...``, exit 2) instead of usage + error."""

    def error(self, message: str):  # type: ignore[override]
        """Print ``message`` as one line, ``nhcodegen: error: ...``, and exit with status 2."""
        where = f"{self.prog.split(' ', 1)[1]}: " if " " in self.prog else ""
        self.exit(2, f"nhcodegen: error: {where}{message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every ``nhcodegen`` subcommand (each sets ``func``, the command to run)."""
    ap = _Parser(
        prog="nhcodegen",
        description="Verified controller and simulator code for nonholonomic robots (Fukao et al. 2000).",
    )
    from nhcodegen.version import __version__

    ap.add_argument("--version", action="version", version=f"nhcodegen {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    ls = sub.add_parser("list", help="list the generated robots (controllers, parameters) and the shipped scenarios",
                        description="List the generated robots with their controllers and parameters, and the "
                                    "shipped scenarios with their one-line descriptions.")
    ls.set_defaults(func=cmd_list)

    d = sub.add_parser("derive", help="derive robots from derive/*.py and rewrite generated/",
                       description="Run the symbolic pipeline for derive/<robot>.py and write generated/<robot>/.")
    d.add_argument("robots", nargs="*", metavar="ROBOT", help="robots to derive (default: all in --derive-dir)")
    d.add_argument("--derive-dir", default="derive", help="folder of robot descriptions (default: derive)")
    d.add_argument("--out", default="generated", help="output folder (default: generated)")
    d.add_argument("-q", "--quiet", action="store_true", help="print one line per robot")
    d.add_argument("--config", action="append", default=[], metavar="BACKEND.KEY=VALUE",
                   help="a code generator option, e.g. c.real=float, c.hoist_parameters=false, python.hoist_parameters=false "
                        "(repeatable; after the description's own `codegen` table)")
    d.add_argument("--if-stale", action="store_true",
                   help="skip robots whose generated files carry the digest of their description and this toolchain")
    d.add_argument("--urdf", default=None, metavar="FILE",
                   help="derive the wheeled robot of a URDF file instead of derive/*.py (plain URDF: run xacro first)")
    d.add_argument("--name", default=None, help="with --urdf: the robot's name (default: the file's <robot name>)")
    d.add_argument("--unknown", default=None, metavar="NAME,...",
                   help="with --urdf: the parameters unknown to the controller (default: every mass, centre of "
                        "mass and inertia; the geometry known)")
    d.add_argument("--controllers", default=None, metavar="NAME,...",
                   help="with --urdf: controllers from the library: paper, kanayama, curved, scheduled, samson "
                        "(the first is the default module)")
    d.add_argument("--passive", default=None, metavar="JOINT,...",
                   help="with --urdf: joints merged at zero angle as passive casters (frictionless supports)")
    d.add_argument("--wheel-radius", action="append", default=[], metavar="JOINT=R",
                   help="with --urdf: a wheel's radius in m where its link has no cylinder or sphere collision "
                        "(repeatable)")
    d.set_defaults(func=cmd_derive)

    s = sub.add_parser("simulate", help="run a scenario and write trajectory, metrics and figures",
                       description="Simulate a scenario (a shipped name such as fukao2000, or a TOML path).")
    s.add_argument("scenario", help="shipped scenario name or path to a TOML file")
    s.add_argument("--backend", choices=("python", "c"), default="c", help="generated code to run (default: c)")
    s.add_argument("--method", choices=("rk4", "solve_ivp"), default="rk4", help="integrator (default: rk4)")
    s.add_argument("--t-end", type=float, default=None, help="horizon in s (default: the scenario's)")
    s.add_argument("--dt", type=float, default=None, help="RK4 step in s (default: the scenario's)")
    s.add_argument("--sample", type=float, default=None, help="output interval in s (default: 0.01; a [control] run "
                   "writes one row per control period)")
    s.add_argument("--out", default=None, help="output folder (default: results/<scenario name>)")
    s.add_argument("--no-figures", action="store_true", help="skip the figures")
    s.add_argument("--animate", action="store_true",
                   help="also write animation.gif (and .mp4 where ffmpeg exists) of the robot following the reference")
    s.add_argument("--compare", action="store_true",
                   help="also run the controller with exact and with wrong parameters, adaptation off")
    s.set_defaults(func=cmd_simulate)

    i = sub.add_parser("identify", help="identify p (eq. 8) from a logged run by least squares",
                       description="Least squares on the regressor: ROBOT's p from LOG.csv (columns t, the plant "
                                   "state q then nu, and the torques held from each sample to the next).")
    i.add_argument("robot", help="generated robot module")
    i.add_argument("log", nargs="?", default=None, help="CSV log: t, PLANT_STATE_NAMES, TAU_NAMES")
    i.add_argument("--out", default=None, help="output folder (default: results/<robot>_identified)")
    i.add_argument("--cutoff", type=float, default=None, metavar="HZ",
                   help="zero-phase low-pass of q, nu and tau at HZ before differencing (noisy logs; default: none)")
    i.add_argument("--torque", choices=("held", "sampled"), default="held",
                   help="held: each torque acts until the next sample (default); sampled: samples of a continuous "
                        "torque, e.g. simulate's trajectory.csv (the interval's mean)")
    i.add_argument("--no-figures", action="store_true", help="skip identified.png")
    i.add_argument("--design-excitation", action="store_true",
                   help="instead of fitting, propose a multi-sine run minimizing cond(Y) and write DIR/excitation.toml")
    i.add_argument("--tau-max", type=float, default=None, help="torque limit for --design-excitation")
    i.add_argument("--t-end", type=float, default=40.0, help="length of the designed run in s (default: 40)")
    i.add_argument("--candidates", type=int, default=8, help="multi-sines tried by --design-excitation (default: 8)")
    i.add_argument("--dt", type=float, default=None, metavar="S",
                   help="step of the designed run in s (default: 0.002; smaller for a stiff closed loop)")
    i.set_defaults(func=cmd_identify)

    p = sub.add_parser("plan", help="plan paths with the classic and the new potentials (Ge & Cui 2000)",
                       description="Descend the potential field of a planning scenario (gnron_circle, gnron_wall, "
                                   "plan_track or a TOML path); write path CSVs, outcome.json and field.png.")
    p.add_argument("scenario", help="shipped planning scenario or path to a TOML file")
    p.add_argument("--backend", choices=("python", "c"), default="c", help="generated potentials to use (default: c)")
    p.add_argument("--out", default=None, help="output folder (default: results/<scenario name>)")
    p.add_argument("--no-figures", action="store_true", help="skip the figure")
    p.add_argument("--animate", action="store_true", help="also write planning.gif: the paths growing over the field")
    p.set_defaults(func=cmd_plan)

    w = sub.add_parser("sweep", help="Monte-Carlo sweep over the true robot's parameters",
                       description="Draw the true physical parameters (the scenario's [sweep] section, default "
                                   "+-30 %), run the closed loop for each, write sweep.csv and summary.json. "
                                   "A killed sweep is completed by the same command with --resume.")
    w.add_argument("scenario", help="shipped scenario name or path to a TOML file")
    w.add_argument("--samples", type=int, required=True, help="number of draws")
    w.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's, else 0)")
    w.add_argument("--workers", type=int, default=2, help="local worker processes (default: 2; 1 runs in-process)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a dask.distributed cluster, e.g. tcp://127.0.0.1:8786")
    w.add_argument("--chunk", type=int, default=32,
                   help="runs per task (default: 32; any count works, a multiple of the batch loop's lanes, "
                        "8 in double, fills every block; results agree across counts to about 1e-12, as the "
                        "lanes' vector sin and cos do with libm's)")
    w.add_argument("--connect-timeout", type=float, default=10.0, metavar="SECONDS",
                   help="how long to wait for the --scheduler and its first worker (default: 10)")
    w.add_argument("--out", default=None, help="output folder (default: results/<scenario name>_sweep); while the "
                                               "sweep runs, rows appear in <out>.partial/sweep.csv as chunks finish")
    w.add_argument("--resume", action="store_true",
                   help="complete an interrupted sweep (same options and --out) without recomputing finished chunks")
    w.set_defaults(func=cmd_sweep)
    return ap


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """A warning as the command prints it: one line, no source location (it is the user's input at fault)."""
    text = str(message)
    return f"nhcodegen: warning: {text.removeprefix('nhcodegen: ')}\n"


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default: sys.argv); an NhcodegenError becomes one line on stderr and
    exit status 2, a warning one line too. Returns the exit status."""
    import warnings

    warnings.formatwarning = _one_line_warning
    ap = build_parser()
    args = ap.parse_args(argv)
    previous = _on_sigterm()
    try:
        return int(args.func(args) or 0)
    except _Terminated:  # kill (SIGTERM): the staging folders cleaned up as for Ctrl-C, status 128 + 15
        print("nhcodegen: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:  # `nhcodegen ... | head`: the reader left; say nothing more
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:  # Ctrl-C: one line, the conventional status 130 (a sweep says what it kept)
        print("nhcodegen: interrupted", file=sys.stderr)
        return 130
    except Interrupted as exc:
        print(f"nhcodegen: {exc}", file=sys.stderr)
        return 130
    except NhcodegenError as exc:
        msg = str(exc).strip().splitlines()
        print(f"nhcodegen: error: {msg[0] if msg else exc.__class__.__name__}", file=sys.stderr)
        for line in msg[1:]:
            print(f"  {line}", file=sys.stderr)
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that every ``finally`` runs (staging folders removed)."""


def _on_sigterm():
    """SIGTERM raises _Terminated (in the main thread only); returns the handler it replaced, or None."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    pid = os.getpid()

    def handler(signum, frame):
        if os.getpid() != pid:  # a forked worker (a sweep's pool): die as the default handler does
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)
            return
        raise _Terminated()

    return signal.signal(signal.SIGTERM, handler)


if __name__ == "__main__":
    sys.exit(main())
