"""Grid backends: the local pool and Ray; a killed Ray worker's group resumes; a finished grid is skipped."""

from __future__ import annotations

import copy
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import torch

from ctma.config import ConfigError, build
from ctma.eval.protocol import EvalReport
from ctma.experiments.backends import GridError, run_groups
from ctma.games.crossing.paper.presets import PRESETS
from ctma.games.crossing.paper.reproduce import run_group
from ctma.io.checkpoint import load_checkpoint
from ctma.io.runs import RunDir
from ctma.training.config import TrainConfig

SEEDS = (11, 12)
EPISODES = 6
EVAL_EPISODES = 2


def tiny_group(preset: str) -> TrainConfig:
    """A real preset's group (one run per seed) at a tiny budget, with a tiny evaluation."""
    data = copy.deepcopy(PRESETS[preset])
    data.update(name=f"{preset}_grid", episodes=EPISODES, steps=20, checkpoint_every=2)
    data["learn"].pop("episodes", None)
    evaluation = {**data["evaluation"], "episodes": EVAL_EPISODES, "steps": 20}
    if evaluation["kind"] == "followers":
        evaluation["trajectories"] = ["T8"]
    data["evaluation"] = evaluation
    data["runs"] = [{"label": f"{preset}_s{seed}", "seed": seed} for seed in SEEDS]
    return build(TrainConfig, data)


GROUPS = (tiny_group("baseline_t1.0_300"), tiny_group("traj_T8_t1.5"))


def grid_tasks(out: Path) -> list[dict[str, Any]]:
    return [{"config": config, "out": out, "eval_episodes": EVAL_EPISODES} for config in GROUPS]


# ------------------------------------------------------------------------------------------ comparisons


def _metrics(run: RunDir) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in run.read_metrics()]


def _report(path: str | Path) -> dict[str, Any]:
    data = EvalReport.from_json(path).model_dump()
    for case in data["cases"]:
        case.pop("seconds", None)  # wall time
    return data


Reports = list[dict[str, dict[int, str]]]  # run_group's result per group: label -> episode -> report path


def assert_same_grid(results: Reports, reference: Reports) -> None:
    """Same runs, checkpoints and reports: metrics, every checkpoint's tensors and every report are equal."""
    assert [{k: sorted(v) for k, v in r.items()} for r in results] == [
        {k: sorted(v) for k, v in r.items()} for r in reference
    ]
    for config in GROUPS:
        label = config.run_labels()[0]
        ours = RunDir(Path(next(r for r in results if label in r)[label][EPISODES]).parents[1])
        theirs = RunDir(Path(next(r for r in reference if label in r)[label][EPISODES]).parents[1])
        assert ours.path != theirs.path
        assert _metrics(ours) == _metrics(theirs)
        assert sorted(ours.checkpoints()) == sorted(theirs.checkpoints()) == [2, 4, 6]
        for episode, path in ours.checkpoints().items():
            a = load_checkpoint(path)[0]["trainer"]["tensors"]
            b = load_checkpoint(theirs.checkpoints()[episode])[0]["trainer"]["tensors"]
            assert a.keys() == b.keys()
            assert all(torch.equal(a[key], b[key]) for key in a), (config.name, episode)
    for result, expected in zip(results, reference, strict=True):
        for label, by_episode in result.items():
            for episode, path in by_episode.items():
                assert _report(path) == _report(expected[label][episode]), (label, episode)


