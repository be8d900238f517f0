"""The ``exarl`` command: train, evaluate, plot, render, envs.

Exit codes: 0 success, 2 bad input (one line, no traceback), 130 interrupted (a checkpoint is
written first), 1 anything else.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from exarl.errors import ExarlError, cut, one_line
from exarl.workflows import WORKFLOWS

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
MAX_MESSAGE = 500
"""An error line longer than this is cut (its culprit comes first)."""


class _Parser(argparse.ArgumentParser):
    """argparse with exarl's bad-input contract: one line ``exarl: error: ...``, exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"exarl: error: {one_line(message, MAX_MESSAGE)} (see '{self.prog} --help')\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="exarl", description="Parallel Augmented Random Search for simulations.")
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser("train", help="train a policy; writes a run directory")
    train.add_argument("config", nargs="?", help="TOML config file (default: the built-in config, a linear policy "
                       "on CartPole-v1)")
    train.add_argument("--env", help="environment id (overrides env.id)")
    train.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config key, e.g. --set agent.noise=0.05 (repeatable)")
    train.add_argument("--iterations", type=int, help="number of iterations (train.iterations)")
    train.add_argument("--seed", type=int, help="seed of the whole run (train.seed)")
    train.add_argument("--out", help="run directory (default: a new one under runs/)")
    train.add_argument("--resume", metavar="RUN_DIR", help="continue RUN_DIR from its last checkpoint")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.add_argument("-n", "--procs", type=int, metavar="P",
                       help="run on P MPI ranks: starts mpiexec itself (see README.md, 'Parallel training with MPI')")
    train.add_argument("--workflow", choices=WORKFLOWS, help="train.workflow")

    evaluate = sub.add_parser("evaluate", help="evaluate a trained policy")
    evaluate.add_argument("policy", help="run directory or policy.npz")
    evaluate.add_argument("--episodes", type=int, default=10)
    evaluate.add_argument("--seed", type=int, default=0)
    evaluate.add_argument("--env", help="evaluate on another env id than the one trained on")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object")
    evaluate.add_argument("--cases", metavar="SET",
                          help="IEEE 39-bus env: per-case table of the policy and the baselines on 'train', "
                               "'unseen' or a CSV file of faults (saved as CSV + markdown in the run directory)")
    evaluate.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="env_set",
                          help="with --cases: override an env argument, e.g. --set hard_limit_s=4 (repeatable)")
    evaluate.add_argument("--paper-rule", action="store_true",
                          help="with --cases: rewards under the paper's Eq. 1 (-M 4 s after clearing, ending the "
                               "episode) whatever -M rule the policy trained with")
    evaluate.add_argument("--no-search", action="store_true",
                          help="with --cases: leave out the best open-loop schedule "
                               "(a search of ~500 episodes per case)")

    plot = sub.add_parser("plot", help="learning curve(s) to PNG; --recovery / --scaling for the IEEE 39-bus figures")
    plot.add_argument("runs", nargs="*", help="run directories (several share one figure)")
    plot.add_argument("--out", help="PNG path (default RUN_DIR/learning_curve.png, or learning_curves.png)")
    plot.add_argument("--band", action="store_true",
                      help="group the runs by config (seed aside): mean and min-max band of the evaluation return")
    plot.add_argument("--recovery", metavar="BUS:SECONDS",
                      help="IEEE 39-bus run: bus voltages after that fault for the policy and the baselines "
                           "(paper Fig. 3b)")
    plot.add_argument("--scaling", metavar="CSV", help="speed-up vs ranks from a CSV (workflow, ranks, speedup, kind)")

    render = sub.add_parser("render", help="episodes of a trained policy as an animated GIF (or a PNG strip of frames)")
    render.add_argument("policy", metavar="RUN", help="run directory or policy.npz")
    render.add_argument("--episodes", type=int, default=1, help="episodes, one after the other (default 1)")
    render.add_argument("--seed", type=int, default=0, help="episode e starts as in exarl evaluate --seed")
    render.add_argument("--out", help="a .gif (animation) or .png (strip of frames); default RUN_DIR/episode.gif")

    sub.add_parser("envs", help="list the environments exarl knows")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    args.argv = argv
    from exarl.launch import must_launch
    from exarl.workflows.comm import WorkerError, launched_size

    in_mpi = args.command == "train" and not must_launch(args.procs) and launched_size() > 1
    speak = not in_mpi or _world_rank() == 0  # only rank 0 prints
    say = _last_words if in_mpi else lambda line: print(line, file=sys.stderr)
    try:
        commands = {"train": cmd_train, "evaluate": cmd_evaluate, "plot": cmd_plot, "render": cmd_render,
                    "envs": cmd_envs}
        code = commands[args.command](args)
    except WorkerError as err:
        say(f"exarl: error: {err}")
        code = EXIT_FAIL
    except ExarlError as err:
        if speak:
            say(f"exarl: error: {one_line(err, MAX_MESSAGE)}")
        code = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        if speak:
            say("exarl: interrupted")
        code = EXIT_INTERRUPTED
    except BaseException:
        if not in_mpi:
            raise
        import traceback

        print(f"exarl: rank {_world_rank()} failed:", file=sys.stderr)
        traceback.print_exc()
        code = EXIT_FAIL
    if in_mpi and code != EXIT_OK:
        sys.stderr.flush()
        if not speak and code == EXIT_BAD_INPUT:
            import time

            time.sleep(5)  # every rank saw the same bad input: let rank 0 report it and abort the job
        from mpi4py import MPI

        MPI.COMM_WORLD.Abort(code)  # never leave the other ranks waiting
    return code


