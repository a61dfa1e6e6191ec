"""`groundstation sweep`: fly a sweep file's runs with the batched simulator and tabulate them.

    groundstation sweep SWEEP.toml [--out DIR] [--workers N] [--scheduler tcp://HOST:8786]
                                   [--keep RUN ...]

Exit status 0 when every run was flown (whether or not it passed its checks: a sweep
measures), 2 for a bad sweep file or argument, 3 when the scheduler cannot be reached, 130
after Ctrl-C (the workers stopped, nothing written).
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from groundstation.commands.args import EXIT_LINK, EXIT_OK, UsageError
from groundstation.commands.fly import compile_simulator

if TYPE_CHECKING:
    from groundstation.sweep.flight import Task
    from groundstation.sweep.spec import Sweep

__all__ = [
    "add_sweep_parser",
    "interrupted",
    "out_directory",
    "run_sweep",
    "scheduler_address",
    "task_runner",
    "workers_count",
]

EXIT_INTERRUPTED = 130
"""Ctrl-C (128 + SIGINT, as a shell reports it)."""


def workers_count(text: str) -> int:
    """`--workers`: 1 to 1024."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= 1024:
        raise argparse.ArgumentTypeError(f"must be a whole number from 1 to 1024, not {text!r}")
    return n


def _run_index(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be a run's number (0, 1, ...), not {text!r}")
    return n


def scheduler_address(text: str) -> str:
    """`--scheduler`: a Dask scheduler's address."""
    if not text.startswith(("tcp://", "tls://", "inproc://", "ucx://")) or text[-3:] == "://":
        raise argparse.ArgumentTypeError(
            f"must be a Dask scheduler address (tcp://HOST:8786), not {text!r}"
        )
    return text


def add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    """The `sweep` subcommand."""
    sweep = sub.add_parser(
        "sweep",
        help="fly a grid or Monte Carlo of vehicle and controller parameters (batched simulator)",
        description="Fly a sweep file's runs (a grid, a list or a Monte Carlo over the "
        "simulated vehicle's and controllers' parameters, docs/sweeps.md) along its mission's "
        "path with the batched simulator, on this machine's cores or a Dask cluster, each as "
        "`fly` flies it; write runs.csv, runs.parquet, a plot and the worst run's flight log, "
        "and print the pass rate and the worst run.",
    )
    sweep.add_argument("sweep", type=Path, metavar="SWEEP", help="the sweep file (TOML)")
    sweep.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="where the results go (default: logs/TIME-sweep-NAME)",
    )
    where = sweep.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=workers_count,
        metavar="N",
        help=f"processes on this machine (default: every core, {os.cpu_count()})",
    )
    where.add_argument(
        "--scheduler",
        type=scheduler_address,
        metavar="URL",
        help="run on the Dask cluster of this scheduler (tcp://HOST:8786)",
    )
    sweep.add_argument(
        "--keep",
        type=_run_index,
        action="append",
        default=[],
        metavar="RUN",
        help="keep this run's flight as a log `report` opens, besides the worst run's "
        "(again for more)",
    )
    sweep.set_defaults(run=run_sweep)


def run_sweep(args: argparse.Namespace) -> int:
    """Load, fly, write, summarise; Ctrl-C at any point stops it at once, in one line."""
    made: list[Path] = []
    previous = signal.signal(signal.SIGINT, lambda *_: interrupted("sweep", made))
    try:
        return _sweep(args, made)
    finally:
        signal.signal(signal.SIGINT, previous)


def interrupted(command: str, made: list[Path]) -> None:
    """Ctrl-C: stop the workers and leave now. Not through KeyboardInterrupt: a process
    pool interrupted while it starts or while its queue is full can hang in its own
    clean-up at exit (seen in CI), and a sweep has nothing to save until it is done."""
    for directory in made:
        with contextlib.suppress(OSError):
            directory.rmdir()  # only if nothing was written in it
    if sys.stdout.isatty():
        sys.stdout.write("\x1b[?25h")  # the progress bar hid the cursor
    sys.stdout.flush()
    sys.stderr.write(f"groundstation {command}: interrupted; nothing written\n")
    sys.stderr.flush()
    # the pool's own thread starts a worker in place of each one that dies, and that one,
    # its parent gone, prints a traceback on the terminal: so every worker is found while
    # all are alive (what reads files or waits gives up the GIL to that thread), then all
    # are killed with nothing in between that gives it up
    from multiprocessing import resource_tracker

    tracker = getattr(resource_tracker._resource_tracker, "_pid", None)
    children = multiprocessing.active_children()
    forked = [pid for pid in _child_pids() if pid != tracker]  # one just started, too
    sys.setswitchinterval(60.0)
    for child in children:
        child.kill()
    for pid in forked:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    os._exit(EXIT_INTERRUPTED)


def _child_pids() -> list[int]:
    """The processes this one started that are still there (Linux's /proc; none elsewhere)."""
    me = os.getpid()
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, ValueError, IndexError):
            # the fourth field, after the command name in parentheses (which may hold spaces)
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == me:
                pids.append(int(stat.parent.name))
    return pids