def _snapshot(root: Path) -> dict[str, tuple[int, int, int]]:
    """Every file under ``root`` with its inode, size and modification time (a rewrite changes them).

    Run-directory lock files are left out: taking a lock is not work, and may touch its file.
    """
    return {
        str(p.relative_to(root)): (p.stat().st_ino, p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.suffix != ".lock"
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Reports:
    """The grid trained without interruption, in this process (the local backend's default)."""
    return run_groups(run_group, grid_tasks(tmp_path_factory.mktemp("reference")))


# ------------------------------------------------------------------------------------------ local backend


def square_in(x: int) -> tuple[int, int, int]:
    return x * x, os.getpid(), torch.get_num_threads()


def fail_on_two(x: int) -> int:
    if x == 2:
        raise ValueError("two is not allowed")
    return x


def test_local_pool_keeps_task_order_one_thread_per_task() -> None:
    tasks = [{"x": x} for x in range(5)]
    here = run_groups(square_in, tasks)
    assert [(value, pid) for value, pid, _ in here] == [(x * x, os.getpid()) for x in range(5)]
    assert {threads for *_, threads in here} == {1}
    pooled = run_groups(square_in, tasks, jobs=2)
    assert [value for value, _, _ in pooled] == [x * x for x in range(5)]
    assert os.getpid() not in {pid for _, pid, _ in pooled} and {t for *_, t in pooled} == {1}


def test_a_failed_task_is_named_after_the_others_finished() -> None:
    with pytest.raises(GridError, match=r"1 of 4 tasks failed") as caught:
        run_groups(fail_on_two, [{"x": x} for x in range(4)])
    assert list(caught.value.failures) == ["task 2"]
    assert "ValueError: two is not allowed" in str(caught.value)
    assert caught.value.results == [0, 1, None, 3]


def test_local_grid_equals_the_reference_and_a_rerun_skips_it(
    tmp_path: Path, reference: Reports
) -> None:
    results = run_groups(run_group, grid_tasks(tmp_path), jobs=2)
    assert_same_grid(results, reference)
    before = _snapshot(tmp_path)
    assert run_groups(run_group, grid_tasks(tmp_path)) == results
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"backend": "dask"}, "unknown backend 'dask'; allowed: local, ray"),
        ({"jobs": 0}, "jobs must be an integer >= 1"),
        ({"address": "auto"}, "an address ('auto') is for the ray backend"),
        ({"backend": "ray", "max_retries": -1}, "max_retries must be >= 0"),
    ],
)
def test_bad_arguments_are_one_line_errors(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        run_groups(square_in, [{"x": 1}], **kwargs)


def test_ray_backend_without_ray_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ConfigError, match=r'^the ray backend needs Ray: pip install "ctma\[ray\]"$'):
        run_groups(square_in, [{"x": 1}], backend="ray")


# ------------------------------------------------------------------------------------------ ray backend


@pytest.fixture(scope="module")
def ray_cluster() -> Iterator[Any]:
    """One small local Ray for the module's tests (run_groups reuses a Ray this process initialised)."""
    ray = pytest.importorskip("ray", reason="the Ray tests need the ray extra: pip install 'ctma[ray]'")
    # The helpers below live in this test module, which Ray's workers cannot import: ship them by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    # One logical GPU (Ray does not check that it exists): the GPU-reservation test schedules on it.
    ray.init(
        address="local", num_cpus=2, num_gpus=1, include_dashboard=False, object_store_memory=200 * 1024**2,
        logging_level="WARNING",
    )
    try:
        yield ray
    finally:
        ray.shutdown()
        ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def train_group_stalling_once(attempts: str, stall: str | None, **task: Any) -> dict[str, dict[int, str]]:
    """``run_group`` that records each attempt's pid; group ``stall`` first hangs after its first checkpoint.

    The hang (before training episode 3: checkpoint 2 is saved, episode 2 is logged but not checkpointed)
    stands for a long run; the test kills the worker there with SIGKILL.
    """
    name = task["config"].name
    directory = Path(attempts)
    first = not any(directory.glob(f"{name}.*"))
    (directory / f"{name}.{os.getpid()}").write_text("")
    if name == stall and first:
        import ctma.training.run as train_module

        build = train_module.build_trainer

        def build_stalling(*args: Any, **kwargs: Any) -> Any:
            trainer = build(*args, **kwargs)
            train_episode, calls = trainer.train_episode, [0]

            def stall_before_episode_3() -> Any:
                if calls[0] == 3:
                    (directory / "stalled.tmp").write_text(str(os.getpid()))
                    os.replace(directory / "stalled.tmp", directory / "stalled")  # seen whole or not at all
                    time.sleep(600)
                calls[0] += 1
                return train_episode()

            trainer.train_episode = stall_before_episode_3
            return trainer

        train_module.build_trainer = build_stalling
    return run_group(**task)


def _attempt_pids(attempts: Path, name: str) -> set[int]:
    return {int(p.name.rsplit(".", 1)[1]) for p in attempts.glob(f"{name}.*")}