def _last_words(line: str) -> None:
    """An MPI rank's final message: left to ``exarl train -n``'s launcher to print, or printed
    with a moment for ``mpiexec`` to forward it before the job is aborted (an abort can drop
    output still in flight)."""
    from exarl.workflows.beacon import record_error

    if not record_error(line):
        print(line, file=sys.stderr, flush=True)
        import time

        time.sleep(0.5)


def _world_rank() -> int:
    from exarl.workflows.comm import world

    comm = world()
    return comm.Get_rank() if comm is not None else 0


def _train_config(args):
    """The config of ``exarl train ARGS`` and the run directory it resumes (None for a new run)."""
    from exarl.config import load_config
    from exarl.errors import ConfigError
    from exarl.runs import RunDir

    overrides = list(args.set)
    for key, value in (("env.id", args.env), ("train.iterations", args.iterations), ("train.seed", args.seed),
                       ("train.workflow", args.workflow)):
        if value is not None:
            overrides.append(f"{key}={json.dumps(value)}")
    if args.resume is None:
        config = load_config(args.config, overrides)
        RunDir.check_new(args.out)  # before the env is built: a bad --out fails first and makes nothing
        return config, None
    if args.config or args.env or args.seed is not None or args.set or args.workflow:
        raise ConfigError("--resume continues a run with its own config; only --iterations (and -n) may change")
    if args.out is not None:
        raise ConfigError("--resume continues in its own run directory: leave --out out")
    if not args.resume.strip():
        raise ConfigError("--resume '': name the run directory to continue")
    run_dir = RunDir.open(args.resume)
    run_dir.check_resumable()
    return load_config(run_dir.config_path, overrides), run_dir


