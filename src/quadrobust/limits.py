"""The bounds every entry point holds its values to: the command line, a study's job file on
resume, the library. One place, so a resumed job is refused exactly what a new one would be."""

MAX_SEED = 2**63 - 1
MAX_RUNS = 100_000_000
MAX_CHUNK = 1_000_000
MAX_PLANTS = 100_000
MAX_BUDGET = 10_000_000
MAX_EVERY = 1_000_000_000
MAX_GRID = 100_000  # sweep grid points
MAX_SCENARIOS = 100  # scenarios of one tuning
PRECISIONS = ("float64", "float32")  # the lane batch's arithmetic (engine/precision.py)
