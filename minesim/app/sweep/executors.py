"""Executors: where the runs of a sweep execute. The protocol is one method,
``run(jobs, fn) -> Iterator[RunOutcome]``, yielding each outcome as its run finishes (in
finish order; the aggregate sorts). An executor never changes a result: every run is the
same single-threaded function of its job.

* :class:`LocalPool` — a process pool on this machine (spawned workers, one run per worker
  at a time, every numeric library pinned to one thread so N workers use N cores).
* :class:`RayExecutor` — the same runs as Ray tasks on an existing cluster (``ray start``,
  KubeRay) or a local one, each task declaring the CPUs and memory a run needs.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Protocol

from minesim.app.sweep.jobs import STATUS_FAILED, RunJob, RunOutcome
from minesim.app.sweep.spec import Resources
from minesim.errors import MinesimError

# One thread per worker for every library that would start a pool of its own: OpenMP,
# OpenBLAS, MKL, numexpr, and Mesa's llvmpipe (MuJoCo's offscreen renderer under EGL/OSMesa).
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "LP_NUM_THREADS": "1",
}

RunFn = Callable[[RunJob], RunOutcome]


class ExecutorError(MinesimError):
    """An executor cannot start (no such cluster, Ray not installed, bad worker count)."""


class Executor(Protocol):
    def run(self, jobs: Sequence[RunJob], fn: RunFn) -> Iterator[RunOutcome]: ...


def pin_threads() -> None:
    """Pin this process's numeric libraries to one thread. The environment variables only
    work before numpy / cv2 / mujoco load, so the pool sets them in the workers' inherited
    environment too (:func:`_thread_env`); OpenCV's pool is set here at run time."""
    os.environ.update(THREAD_ENV)
    import cv2

    cv2.setNumThreads(1)


@contextlib.contextmanager
def _thread_env() -> Iterator[None]:
    """THREAD_ENV in os.environ while the pool spawns its workers (they inherit it before
    their first import), the parent's own values restored after."""
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update(THREAD_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _lost(job: RunJob, why: str) -> RunOutcome:
    """A run whose worker died: reported failed, nothing written (the next sweep redoes it)."""
    info = {"scenario": job.scenario_name, "seed": job.seed, "overrides": dict(job.overrides)}
    return RunOutcome(job.run_id, STATUS_FAILED, why, 0.0, 0.0, 0.0, info)


class LocalPool:
    """``workers`` spawned processes, each running one run at a time."""

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ExecutorError(f"--workers must be at least 1, got {workers}")
        self.workers = workers

    def describe(self) -> str:
        return f"local pool, {self.workers} worker{'s' if self.workers > 1 else ''}"

    def run(self, jobs: Sequence[RunJob], fn: RunFn) -> Iterator[RunOutcome]:
        if not jobs:
            return
        ctx = multiprocessing.get_context("spawn")
        with _thread_env():
            pool = ProcessPoolExecutor(
                max_workers=min(self.workers, len(jobs)), mp_context=ctx, initializer=pin_threads
            )
        try:
            with _thread_env():  # workers spawn as the first tasks are submitted
                pending = {pool.submit(fn, job): job for job in jobs}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    job = pending.pop(future)
                    try:
                        yield future.result()
                    except BrokenProcessPool as err:
                        yield _lost(job, f"worker process died: {err}")
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _ray():
    try:
        import ray
    except ImportError:
        raise ExecutorError(
            "--ray needs Ray: pip install 'minesim-localizer[cluster]' (or ray>=2.40)"
        ) from None
    return ray


_PROBE = "import ray; ray.init(address={a!r}, include_dashboard=False, logging_level='ERROR');" \
    " print('cpus', ray.cluster_resources().get('CPU', 0))"


def check_address(address: str, timeout_s: float = 5.0, probe_timeout_s: float = 60.0) -> None:
    """A Ray cluster answers at ``address`` ("auto": this node's; HOST:PORT: a head
    node's GCS), else ExecutorError naming it. HOST:PORT must accept a TCP connection
    within ``timeout_s``; then (a port that answers need not be Ray's, and ray.init would
    wait minutes on it) a throwaway interpreter must connect within ``probe_timeout_s``."""
    if address != "auto":
        host, sep, port = address.rpartition(":")
        if not sep or not port.isdigit() or not host:
            raise ExecutorError(f"--ray {address}: expected auto or HOST:PORT")
        try:
            with socket.create_connection((host, int(port)), timeout=timeout_s):
                pass
        except OSError as err:
            raise ExecutorError(
                f"--ray {address}: no Ray cluster answers there ({err.strerror or err})"
            ) from None
    try:
        done = subprocess.run(
            [sys.executable, "-c", _PROBE.format(a=address)],
            capture_output=True, text=True, timeout=probe_timeout_s, check=False,
        )
    except subprocess.TimeoutExpired:
        raise ExecutorError(
            f"--ray {address}: something answers there but no Ray cluster connected within"
            f" {probe_timeout_s:.0f} s"
        ) from None
    if done.returncode != 0 or "cpus" not in done.stdout:
        lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
        why = lines[-1] if lines else f"exit status {done.returncode}"
        raise ExecutorError(f"--ray {address}: cannot connect: {why}")


class RayExecutor:
    """Runs as Ray tasks on the cluster at ``address`` ("auto": the one on this node, as
    ``ray start`` left it or RAY_ADDRESS names; HOST:PORT: a head node's GCS). Connects in
    :meth:`connect` (before any run starts); each task declares ``resources``."""

    def __init__(self, address: str, resources: Resources | None = None) -> None:
        self.address = address
        self.resources = resources if resources is not None else Resources()
        self._connected_here = False

    def describe(self) -> str:
        return f"Ray cluster at {self.address}"

    def connect(self) -> None:
        """Connect to the cluster, or ExecutorError with one line saying why not."""
        ray = _ray()
        if ray.is_initialized():
            return
        check_address(self.address)
        try:
            ray.init(
                address=self.address,
                include_dashboard=False,
                log_to_driver=False,
                logging_level="ERROR",
                runtime_env={"env_vars": dict(THREAD_ENV)},
            )
        except (ConnectionError, RuntimeError, TimeoutError, ValueError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise ExecutorError(f"--ray {self.address}: cannot connect: {first}") from None
        self._connected_here = True

    def close(self) -> None:
        if self._connected_here:
            _ray().shutdown()
            self._connected_here = False

    def run(self, jobs: Sequence[RunJob], fn: RunFn) -> Iterator[RunOutcome]:
        ray = _ray()
        self.connect()
        task = ray.remote(
            num_cpus=self.resources.cpus,
            memory=self.resources.memory_mb * 1024 * 1024,
            max_retries=0,
        )(_ray_task)
        pending = {task.remote(fn, job): job for job in jobs}
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    job = pending.pop(ref)
                    try:
                        yield ray.get(ref)
                    except ray.exceptions.RayError as err:  # the worker died, OOM killed
                        line = str(err).strip().splitlines()[0] if str(err).strip() else ""
                        yield _lost(job, f"Ray task lost: {type(err).__name__}: {line}")
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)


def _ray_task(fn: RunFn, job: RunJob) -> RunOutcome:
    pin_threads()  # the runtime env set the variables before the worker's imports
    return fn(job)
