"""Studies on a Dask cluster: `--cluster local:N | tcp://HOST:PORT | FILE.toml` (docs/cluster.md).

spec.py reads the option (no Dask needed); connect.py opens the cluster, checks every worker
runs the same code and loads the job's plugins there; executor.py hands packed batches to the
workers (or flies them in this process without a cluster); tasks.py is what a worker runs.
"""