def cmd_train(args) -> int:
    from exarl.launch import launch, must_launch
    from exarl.progress import TrainingProgress
    from exarl.session import build
    from exarl.workflows.comm import world

    config, resume = _train_config(args)
    t = config.train
    if must_launch(args.procs):
        return launch(t.workflow, t.procs_per_env, args.procs, args.argv)
    progress = TrainingProgress(t, enabled=not args.quiet)
    session = build(config, args.out, resume, world(), callbacks=[progress.update])
    if session is None:  # an actor or env-group rank: it has served until the learner stopped
        return EXIT_OK
    if session.origin.skipped:
        print(f"exarl: resuming from {session.origin.path.name}, the newest usable checkpoint (passed over "
              f"{one_line('; '.join(session.origin.skipped), MAX_MESSAGE)})", file=sys.stderr)
    print(f"exarl: run directory {session.run_dir.path}", file=sys.stderr)
    with progress:
        run = session.train()
    if run.interrupted:
        print(f"exarl: interrupted at iteration {run.state.iteration}; checkpoint written. Resume with: "
              f"exarl train --resume {run.path}", file=sys.stderr)
        return EXIT_INTERRUPTED
    _report(run, session)
    return EXIT_OK


def _report(run, session) -> None:
    """The last lines of a finished run: where its files are, and what it learned: its last
    evaluation against a random policy's on the same episode starts (and Gymnasium's threshold)."""
    from dataclasses import replace

    from exarl.api import random_policy_returns
    from exarl.envs import reward_threshold
    from exarl.plots import learning_curve

    png = learning_curve([run.path], run.path / "learning_curve.png")
    s, env = run.state, session.config.env
    print(f"exarl: done: iteration {s.iteration}, {s.env_steps:,} env steps\n"
          f"exarl: policy {run.path / 'policy.npz'}, curve {png}", file=sys.stderr)
    last = next((r for r in reversed(run.metrics) if r.get("eval_return") is not None), None)
    if last is None:
        return
    spec = session.trainer.eval_spec(replace(s, iteration=int(last["iteration"])))
    random = random_policy_returns(env, spec.episode_seeds(range(spec.size)))
    line = (f"exarl: eval {last['eval_return']:.1f} ± {last['eval_std']:.1f} ({spec.size} episodes), a random policy "
            f"{random.mean():.1f} ± {random.std():.1f} on the same starts")
    threshold = reward_threshold(env.id)
    if threshold is not None:
        solved = "solved" if last["eval_return"] >= threshold else "not solved"
        line += f": {solved} ({env.id} counts {threshold:g} as solved)"
    print(line, file=sys.stderr)


MAX_EPISODES = 1_000_000


def _check_episodes_and_seed(args, max_episodes: int) -> None:
    """``--episodes`` in [1, max_episodes] and ``--seed`` in [0, 2**63), else a ConfigError naming it."""
    from exarl.errors import ConfigError

    if not 1 <= args.episodes <= max_episodes:
        raise ConfigError(f"--episodes {cut(args.episodes)}: must be in [1, {max_episodes:,}]")
    if not 0 <= args.seed < 2**63:
        raise ConfigError(f"--seed {cut(args.seed)}: must be in [0, 2**63)")


def cmd_evaluate(args) -> int:
    import numpy as np

    from exarl.api import LoadedPolicy, evaluate_policy
    from exarl.envs import EnvConfig
    from exarl.errors import ConfigError

    _check_episodes_and_seed(args, MAX_EPISODES)
    if args.cases is not None:
        from exarl.shedding.report import evaluate_cases

        return evaluate_cases(args.policy, args.cases, args.env_set, search=not args.no_search, as_json=args.json,
                              paper_rule=args.paper_rule)
    if args.env_set or args.no_search or args.paper_rule:
        raise ConfigError("--set, --paper-rule and --no-search go with --cases")
    env = None
    if args.env is not None:
        env = EnvConfig(**{**LoadedPolicy(args.policy).meta["env"], "id": args.env, "kwargs": {}})
    returns, lengths = evaluate_policy(args.policy, args.episodes, args.seed, env=env)
    mean, std = float(np.mean(returns)), float(np.std(returns))
    if args.json:
        print(json.dumps({"mean": mean, "std": std, "episodes": len(returns), "returns": returns.tolist(),
                          "lengths": lengths.tolist()}))
        return EXIT_OK
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{args.policy}: {len(returns)} episodes, seed {args.seed}")
    table.add_column("episode", justify="right")
    table.add_column("return", justify="right")
    table.add_column("steps", justify="right")
    for i, (r, n) in enumerate(zip(returns, lengths)):
        table.add_row(str(i), f"{r:.2f}", str(n))
    table.add_section()
    table.add_row("mean ± std", f"{mean:.2f} ± {std:.2f}", f"{lengths.mean():.0f}")
    Console().print(table)
    return EXIT_OK