def test_ray_grid_survives_a_killed_worker_and_equals_the_local_run(
    ray_cluster: Any, tmp_path: Path, reference: Reports
) -> None:
    out, attempts = tmp_path / "grid", tmp_path / "attempts"
    attempts.mkdir()
    killed = GROUPS[1].name
    tasks = [{**task, "attempts": str(attempts), "stall": killed} for task in grid_tasks(out)]
    finished: dict[str, Any] = {}

    def drive() -> None:
        try:
            finished["results"] = run_groups(
                train_group_stalling_once, tasks, backend="ray", max_retries=2, shared_dir=out
            )
        except BaseException as error:  # noqa: BLE001 - re-raised by the test below
            finished["error"] = error

    driver = threading.Thread(target=drive)
    driver.start()
    stalled = attempts / "stalled"
    deadline = time.monotonic() + 120
    while not stalled.is_file() and time.monotonic() < deadline and driver.is_alive():
        time.sleep(0.05)
    assert stalled.is_file(), finished.get("error", "the group never reached its first checkpoint")
    run = RunDir.open(out / killed)
    assert sorted(run.checkpoints()) == [2]  # mid-run: one checkpoint of three
    first_checkpoint = _snapshot(run.checkpoint_dir)
    os.kill(int(stalled.read_text()), signal.SIGKILL)
    driver.join(timeout=180)
    assert not driver.is_alive(), "the grid did not finish after the kill"
    if "error" in finished:
        raise finished["error"]
    # The killed group ran twice (two worker pids), the other once; the retry resumed from checkpoint 2
    # instead of starting over: that file is the very one written before the kill.
    assert len(_attempt_pids(attempts, killed)) == 2
    assert len(_attempt_pids(attempts, GROUPS[0].name)) == 1
    after = _snapshot(run.checkpoint_dir)
    assert {name: after.get(name) for name in first_checkpoint} == first_checkpoint
    assert_same_grid(finished["results"], reference)
    assert not list(out.glob(".ctma-shared-*"))  # the shared-directory marker is cleaned up


def test_ray_rerun_of_a_finished_grid_retrains_nothing(
    ray_cluster: Any, tmp_path: Path, reference: Reports
) -> None:
    results = run_groups(run_group, grid_tasks(tmp_path), backend="ray", shared_dir=tmp_path)
    assert_same_grid(results, reference)
    before = _snapshot(tmp_path)
    assert run_groups(run_group, grid_tasks(tmp_path), backend="ray", jobs=1, shared_dir=tmp_path) == results
    assert _snapshot(tmp_path) == before  # no checkpoint, metric row or report rewritten


def count_then_fail(attempts: str) -> None:
    with open(attempts, "a") as handle:
        handle.write("x")
    raise ValueError("bad input is not retried")


def test_ray_does_not_retry_the_functions_own_errors(ray_cluster: Any, tmp_path: Path) -> None:
    counter = tmp_path / "attempts"
    with pytest.raises(GridError, match="ValueError: bad input is not retried"):
        run_groups(count_then_fail, [{"attempts": str(counter)}], backend="ray", max_retries=3)
    assert counter.read_text() == "x"


def reserved_gpus() -> float:
    import ray

    return float(ray.get_runtime_context().get_assigned_resources().get("GPU", 0.0))


def test_ray_tasks_reserve_the_gpus_asked_for(ray_cluster: Any) -> None:
    assert run_groups(reserved_gpus, [{}, {}], backend="ray", gpus_per_task=0.5) == [0.5, 0.5]
    assert run_groups(reserved_gpus, [{}], backend="ray") == [0.0]


def test_reproduce_reserves_a_gpu_per_group_for_cuda_on_ray_only() -> None:
    from ctma.games.crossing.paper.reproduce import _gpus_per_task

    # The driver of a cluster may have no GPU: on Ray only the name is checked, the workers resolve it.
    assert _gpus_per_task("ray", "cuda", None) == 1.0
    assert _gpus_per_task("ray", "cuda:1", 0.25) == 0.25
    assert _gpus_per_task("ray", "auto", None) == 0.0
    assert _gpus_per_task("local", "cpu", None) == 0.0
    with pytest.raises(ConfigError, match="device must be one of auto, cpu, cuda"):
        _gpus_per_task("ray", "gpu", None)
    with pytest.raises(ConfigError, match="gpus_per_task is for --backend ray"):
        _gpus_per_task("local", "cpu", 1.0)
    with pytest.raises(ConfigError, match="gpus_per_task must be >= 0"):
        _gpus_per_task("ray", "cuda", -1.0)
    if not torch.cuda.is_available():  # locally a missing GPU is refused before anything is written
        with pytest.raises(ConfigError, match="no CUDA GPU is available"):
            _gpus_per_task("local", "cuda", None)


def test_a_node_that_does_not_see_the_shared_directory_refuses_the_task(tmp_path: Path) -> None:
    # What a Ray task runs first on its node: here the driver's marker is absent, as on a node whose output
    # directory is a local disk rather than the shared file system.
    from ctma.experiments.backends import SharedDirError, _call_on_ray

    marker = tmp_path / ".ctma-shared-abc"
    with pytest.raises(SharedDirError, match="is not the driver's directory on node .*shared by all nodes"):
        _call_on_ray(square_in, {"x": 3}, (str(marker), "abc"))
    marker.write_text("abc")
    assert _call_on_ray(square_in, {"x": 3}, (str(marker), "abc"))[0] == 9
