"""Running a sweep's tasks on this machine's cores or on a Dask cluster, in order.

Locally a process pool runs one task per core; with a scheduler address the tasks go to a
Dask `distributed` cluster (`dask scheduler` and `dask worker` on other machines,
docs/sweeps.md). Either way the rows come back in the runs' order, whatever order the tasks
finish in, so a sweep's table does not depend on where it ran.
"""

from __future__ import annotations

import multiprocessing
import signal
import sys
from collections.abc import Callable
from typing import Any

from groundstation.sweep.flight import Task, fly_task
from groundstation.sweep.spec import MAX_PER_TASK, Sweep

__all__ = ["SchedulerError", "cluster_slots", "connect", "run_local", "run_on_cluster", "tasks_of"]

Done = Callable[[int], None]
"""Called with the number of runs of each task as it finishes (a progress bar)."""


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached."""


TASKS_PER_WORKER = 4
"""Tasks per worker when the sweep file does not say how many runs a task has: enough to
keep every worker busy to the end, few enough that each batch is large."""
CONNECT_TIMEOUT = 10.0
"""[s] To reach a Dask scheduler."""


def tasks_of(sweep: Sweep, workers: int) -> list[Task]:
    """The sweep's runs in chunks of `runs_per_task`, or sized for `workers`."""
    runs = len(sweep.runs)
    n = sweep.runs_per_task or min(MAX_PER_TASK, -(-runs // (TASKS_PER_WORKER * workers)))
    return [
        Task(sweep.mission_text, str(sweep.mission_file), sweep.model, sweep.runs[i : i + n])
        for i in range(0, len(sweep.runs), n)
    ]


def _quiet_worker() -> None:
    # Ctrl-C reaches the whole process group: the parent stops the pool, workers stay quiet
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_local(tasks: list[Task], workers: int, done: Done) -> list[dict[str, Any]]:
    """Run on `workers` processes of this machine (fresh interpreters: no thread of the
    caller's is copied into them); Ctrl-C stops them all at once."""
    if workers == 1:
        rows = []
        for task in tasks:
            rows.extend(fly_task(task))
            done(len(task.runs))
        return rows
    # the resource tracker that the pool starts takes this interpreter's -W options: after
    # a Ctrl-C (`sweep.command` leaves at once) it frees the pool's semaphores silently
    quiet = "ignore::UserWarning:multiprocessing.resource_tracker"
    if quiet not in sys.warnoptions:
        sys.warnoptions.append(quiet)
    context = multiprocessing.get_context("spawn")
    with context.Pool(workers, initializer=_quiet_worker) as pool:  # exit: terminate
        pending = [
            pool.apply_async(fly_task, (task,), callback=lambda rows: done(len(rows)))
            for task in tasks
        ]
        return [row for result in pending for row in result.get()]


def connect(address: str) -> Any:
    """A Dask client of the scheduler at `address` (tcp://HOST:8786)."""
    from distributed import Client  # noqa: PLC0415

    try:
        return Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(f"--scheduler {address}: cannot reach the scheduler ({exc})") from None


def cluster_slots(client: Any) -> int:
    """Threads of all the cluster's workers (at least one)."""
    return max(1, sum(client.nthreads().values()))


def run_on_cluster(tasks: list[Task], client: Any, done: Done) -> list[dict[str, Any]]:
    """Run on the Dask cluster of `client`."""
    from distributed import as_completed  # noqa: PLC0415

    futures = client.map(fly_task, tasks, pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[list[dict[str, Any]]] = [[] for _ in futures]
    try:
        for future in as_completed(futures):
            results[index[future.key]] = future.result()
            done(len(results[index[future.key]]))
    except BaseException:
        client.cancel(futures)
        raise
    return [row for rows in results for row in rows]