def _sweep(args: argparse.Namespace, made: list[Path]) -> int:
    try:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

        from groundstation.sweep.results import plot, summary, worst_row, write_tables
        from groundstation.sweep.runner import SchedulerError, tasks_of
    except ImportError as exc:
        raise UsageError(f"sweeps need {exc.name}: pip install 'hummingbird-gcs[sweep]'") from None
    from groundstation.sweep.spec import SweepError, load_sweep

    try:
        sweep = load_sweep(args.sweep)
    except SweepError as exc:
        raise UsageError(str(exc)) from None
    _warn_and_check_keep(sweep, args.keep)
    out = out_directory(args.out, "sweep", sweep.name, "runs.csv", made)
    try:
        with task_runner(args.scheduler, args.workers) as runner:
            tasks = tasks_of(sweep, runner.workers)
            print(
                f"sweep {sweep.name}: {len(sweep.runs)} runs in {len(tasks)} tasks on "
                f"{runner.where}; {out}"
            )
            started = time.perf_counter()
            with Progress(
                *Progress.get_default_columns()[:1],
                BarColumn(),
                MofNCompleteColumn(),
                TimeRemainingColumn(),
            ) as progress:
                bar = progress.add_task("runs", total=len(sweep.runs))

                def done(n: int) -> None:
                    progress.advance(bar, n)

                rows = runner.fly(tasks, done)
    except SchedulerError as exc:
        print(f"groundstation sweep: {exc}", file=sys.stderr)
        return EXIT_LINK
    seconds = time.perf_counter() - started
    print(summary(sweep, rows, seconds), end="")  # first: a full disk loses no verdict
    try:
        csv_path, parquet_path = write_tables(rows, out)
        figure = plot(sweep, rows, out)
        print(f"results: {csv_path}, {parquet_path.name}, {figure.name}")
        worst = worst_row(rows)
        for index in dict.fromkeys([*([] if worst is None else [worst["run"]]), *args.keep]):
            print(f"run {index}: {_keep(sweep, index, out)}")
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None
    return EXIT_OK


class TaskRunner(NamedTuple):
    """Where a command's tasks fly, and how many at once."""

    fly: Callable[[list[Task], Callable[[int], None]], list[dict[str, Any]]]
    """Flies tasks, calling back with each one's number of runs; rows in the tasks' order."""
    workers: int
    where: str


@contextlib.contextmanager
def task_runner(scheduler: str | None, workers: int | None) -> Iterator[TaskRunner]:
    """The Dask cluster of `scheduler` (`SchedulerError` if it cannot be reached), or
    `workers` processes of this machine (default: every core) with the simulator compiled
    here first."""
    from groundstation.sweep.runner import (
        cluster_slots,
        connect,
        run_local,
        run_on_cluster,
    )

    client = connect(scheduler) if scheduler else None
    try:
        if client is None:
            compile_simulator()  # here, before the workers start (a cluster's compile there)
            n = workers or os.cpu_count() or 1
            yield TaskRunner(lambda t, done: run_local(t, n, done), n, f"{n} local processes")
        else:
            n = cluster_slots(client)
            yield TaskRunner(
                lambda t, done: run_on_cluster(t, client, done), n, f"the cluster at {scheduler}"
            )
    finally:
        if client is not None:
            client.close()


def out_directory(out: Path | None, command: str, name: str, marker: str, made: list[Path]) -> Path:
    """`out` (default logs/TIME-COMMAND-NAME), made; refused if it holds an earlier run's
    `marker` file (results are never overwritten). A directory made is added to `made`."""
    out = out or Path("logs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{command}-{name}"
    if (out / marker).exists():
        raise UsageError(
            f"--out {out}: holds an earlier {command}'s {marker}: give another directory"
        )
    try:
        if not out.exists():
            made.append(out)
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: {exc.strerror or exc}") from None
    return out


def _warn_and_check_keep(sweep: Sweep, keep: list[int]) -> None:
    """Say the sweep file's warnings; refuse a run to keep that the sweep does not have."""
    for warning in sweep.warnings:
        print(f"groundstation sweep: warning: {warning}", file=sys.stderr)
    for index in keep:
        if index >= len(sweep.runs):
            raise UsageError(f"--keep {index}: the sweep's runs are 0 to {len(sweep.runs) - 1}")


def _keep(sweep: Sweep, index: int, out: Path) -> Path:
    """Fly run `index` again here, alone (a run flies the same in any batch), and write its
    log; its path."""
    from groundstation.sweep.flight import Task, fly_recorded
    from groundstation.sweep.run_log import write_run_log

    compile_simulator()  # (after a cluster's sweep, this machine's cache may be cold)
    task = Task(sweep.mission_text, str(sweep.mission_file), sweep.model, (sweep.runs[index],))
    _, record = fly_recorded(task)
    return write_run_log(out, sweep, index, record)