def cmd_plot(args) -> int:
    from exarl.errors import ConfigError
    from exarl.plots import learning_curve, learning_curve_bands, scaling_curve

    if args.scaling is not None:
        if args.runs or args.band or args.recovery:
            raise ConfigError("--scaling CSV draws that file alone: no run directories, --band or --recovery")
        _check_scaling_table(args.scaling)
        out = _png_out(args.out if args.out is not None else Path(args.scaling).with_suffix(".png"))
        print(_drawn(lambda: scaling_curve(args.scaling, out), out))
        return EXIT_OK
    if not args.runs:
        raise ConfigError("plot: name at least one run directory (or --scaling CSV)")
    if args.recovery is not None:
        if len(args.runs) != 1 or args.band:
            raise ConfigError("--recovery BUS:SECONDS takes one run directory")
        from exarl.shedding.report import plot_recovery
        from exarl.shedding.scenarios import parse_fault

        parse_fault(args.recovery)
        out = _png_out(args.out) if args.out is not None else None
        print(_drawn(lambda: plot_recovery(args.runs[0], args.recovery, out), out))
        return EXIT_OK
    for run in args.runs:
        _check_plottable(run, band=args.band)
    draw = learning_curve_bands if args.band else learning_curve
    out = args.out if args.out is not None else (
        Path(args.runs[0]) / "learning_curve.png" if len(args.runs) == 1 else "learning_curves.png")
    out = _png_out(out)
    print(_drawn(lambda: draw(args.runs, out), out))
    return EXIT_OK


def _check_plottable(path: str, band: bool) -> None:
    """RunDirError unless ``path`` is a run with at least one metrics row (one evaluation for --band)."""
    from exarl.errors import RunDirError
    from exarl.runs import RunDir

    run = RunDir.open(path)
    rows = run.metrics.rows()
    if not rows:
        raise RunDirError(f"{cut(run.metrics.metrics_path)}: no iteration rows to plot "
                          "(empty, damaged or a run not started)")
    if band and not any(r.get("eval_return") is not None for r in rows):
        raise RunDirError(f"--band: {cut(run.path)} has no evaluation rows (eval_return) to draw")


def _out_path(path: str | Path, what: str = "file") -> Path:
    """``path`` if a file can be written there: named, no directory, its directory exists;
    ConfigError naming it otherwise (``what``: how the message calls the file)."""
    from exarl.errors import ConfigError

    out = Path(path)
    if str(path).strip() == "":
        raise ConfigError(f"--out '': name the {what}")
    if out.is_dir():
        raise ConfigError(f"--out {cut(out)}: is a directory (name the {what})")
    parent = out.absolute().parent
    if not parent.is_dir():
        raise ConfigError(f"--out {cut(out)}: no directory {cut(parent)}")
    return out


def _png_out(path: str | Path) -> Path:
    """:func:`_out_path` of a figure whose format matplotlib knows (by the extension; none: PNG)."""
    from exarl.errors import ConfigError

    out = _out_path(path, "figure file")
    if out.suffix:
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        formats = FigureCanvasAgg.get_supported_filetypes()
        if out.suffix[1:].lower() not in formats:
            raise ConfigError(f"--out {cut(out)}: unknown figure format '{cut(out.suffix, 20)}' "
                              f"(one of {', '.join(sorted(formats))})")
    return out


