"""Opening the cluster a job runs on, and making every worker fly the same code.

`open_executor(spec, threads, plugins)` is a context manager: without a spec it gives the
in-process executor; with one it starts or reaches the cluster, registers the worker plugin
below (on every worker now and every worker that joins later, a restarted one included), and
closes what it started at the end. Failures to start or reach a cluster are ConfigErrors naming
--cluster (exit 2), raised before the job writes anything.

The worker plugin checks that the worker runs this quadrobust (version and a hash of its
sources), the same NumPy, Numba and Python, on the same machine architecture; loads the job's
plugin files from their text (sent by the client, checked against their SHA-256); and imports
the engine, which loads the kernels from Numba's cache once per worker process.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import platform
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from quadrobust.cluster.executor import DaskExecutor, InProcess
from quadrobust.cluster.spec import CONNECT_TIMEOUT_S, OPTION, ClusterSpec
from quadrobust.errors import ConfigError

EXTRA = "pip install 'quadrobust[cluster]'"
WORKER_BYTES = 400 * 1024**2  # a local worker's engine and a chunk (measured: 283-309 MiB)


def code_identity() -> dict[str, str]:
    """What must be equal on the client and every worker for results to be equal."""
    import numba
    import numpy

    from quadrobust import __version__
    from quadrobust.kernel_cache import source_digest

    return {"quadrobust": __version__, "sources": source_digest(), "numpy": numpy.__version__,
            "numba": numba.__version__, "python": ".".join(map(str, sys.version_info[:2])),
            "machine": platform.machine()}


_LOADED_PLUGINS: set[str] = set()  # digests loaded in this (worker) process


def load_plugin_sources(sources: list[tuple[str, str, bytes]], folder: Path) -> None:
    """Write each plugin (name, sha256, text) under folder and import it, once per process."""
    from quadrobust.control.contract import load_plugin

    for name, digest, text in sources:
        if hashlib.sha256(text).hexdigest() != digest:
            raise RuntimeError(f"plugin {name}: its text does not match its SHA-256")
        if digest in _LOADED_PLUGINS:
            continue
        where = folder / "quadrobust-plugins" / digest[:16]
        where.mkdir(parents=True, exist_ok=True)
        path = where / name
        path.write_bytes(text)
        load_plugin(str(path))
        _LOADED_PLUGINS.add(digest)


def _worker_plugin(expected: dict[str, str], sources: list[tuple[str, str, bytes]]) -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class QuadrobustWorker(WorkerPlugin):
        name = "quadrobust"

        def __init__(self) -> None:
            self.expected, self.sources = expected, sources

        def setup(self, worker: Any) -> None:
            got = code_identity()
            differ = {k: (v, got.get(k)) for k, v in self.expected.items() if got.get(k) != v}
            if differ:
                what = "; ".join(f"{k}: client {a}, worker {b}" for k, (a, b) in differ.items())
                raise RuntimeError(f"worker {worker.address} runs other code than the client "
                                   f"({what}); results would not be the same: install the "
                                   "same quadrobust and dependencies on every worker")
            load_plugin_sources(self.sources, Path(worker.local_directory))
            from quadrobust.control.contract import controller_names
            from quadrobust.engine import simulate  # noqa: F401 - loads the kernels, once

            controller_names()

    return QuadrobustWorker()


def plugin_sources(paths: tuple[str, ...]) -> list[tuple[str, str, bytes]]:
    out = []
    for p in paths:
        text = Path(p).read_bytes()
        out.append((Path(p).name, hashlib.sha256(text).hexdigest(), text))
    return out


def _require_distributed() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ConfigError(OPTION, f"needs Dask distributed, which is not installed: {EXTRA}"
                          ) from None


def jobqueue_cluster(spec: ClusterSpec) -> Any:
    """The dask-jobqueue cluster a cluster file describes, no job submitted yet (its
    `job_script()` is what each batch job runs)."""
    cfg = spec.jobqueue
    assert cfg is not None
    try:
        import dask_jobqueue
    except ImportError:
        raise ConfigError(spec.text, f"a cluster file needs dask-jobqueue: {EXTRA}") from None
    kind = {"slurm": "SLURMCluster", "pbs": "PBSCluster", "sge": "SGECluster",
            "lsf": "LSFCluster"}[cfg.system]
    options = {"cores": cfg.cores, "memory": cfg.memory, "walltime": cfg.walltime,
               "processes": cfg.processes, "job_script_prologue": cfg.job_script_prologue,
               "job_extra_directives": cfg.job_extra_directives}
    for key in ("queue", "account", "interface", "local_directory", "python"):
        value = getattr(cfg, key)
        if value is not None:
            options[key] = value
    try:
        return getattr(dask_jobqueue, kind)(**options)
    except Exception as exc:  # noqa: BLE001 - a refused option: say which
        raise ConfigError(spec.text, f"dask-jobqueue refused the {cfg.system} cluster: "
                          f"{type(exc).__name__}: {exc}") from None


def _answers(address: str) -> None:
    """Open a TCP connection to the scheduler's address (OSError if none answers). On tcp://, a
    Dask scheduler writes its handshake as soon as it accepts; a server that sends nothing
    within the timeout (an HTTP server waiting for a request) is not one, and Dask's own
    connect would wait on it for ever."""
    import socket

    scheme, rest = address.split("://", 1)
    host, port = rest.rsplit(":", 1)
    with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S) as s:
        if scheme != "tcp":
            return  # tls: the client speaks first
        try:
            first = s.recv(1)
        except TimeoutError:
            raise ConfigError(OPTION, f"{address} accepted the connection but sent no Dask "
                              f"handshake within {CONNECT_TIMEOUT_S:g} s: it is not a Dask "
                              "scheduler (check the address and port; a scheduler listens on "
                              "8786 by default)") from None
        if not first:
            raise ConfigError(OPTION, f"{address} accepted the connection and closed it: it is "
                              "not a Dask scheduler (check the address and port)")


def _client(spec: ClusterSpec, stack: contextlib.ExitStack) -> Any:
    """The client of the cluster `spec` names. Never the process's default client: a default
    sets dask's global `scheduler` option, which a Client that fails to connect leaves behind,
    and xarray (NetCDF output) then asks for a scheduler that is not there."""
    from distributed import Client, LocalCluster

    if spec.kind == "address":
        try:
            _answers(spec.address)  # a refused port fails at once, not after Dask's retries
            return stack.enter_context(Client(spec.address, timeout=CONNECT_TIMEOUT_S,
                                              set_as_default=False))
        except ConfigError:
            raise
        except (OSError, TimeoutError) as exc:
            raise ConfigError(OPTION, f"cannot reach a Dask scheduler at {spec.address} within "
                              f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc}); start "
                              "one with `dask scheduler` and workers with `dask worker "
                              "ADDRESS`, or check the address") from None
        except Exception as exc:  # noqa: BLE001 - something answered, but not Dask's protocol
            raise ConfigError(OPTION, f"{spec.address} answered, but not as a Dask scheduler "
                              f"({type(exc).__name__}: {str(exc)[:200]}); check the address "
                              "and port (a scheduler listens on 8786 by default)") from None
    if spec.kind == "local":
        from quadrobust.scenario.compile import check_memory

        check_memory(spec.workers * WORKER_BYTES, OPTION, "",
                     f"{spec.text}: {spec.workers} worker processes (about 400 MiB each)")
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
            os.cpu_count() or 1)
        try:
            cluster = stack.enter_context(LocalCluster(
                n_workers=spec.workers, threads_per_worker=max(1, cores // spec.workers),
                processes=True, dashboard_address=None, silence_logs=logging.ERROR))
        except Exception as exc:  # noqa: BLE001 - out of memory, no processes: say so
            raise ConfigError(OPTION, f"could not start {spec.workers} local worker processes: "
                              f"{type(exc).__name__}: {exc}") from None
    else:
        cluster = stack.enter_context(jobqueue_cluster(spec))
        assert spec.jobqueue is not None
        submit = str(getattr(cluster.job_cls, "submit_command", "") or "").split()
        if submit and shutil.which(submit[0]) is None:  # scale() submits in the background
            raise ConfigError(spec.text, f"'{submit[0]}' is not found on this machine: a "
                              f"{spec.jobqueue.system} cluster file is used where its commands "
                              "are (a login node), with the cluster's Python environment")
        try:
            cluster.scale(jobs=spec.jobqueue.jobs)
        except Exception as exc:  # noqa: BLE001 - no sbatch/qsub on this machine: say so
            raise ConfigError(spec.text, f"could not submit the {spec.jobqueue.system} jobs: "
                              f"{type(exc).__name__}: {exc}") from None
    return stack.enter_context(Client(cluster, set_as_default=False))


@contextlib.contextmanager
def open_executor(spec: ClusterSpec | None, threads: int | None = None,
                  plugins: tuple[str, ...] = ()) -> Iterator[InProcess | DaskExecutor]:
    if spec is None:
        yield InProcess(threads)
        return
    if threads is not None:
        raise ConfigError("--threads", "sets this process's Numba threads; with --cluster each "
                          "worker uses its own (its Dask threads): leave --threads out")
    _require_distributed()
    with contextlib.ExitStack() as stack:
        client = _client(spec, stack)
        try:
            client.register_plugin(_worker_plugin(code_identity(), plugin_sources(plugins)))
        except RuntimeError as exc:
            raise ConfigError(OPTION, str(exc)) from None
        yield DaskExecutor(client, spec.text)
