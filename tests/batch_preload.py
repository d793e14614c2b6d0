"""Worker preload of the batch tests' Dask clusters (``dask worker --preload``).

Wraps the job runner of :mod:`facers.batch_worker` so that each job appends ``start <output>
<pid>`` and ``end <output> <pid>`` to ``$FACERS_TEST_JOB_LOG`` (how often each job ran, and
where), and a job whose output file is named ``poison*`` SIGKILLs its own worker process each
time it runs (a job that keeps killing workers, as one running out of memory would). Jobs run
unchanged otherwise.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any

import facers.batch_worker as batch_worker

_execute = batch_worker._execute


def _log(event: str, task: Any) -> None:
    path = os.environ.get("FACERS_TEST_JOB_LOG")
    if path:
        with open(path, "a", encoding="utf-8") as fh:  # one short write: lines do not mix
            fh.write(f"{event} {Path(task.output).name} {os.getpid()}\n")


def _logged(task: Any) -> None:
    _log("start", task)
    if Path(task.output).name.startswith("poison"):
        os.kill(os.getpid(), signal.SIGKILL)
    _execute(task)
    _log("end", task)


def dask_setup(worker: Any) -> None:
    batch_worker._execute = _logged
