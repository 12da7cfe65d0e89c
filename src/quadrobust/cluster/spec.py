"""What `--cluster` names: a LocalCluster, a running scheduler, or a dask-jobqueue cluster file.

Reading and checking it needs no Dask, so a bad value is refused (exit 2) before anything is
imported, connected or written.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from quadrobust.config import StrictModel, read_toml, validate
from quadrobust.errors import ConfigError

OPTION = "--cluster"
MAX_LOCAL_WORKERS = 256
CONNECT_TIMEOUT_S = 10.0  # a scheduler address that does not answer in this time is refused
ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._\-]+):\d{1,5}$")
EXPECTED = ("expected local:N (N worker processes on this machine), tcp://HOST:PORT (a running "
            "Dask scheduler) or the path of a TOML file describing a SLURM/PBS cluster "
            "(docs/cluster.md)")


class Jobqueue(StrictModel):
    """[cluster] of a cluster file: the batch jobs dask-jobqueue submits, each running
    `processes` Dask workers that share its cores (docs/cluster.md)."""

    system: Literal["slurm", "pbs", "sge", "lsf"]
    jobs: int = Field(ge=1, le=10_000, description="batch jobs to submit")
    cores: int = Field(ge=1, le=4096, description="cores per job")
    memory: str = Field(description="memory per job, e.g. '64GB'")
    walltime: str = Field(pattern=r"^(\d+-)?\d{1,3}:\d{2}(:\d{2})?$",
                          description="HH:MM:SS (or D-HH:MM:SS on SLURM)")
    processes: int = Field(1, ge=1, le=4096, description="Dask worker processes per job")
    queue: str | None = None
    account: str | None = None
    interface: str | None = None
    local_directory: str | None = None
    python: str | None = None
    job_script_prologue: list[str] = []
    job_extra_directives: list[str] = []

    @field_validator("memory")
    @classmethod
    def _memory(cls, v: str) -> str:
        if not re.fullmatch(r"\d+(\.\d+)?\s*(B|kB|KB|MB|GB|TB|KiB|MiB|GiB|TiB)", v.strip()):
            raise ValueError("expected an amount such as '64GB' or '500MiB'")
        return v

    @field_validator("processes")
    @classmethod
    def _processes(cls, v: int, info) -> int:  # type: ignore[no-untyped-def]
        cores = info.data.get("cores")
        if cores is not None and v > cores:
            raise ValueError(f"{v} worker processes cannot share {cores} cores")
        return v


class ClusterFile(StrictModel):
    cluster: Jobqueue


@dataclass(frozen=True)
class ClusterSpec:
    """A parsed --cluster: kind 'local' (workers), 'address' or 'jobqueue' (config, source)."""

    kind: Literal["local", "address", "jobqueue"]
    text: str
    workers: int = 0
    address: str = ""
    jobqueue: Jobqueue | None = None


def parse_cluster(text: str | None) -> ClusterSpec | None:
    """The --cluster value, checked; None without one (everything runs in this process)."""
    if text is None:
        return None
    value = text.strip()
    if value.startswith("local:"):
        n = value[len("local:"):]
        if not re.fullmatch(r"[0-9]{1,4}", n) or not 1 <= int(n) <= MAX_LOCAL_WORKERS:
            raise ConfigError(OPTION, f"local:N needs a whole number of worker processes from 1 "
                              f"to {MAX_LOCAL_WORKERS}, got '{text}'")
        return ClusterSpec("local", value, workers=int(n))
    if "://" in value:
        if not ADDRESS.match(value) or not 0 < int(value.rsplit(":", 1)[1]) < 65536:
            raise ConfigError(OPTION, f"a scheduler address is tcp://HOST:PORT (port 1-65535), "
                              f"got '{text}'")
        return ClusterSpec("address", value, address=value)
    path = Path(value)
    if path.suffix.lower() != ".toml":
        raise ConfigError(OPTION, f"{EXPECTED}; got '{text}'")
    data = read_toml(path)
    if set(data) != {"cluster"}:
        raise ConfigError(str(path), f"expected one table [cluster], found {sorted(data) or 'none'}")
    parsed = validate(ClusterFile, data, str(path))
    return ClusterSpec("jobqueue", value, jobqueue=parsed.cluster)


def strip_cluster_option(words: list[str]) -> list[str]:
    """A command line without the options that say only where and how a job runs (--cluster,
    --threads, --chunk, --out/-o, --overwrite): those never change a result, so the command
    recorded in the output folder is the same wherever it ran (docs/cluster.md)."""
    with_value = ("--cluster", "--threads", "--chunk", "--out", "-o")
    flags = ("--overwrite",)
    out: list[str] = []
    skip = False
    for w in words:
        if skip:
            skip = False
            continue
        if w in with_value:
            skip = True
            continue
        if w in flags or any(w.startswith(o + "=") for o in with_value if o.startswith("--")):
            continue
        out.append(w)
    return out
