"""The describer trained in a second process beside the other stages.

Switched on by ``trainer.parallel_describer``.

The describer reads only the annotated episodes and the tokenizer, none of the other stages'
outputs, so it can train while the separator, segmentation, skill VAE and prior train in the
main process. On a CPU that halves the threads each process uses: small models gain more from
a second process than from a second thread. The child logs through the parent's ``slhsp``
logger (its lines prefixed ``describer:``) and writes its own entry of ``metrics.json``; a
failure in it is raised in the parent once the other stages are done.
"""

from __future__ import annotations

import logging
import multiprocessing
import queue
import threading
from dataclasses import dataclass
from logging.handlers import QueueHandler
from pathlib import Path
from typing import Any

import torch

from slhsp.config import Config
from slhsp.log import LOGGER

STAGE = "describer"


class ParallelStageError(RuntimeError):
    """The describer process failed (its error is in the message)."""


@dataclass
class DescriberProcess:
    """A running describer process, its log relay and its result queue."""

    process: Any
    logs: Any
    results: Any
    relay: threading.Thread

    def wait(self) -> None:
        """Wait for the process; raise :class:`ParallelStageError` if it failed."""
        self.process.join()
        self.logs.put(None)
        self.relay.join()
        try:
            error = self.results.get(timeout=10)
        except queue.Empty:  # killed before it could say
            error = None
        if error is not None or self.process.exitcode != 0:
            why = error or f"exit code {self.process.exitcode}"
            raise ParallelStageError(f"the describer process failed: {why}")

    def stop(self) -> None:
        """End the process (after an error or Ctrl-C in the parent) and its log relay."""
        if self.process.is_alive():
            self.process.join(timeout=30)  # Ctrl-C reached it too: let it checkpoint
        if self.process.is_alive():
            self.process.terminate()
            self.process.join()
        self.logs.put(None)
        self.relay.join(timeout=5)


def split_threads(total: int) -> tuple[int, int]:
    """(main process, describer process) torch threads out of ``total`` (both >= 1)."""
    child = max(1, total // 2)
    return max(1, total - child), child


def start_describer(config: Config, folder: Path, threads: int) -> DescriberProcess:
    """Start training the describer of the run in ``folder`` in a new process."""
    context = multiprocessing.get_context("spawn")  # a forked torch thread pool can hang
    logs, results = context.Queue(), context.Queue()
    child_config = config.model_copy(
        update={"trainer": config.trainer.model_copy(
            update={"num_threads": threads, "progress": False, "parallel_describer": False}
        )}
    )  # fmt: skip
    process = context.Process(
        target=_describer_main,
        args=(child_config.model_dump(mode="json"), str(folder), logs, results),
        name="slhsp-describer",
    )
    process.start()
    relay = threading.Thread(target=_relay, args=(logs,), daemon=True)
    relay.start()
    return DescriberProcess(process, logs, results, relay)


def _relay(logs: Any) -> None:
    while True:
        record = logs.get()
        if record is None:
            return
        if LOGGER.isEnabledFor(record.levelno):  # the parent's level (`slhsp -q`) applies
            LOGGER.handle(record)


def _describer_main(config: dict[str, Any], folder: str, logs: Any, results: Any) -> None:
    from slhsp.training.stages import run_stages

    logger = logging.getLogger("slhsp")
    logger.handlers = [QueueHandler(logs)]
    logger.setLevel(logging.INFO)
    logger.propagate = False
    torch.set_num_threads(config["trainer"]["num_threads"])
    error = None
    try:
        run_stages(Config.model_validate(config), folder, [STAGE], record=False,
                   log=lambda line: logger.info(f"{STAGE}: {line}"))  # fmt: skip
    except KeyboardInterrupt:
        error = "interrupted"
    except Exception as failure:  # reported by the parent, with the child's message
        error = f"{type(failure).__name__}: {failure}"
    results.put(error)
    if error is not None:
        raise SystemExit(1)
