"""Online evaluation over worker processes, with results that do not depend on their number.

The work (episodes for tasks, subtask jobs for subtasks) is cut into fixed chunks of
``batch_size`` consecutive items; each chunk is one lockstep batch (one batched network call per
step for all its running episodes). With ``workers`` > 1, spawned worker processes take chunks
from a queue as they become free; each loads the episodes, the policy and its environments once
(ALFRED: one scene library per worker), runs torch with one thread, and reports every finished
episode to the parent's progress bar. Results are merged in chunk order, and a chunk is the
same computation in any process (one torch thread everywhere; a sampling policy's generator is
reseeded per chunk), so the outcomes are identical for any number of workers.

The policy and environments are given as picklable factories (``make_policy()``,
``make_envs(count)``), e.g. :class:`RunPolicy` and
:class:`~slhsp.evaluation.environments.EnvironmentSpec`.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import queue
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import torch
from tqdm.auto import tqdm

from slhsp.config import AgentConfig
from slhsp.data.episode import Episode
from slhsp.envs.base import Environment
from slhsp.evaluation.metrics import SubtaskOutcome, TaskOutcome
from slhsp.evaluation.online import OnDone, run_subtasks, run_tasks, subtask_jobs
from slhsp.evaluation.supervision import Oracles

Kind = Literal["tasks", "subtasks"]
Outcome = TaskOutcome | SubtaskOutcome
PolicyFactory = Callable[[], Any]
EnvFactory = Callable[[int], list[Environment]]
POLL_SECONDS = 1.0


@dataclass(frozen=True)
class EpisodeSource:
    """Where workers get the episodes: a store file (first ``limit``) or the episodes;
    ``step_templates``: what gives a stored episode the run's plan texts (``data.step_texts``)."""

    store: Path | None = None
    limit: int | None = None
    episodes: tuple[Episode, ...] | None = None
    step_templates: Callable[[Episode], Episode] | None = None

    def load(self) -> list[Episode]:
        """The episodes (read from the store each time it is called)."""
        if self.episodes is not None:
            return list(self.episodes[: self.limit])
        if self.store is None:
            raise ValueError("an EpisodeSource needs a store or episodes")
        from slhsp.data.store import load_episodes

        episodes = load_episodes(self.store)[: self.limit]
        templates = self.step_templates
        return episodes if templates is None else [templates(e) for e in episodes]


@dataclass(frozen=True)
class RunPolicy:
    """Loads the agent of a run folder (``slhsp.methods.load_policy``) in each worker;
    ``given_plans``: without its planner, to follow the plan oracle's plans (the describer
    need not be trained)."""

    run_dir: str
    with_planner: bool = True
    device: str = "cpu"
    agent: AgentConfig | None = None
    given_plans: bool = False

    def __call__(self) -> Any:
        """The loaded policy."""
        from slhsp.methods import load_policy

        policy = load_policy(self.run_dir, self.device, self.agent, self.with_planner)
        follow = getattr(policy, "follow_given_plans", None)
        if self.given_plans and follow is not None:
            follow()
        return policy


@dataclass(frozen=True)
class OnlineJob:
    """What each chunk runs: tasks or subtasks, with or without the navigator and oracles."""

    kind: Kind
    navigate: bool = False
    batch_size: int = 64
    max_subtask_steps: int | None = None  # None: the policy's config, else AgentConfig's
    seed: int = 0
    oracles: tuple[str, ...] = ()  # supervision.ORACLES (whole tasks only)

    def __post_init__(self) -> None:
        if self.kind not in ("tasks", "subtasks"):
            raise ValueError(f"unknown online evaluation {self.kind!r}: tasks or subtasks")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {self.batch_size}")
        Oracles.parse(self.oracles)
        if self.oracles and self.kind != "tasks":
            raise ValueError("oracles apply to whole tasks only (not to subtask evaluation)")


def work_items(kind: Kind, episodes: Sequence[Episode]) -> list[Any]:
    """The units of work: episodes (tasks) or every subtask of every episode (subtasks)."""
    return list(episodes) if kind == "tasks" else subtask_jobs(episodes)


def run_chunk(
    policy: Any,
    envs: Sequence[Environment],
    items: Sequence[Any],
    chunk: int,
    job: OnlineJob,
    on_done: OnDone | None = None,
) -> list[Outcome]:
    """Run chunk number ``chunk`` of ``items`` as one lockstep batch."""
    part = items[chunk * job.batch_size : (chunk + 1) * job.batch_size]
    generator = getattr(policy, "generator", None)
    if isinstance(generator, torch.Generator):
        generator.manual_seed(job.seed * 1_000_003 + chunk)
    if job.kind == "tasks":
        return list(
            run_tasks(policy, envs, part, job.navigate, on_done, Oracles.parse(job.oracles))
        )
    limit = job.max_subtask_steps or _policy_subtask_limit(policy)
    return list(run_subtasks(policy, envs, part, limit, job.navigate, on_done))