def _drawn(draw, out: Path | None):
    """``draw()``, a figure that cannot be written reported as one line."""
    from exarl.errors import ConfigError

    try:
        return draw()
    except OSError as err:
        raise ConfigError(f"cannot write the figure {cut(out) if out else ''}: {err.strerror or err}") from None


def _check_scaling_table(path: str) -> None:
    """ConfigError naming the file, line and cell unless ``path`` is a CSV of (workflow, ranks,
    speedup, kind) rows with ranks >= 1 and finite speed-ups."""
    import csv
    import math

    from exarl.errors import ConfigError

    name = cut(path)
    if not Path(path).exists():
        raise ConfigError(f"--scaling {name}: no such file")
    if not Path(path).is_file():
        raise ConfigError(f"--scaling {name}: not a file")
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise ConfigError(f"--scaling {name}: not a readable CSV file ({cut(str(err), 80)})") from None
    columns = ("workflow", "ranks", "speedup", "kind")
    header = [c.strip() for c in rows[0]] if rows else []
    missing = [c for c in columns if c not in header]
    if missing:
        raise ConfigError(f"--scaling {name}:1: no column {', '.join(missing)} (the header needs {', '.join(columns)})")
    body = [(i, r) for i, r in enumerate(rows[1:], start=2) if r]
    if not body:
        raise ConfigError(f"--scaling {name}: no rows after the header")
    at = {c: header.index(c) for c in columns}
    for line, row in body:
        if len(row) != len(header):
            raise ConfigError(f"--scaling {name}:{line}: {len(row)} values for the {len(header)} columns")
        ranks, speedup = row[at["ranks"]].strip(), row[at["speedup"]].strip()
        try:
            good = int(ranks) >= 1 and math.isfinite(float(speedup)) and float(speedup) > 0
        except ValueError:
            good = False
        if not good:
            raise ConfigError(f"--scaling {name}:{line}: ranks {cut(repr(ranks), 30)} must be an integer >= 1 "
                              f"and speedup {cut(repr(speedup), 30)} a finite number > 0")


MAX_RENDER_EPISODES = 100


def cmd_render(args) -> int:
    from exarl.api import LoadedPolicy
    from exarl.render import FORMATS, render_policy

    _check_episodes_and_seed(args, MAX_RENDER_EPISODES)
    policy = LoadedPolicy(args.policy)  # a bad run or policy file is named first
    path = Path(args.policy)
    out = args.out if args.out is not None else (
        path / "episode.gif" if path.is_dir() else path.with_suffix(".gif"))
    out = _figure_out(out, FORMATS, "a .gif (animation) or .png (strip of frames)")
    film = _drawn(lambda: render_policy(policy, args.policy, out, args.episodes, args.seed), out)
    returns = ", ".join(f"{r:.2f}" for r in film.returns)
    print(f"{out} ({len(film.returns)} episode{'s' if len(film.returns) > 1 else ''}: return {returns}, "
          f"{sum(film.steps)} steps, {len(film.frames)} frames)")
    return EXIT_OK


def _figure_out(path: str | Path, suffixes: tuple[str, ...], what: str) -> Path:
    """:func:`_out_path` of a file with one of ``suffixes``; ConfigError saying ``what`` it must be."""
    from exarl.errors import ConfigError

    out = _out_path(path)
    if out.suffix.lower() not in suffixes:
        raise ConfigError(f"--out {cut(out)}: must be {what}")
    return out


def cmd_envs(args) -> int:
    from rich.console import Console
    from rich.table import Table

    from exarl.envs import CANNOT_RUN, known_envs

    table = Table(title="environments (any Gymnasium id, or module:Class, also works)")
    table.add_column("id", no_wrap=True)
    table.add_column("runs here", no_wrap=True)
    table.add_column("what")
    for name, summary in known_envs():
        summary, _, missing = summary.partition(CANNOT_RUN)
        here = ("no (retired)" if "retired" in missing else f"no ({missing})") if missing else "yes"
        table.add_row(name, here, summary, style="dim" if missing else None)
    Console().print(table)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
