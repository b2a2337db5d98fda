"""Run a grid of independent tasks (training groups) in this process, a local process pool, or on Ray.

A *task* is the keyword arguments of one call of a function, typically
:func:`ctma.experiments.reproduce.run_group` with one group's config. Every task resumes itself from what its
run directory already holds, so the backends only have to run each task to completion, retry it where a
worker died and report which tasks failed:

* ``"local"`` (the default): one task after another in this process (``jobs=1``), or ``jobs`` tasks side by
  side in a spawn-started :class:`~concurrent.futures.ProcessPoolExecutor`.
* ``"ray"``: one Ray core task per grid task (``num_cpus=1``), on the cluster at ``address`` or on a local Ray
  started for the call and shut down after it. A task whose worker or node dies is retried up to
  ``max_retries`` times and picks up from its group's last checkpoint. Ray is the optional extra
  ``pip install "ctma[ray]"``.

Every task runs with one torch intra-op thread on every backend (ctma's networks are small, and one thread
per core is both the fastest and what makes a run's numbers independent of the backend that trained it).

Example::

    from ctma.experiments.backends import run_groups
    from ctma.experiments.reproduce import run_group

    tasks = [{"config": c, "out": out, "eval_episodes": 30} for c in configs]
    reports = run_groups(run_group, tasks, backend="ray", address="auto", shared_dir=out)

See docs/scaling.md for running a grid on a multi-node cluster.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import socket
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Literal, TypeVar, get_args

from ctma.config import ConfigError

Backend = Literal["local", "ray"]
BACKENDS: tuple[str, ...] = get_args(Backend)

#: The object store of a local Ray started for a grid: tasks pass configs and report paths only, so a small
#: store keeps Ray's footprint (shared memory) low on a machine that is also training.
LOCAL_RAY_OBJECT_STORE_BYTES = 200 * 1024**2

_RAY_MISSING = 'the ray backend needs Ray: pip install "ctma[ray]"'

T = TypeVar("T")


class GridError(RuntimeError):
    """Some tasks of a grid failed (after their retries); all the others ran to the end.

    Attributes:
        failures: The exception of each failed task, by task name.
        results: Every task's result in task order, None where the task failed.
    """

    def __init__(self, failures: dict[str, BaseException], results: list[Any]) -> None:
        self.failures = failures
        self.results = results
        lines = [f"{name}: {_one_line(error)}" for name, error in failures.items()]
        super().__init__(
            f"{len(failures)} of {len(results)} tasks failed (the others finished; running the grid again "
            "resumes the failed ones from their last checkpoints):\n  " + "\n  ".join(lines)
        )


class SharedDirError(ConfigError):
    """A worker does not see the driver's ``shared_dir`` (it is not on a file system shared by all nodes)."""


def run_groups(
    function: Callable[..., T],
    tasks: Sequence[Mapping[str, Any]],
    *,
    backend: Backend = "local",
    jobs: int | None = None,
    address: str | None = None,
    max_retries: int = 3,
    shared_dir: str | Path | None = None,
    progress: bool = False,
    gpus_per_task: float = 0.0,
) -> list[T]:
    """Run ``function(**task)`` for every task and return the results in task order.

    Args:
        function: A module-level (importable) function; for the process pool and Ray it and the tasks must be
            picklable.
        tasks: The keyword arguments of each call. A task's name in progress and errors is its ``config``'s
            ``name`` where it has one, else ``task {index}``.
        backend: ``"local"`` (this process or a local process pool) or ``"ray"``.
        jobs: Tasks that run at once. Local: default 1 (in this process); more starts a process pool.
            Ray: default all the CPUs Ray has; on a local Ray started here it is also the Ray's size.
        address: Ray only: the cluster to join (``"auto"`` for the cluster this node belongs to, or
            ``HOST:PORT``). None starts a local Ray for this call (or uses the Ray this process has already
            initialised) and shuts it down afterwards if it was started here.
        max_retries: Ray only: how often a task is retried after its worker process or node died. Exceptions
            raised by ``function`` itself are not retried: they are deterministic (bad input, a bug).
        shared_dir: Ray only: a directory every task must see as the driver does (the grid's output). Each
            task first checks it and fails with :class:`SharedDirError` on a node where it is not shared.
        progress: Show a progress bar over finished tasks.
        gpus_per_task: Ray only: the GPUs each task reserves (``num_gpus`` of the Ray task; a fraction lets
            several groups share one GPU). Ray then places tasks on GPU nodes only and sets each worker's
            ``CUDA_VISIBLE_DEVICES`` to the GPU it reserved. The local backends share the machine's GPUs as
            they are.

    Returns:
        ``[function(**task) for task in tasks]``, computed by the chosen backend.

    Raises:
        ConfigError: For a bad argument, or the ray backend without Ray installed; nothing has run then.
        GridError: If some tasks failed; the others have all finished first, and their results are on it.
    """
    _check_arguments(backend, jobs, address, max_retries, shared_dir)
    if not gpus_per_task >= 0:
        raise ConfigError(f"gpus_per_task must be >= 0, got {gpus_per_task!r}")
    tasks = [dict(task) for task in tasks]
    if not tasks:
        return []
    names = [_task_name(task, index) for index, task in enumerate(tasks)]
    with _progress_bar(progress, len(tasks)) as advance:
        if backend == "ray":
            outcomes = _run_ray(
                function, tasks, names, jobs, address, max_retries, shared_dir, advance, gpus_per_task
            )
        elif (jobs or 1) == 1:
            outcomes = _run_here(function, tasks, advance)
        else:
            outcomes = _run_pool(function, tasks, jobs or 1, advance)
    failures = {names[i]: error for i, (ok, error) in enumerate(outcomes) if not ok}
    results = [value if ok else None for ok, value in outcomes]
    if failures:
        raise GridError(failures, results) from next(iter(failures.values()))
    return results


