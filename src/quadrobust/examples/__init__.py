"""Examples shipped with the package (`quadrobust init plugin FILE` and `quadrobust init
python-control FILE` copy them out): a PD controller as a plugin, and a gain designed in
python-control flown as `lqr`. They are files to copy and edit, not modules the package imports."""

from pathlib import Path

FOLDER = Path(__file__).resolve().parent