def _policy_subtask_limit(policy: Any) -> int:
    config = getattr(policy, "config", None)
    limit = getattr(config, "max_subtask_steps", None)
    return int(limit) if limit else AgentConfig().max_subtask_steps


def run_online(
    make_policy: PolicyFactory,
    make_envs: EnvFactory,
    source: EpisodeSource,
    job: OnlineJob,
    workers: int = 1,
    progress: bool = True,
) -> list[Outcome]:
    """Every chunk's outcomes, in item order, in this process or in ``workers`` processes."""
    episodes = source.load()
    total = len(work_items(job.kind, episodes))
    chunks = -(-total // job.batch_size)
    unit = "episode" if job.kind == "tasks" else "subtask"
    label = f"{job.kind}{' +nav' if job.navigate else ''}"
    if job.oracles:
        label += f" oracle {Oracles.parse(job.oracles).label}"
    bar = tqdm(total=total, desc=label, unit=unit, disable=not progress, dynamic_ncols=True)
    with bar:
        if workers <= 1 or chunks <= 1:
            with _one_thread():
                policy = make_policy()
                envs = make_envs(min(job.batch_size, max(total, 1)))
                items = work_items(job.kind, episodes)
                results = [
                    run_chunk(policy, envs, items, k, job, bar.update) for k in range(chunks)
                ]
        else:
            results = _in_workers(make_policy, make_envs, source, job, chunks, workers, bar)
    return [outcome for chunk in results for outcome in chunk]


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _in_workers(
    make_policy: PolicyFactory,
    make_envs: EnvFactory,
    source: EpisodeSource,
    job: OnlineJob,
    chunks: int,
    workers: int,
    bar: Any,
) -> list[list[Outcome]]:
    context = multiprocessing.get_context("spawn")
    tasks: Any = context.Queue()
    results: Any = context.Queue()
    for chunk in range(chunks):
        tasks.put(chunk)
    count = min(workers, chunks)
    for _ in range(count):
        tasks.put(None)
    processes = [
        context.Process(
            target=_worker,
            args=(make_policy, make_envs, source, job, tasks, results),
            name=f"slhsp-eval-{index}",
            daemon=True,
        )
        for index in range(count)
    ]
    for process in processes:
        process.start()
    done: dict[int, list[Outcome]] = {}

    def handle(message: tuple) -> None:
        if message[0] == "done":
            bar.update(message[1])
        elif message[0] == "chunk":
            done[message[1]] = message[2]
        else:
            raise RuntimeError(f"an evaluation worker failed:\n{message[1]}")

    try:
        while len(done) < chunks:
            try:
                handle(results.get(timeout=POLL_SECONDS))
                continue
            except queue.Empty:
                pass
            failed = [p for p in processes if p.exitcode not in (None, 0)]
            if failed or all(p.exitcode is not None for p in processes):
                with contextlib.suppress(queue.Empty):  # what they sent before ending
                    while len(done) < chunks:
                        handle(results.get(timeout=POLL_SECONDS))
                if len(done) < chunks:
                    codes = ", ".join(f"{p.name}: exit {p.exitcode}" for p in processes)
                    raise RuntimeError(
                        f"evaluation worker(s) ended with {chunks - len(done)} chunk(s) not done "
                        f"({codes})"
                    )
    finally:
        for process in processes:
            if process.is_alive() and len(done) < chunks:
                process.terminate()
            process.join(timeout=30)
    return [done[chunk] for chunk in range(chunks)]


def _worker(
    make_policy: PolicyFactory,
    make_envs: EnvFactory,
    source: EpisodeSource,
    job: OnlineJob,
    tasks: Any,
    results: Any,
) -> None:
    """A worker process: load once, then run chunks from ``tasks`` until the end marker."""
    try:
        torch.set_num_threads(1)
        episodes = source.load()
        items = work_items(job.kind, episodes)
        policy = make_policy()
        envs = make_envs(min(job.batch_size, max(len(items), 1)))
        while True:
            chunk = tasks.get()
            if chunk is None:
                break
            outcomes = run_chunk(
                policy, envs, items, chunk, job, lambda n: results.put(("done", n))
            )
            results.put(("chunk", chunk, outcomes))
    except BaseException:  # reported to the parent, which raises it
        results.put(("error", traceback.format_exc()))