# ---------------------------------------------------------------------------------------------- validation


def _check_arguments(
    backend: str, jobs: int | None, address: str | None, max_retries: int, shared_dir: str | Path | None
) -> None:
    if backend not in BACKENDS:
        raise ConfigError(f"unknown backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"jobs must be an integer >= 1 (or None for the default), got {jobs!r}")
    if max_retries < 0:
        raise ConfigError(f"max_retries must be >= 0, got {max_retries}")
    if backend == "local" and address is not None:
        raise ConfigError(f"an address ({address!r}) is for the ray backend; use backend='ray' or drop it")
    if address is not None and not address.strip():
        raise ConfigError("address must be 'auto' or HOST:PORT, got an empty string")
    if backend == "ray":
        _import_ray()  # fail before anything runs
    if shared_dir is not None and Path(shared_dir).exists() and not Path(shared_dir).is_dir():
        raise ConfigError(f"shared_dir {str(shared_dir)!r} exists and is not a directory")


def _task_name(task: Mapping[str, Any], index: int) -> str:
    name = getattr(task.get("config"), "name", None)
    return str(name) if name else f"task {index}"


def _one_line(error: BaseException) -> str:
    # A Ray task error carries the worker's traceback in its text; its cause is the original exception.
    cause = getattr(error, "cause", None)
    shown = cause if isinstance(cause, BaseException) else error
    text = str(shown).strip().splitlines()
    return f"{type(shown).__name__}: {text[0] if text else ''}".rstrip(": ")


# ---------------------------------------------------------------------------------------------- workers

Outcome = tuple[bool, Any]  # (True, result) or (False, exception)


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """One torch intra-op thread for the duration (restored after, for in-process tasks)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _init_worker() -> None:
    """Process-pool and Ray worker set-up: one torch thread for the whole life of the worker, and a heap that
    keeps freed memory (:func:`ctma.learn.trainer.tune_malloc`; the worker process is ctma's own)."""
    import torch

    from ctma.learn.trainer import tune_malloc

    torch.set_num_threads(1)
    tune_malloc()


def _call(function: Callable[..., T], task: dict[str, Any]) -> T:
    _init_worker()
    return function(**task)


def _advance_noop() -> None:
    return None


# ---------------------------------------------------------------------------------------------- local


def _run_here(
    function: Callable[..., Any], tasks: list[dict[str, Any]], advance: Callable[[], None]
) -> list[Outcome]:
    outcomes: list[Outcome] = []
    with _one_torch_thread():
        for task in tasks:
            try:
                outcomes.append((True, function(**task)))
            except Exception as error:  # noqa: BLE001 - reported with the others in a GridError
                outcomes.append((False, error))
            advance()
    return outcomes


def _run_pool(
    function: Callable[..., Any], tasks: list[dict[str, Any]], jobs: int, advance: Callable[[], None]
) -> list[Outcome]:
    # spawn, not fork: forking a process that holds torch (and its thread pools) is unsafe.
    context = multiprocessing.get_context("spawn")
    outcomes: list[Outcome | None] = [None] * len(tasks)
    workers = min(jobs, len(tasks))
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker) as pool:
        futures = {pool.submit(function, **task): index for index, task in enumerate(tasks)}
        for future in as_completed(futures):
            index = futures[future]
            error = future.exception()
            outcomes[index] = (True, future.result()) if error is None else (False, error)
            advance()
    return [outcome for outcome in outcomes if outcome is not None]


# ---------------------------------------------------------------------------------------------- ray


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ConfigError(_RAY_MISSING) from None
    return ray


def _connect(ray: Any, address: str | None, jobs: int | None) -> bool:
    """Join the cluster at ``address``, reuse this process's Ray or start a local one; True if started."""
    if ray.is_initialized():
        return False
    if address is not None:
        try:
            ray.init(address=address, logging_level=logging.WARNING)
        except Exception as error:  # noqa: BLE001 - Ray raises ConnectionError, RuntimeError or its own
            raise ConfigError(
                f"cannot reach the Ray cluster at {address!r} ({_one_line(error)}); give the address of its head "
                "node (HOST:PORT, or 'auto' on one of its nodes), start one with `ray start --head`, or drop "
                "--address for a local Ray"
            ) from None
        return False
    ray.init(
        address="local",  # a new local instance even when RAY_ADDRESS points elsewhere
        num_cpus=jobs or os.cpu_count() or 1,
        include_dashboard=False,
        object_store_memory=LOCAL_RAY_OBJECT_STORE_BYTES,
        logging_level=logging.WARNING,
    )
    return True


def _call_on_ray(function: Callable[..., T], task: dict[str, Any], shared: tuple[str, str] | None) -> T:
    """The body of each Ray task: check the shared directory, one torch thread, then the task."""
    if shared is not None:
        marker, token = shared
        try:
            seen = Path(marker).read_text()
        except OSError:
            seen = None
        if seen != token:
            node = socket.gethostname()
            raise SharedDirError(
                f"{str(Path(marker).parent)!r} is not the driver's directory on node {node!r}: put the "
                "grid's output on a file system shared by all nodes, at the same path"
            )
    return _call(function, task)


@contextlib.contextmanager
def _shared_marker(shared_dir: str | Path | None) -> Iterator[tuple[str, str] | None]:
    """A file with a fresh token in ``shared_dir`` for the tasks to find (removed afterwards)."""
    if shared_dir is None:
        yield None
        return
    directory = Path(shared_dir).resolve()
    directory.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex
    marker = directory / f".ctma-shared-{token}"
    marker.write_text(token)
    try:
        yield str(marker), token
    finally:
        marker.unlink(missing_ok=True)


def _run_ray(
    function: Callable[..., Any],
    tasks: list[dict[str, Any]],
    names: list[str],
    jobs: int | None,
    address: str | None,
    max_retries: int,
    shared_dir: str | Path | None,
    advance: Callable[[], None],
    gpus_per_task: float = 0.0,
) -> list[Outcome]:
    ray = _import_ray()
    started = _connect(ray, address, jobs)
    outcomes: list[Outcome | None] = [None] * len(tasks)
    pending: dict[Any, int] = {}
    try:
        # Worker and node deaths are retried (max_retries); the function's own exceptions are not.
        remote = ray.remote(
            num_cpus=1, num_gpus=gpus_per_task, max_retries=max_retries, retry_exceptions=False
        )(_call_on_ray)
        limit = jobs or len(tasks)
        with _shared_marker(shared_dir) as shared:
            function_ref = ray.put(function)
            queue = list(range(len(tasks)))
            while queue or pending:
                while queue and len(pending) < limit:
                    index = queue.pop(0)
                    named = remote.options(name=f"ctma:{names[index]}")
                    pending[named.remote(function_ref, tasks[index], shared)] = index
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    try:
                        outcomes[index] = (True, ray.get(ref))
                    except Exception as error:  # noqa: BLE001 - reported with the others in a GridError
                        outcomes[index] = (False, error)
                    advance()
    except BaseException:
        for ref in pending:  # e.g. Ctrl-C: stop this grid's tasks on a cluster that outlives the driver
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
    return [outcome for outcome in outcomes if outcome is not None]


# ---------------------------------------------------------------------------------------------- progress


@contextlib.contextmanager
def _progress_bar(enabled: bool, total: int) -> Iterator[Callable[[], None]]:
    """A rich progress bar over finished tasks; yields the function that marks one done."""
    if not enabled:
        yield _advance_noop
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = (TextColumn("groups"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns) as bar:
        handle = bar.add_task("groups", total=total)
        yield lambda: bar.advance(handle)
