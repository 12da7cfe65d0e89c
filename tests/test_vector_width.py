"""vector_width.py: 512-bit vectors asked for before Numba builds its code generator, and only
then; a NUMBA_CPU_FEATURES the user set is left alone."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from quadrobust.vector_width import full_width_features

REPORT = ("import json, os, quadrobust; from quadrobust import vector_width as v; "
          "from numba.core import config; "
          "print(json.dumps([v.setting, os.environ.get('NUMBA_CPU_FEATURES'), config.CPU_FEATURES]))")


def _run(code: str, **env: str) -> list:
    environ = {k: v for k, v in os.environ.items() if k != "NUMBA_CPU_FEATURES"}
    environ.update(env)
    out = subprocess.run([sys.executable, "-c", code], env=environ, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_host_features_with_512_bit_vectors_preferred_where_the_host_has_avx512():
    setting, env, config = _run(REPORT)
    wanted = full_width_features()
    if wanted is None:
        assert setting.startswith("not applicable") and env is None and config is None
    else:
        assert setting == "512-bit vectors preferred"
        assert env == wanted == config and wanted.endswith(",-prefer-256-bit")
        assert "+avx512f" in wanted.split(",")


def test_a_numba_cpu_features_the_user_set_is_left_alone():
    setting, env, config = _run(REPORT, NUMBA_CPU_FEATURES="+avx2")
    assert setting == "left alone: NUMBA_CPU_FEATURES is set"
    assert env == "+avx2" == config


def test_a_code_generator_built_before_the_import_is_left_alone():
    code = "import numba; numba.njit(lambda x: x + 1)(1); " + REPORT
    setting, env, config = _run(code)
    assert setting.startswith("left alone: Numba's code generator was built")
    assert env is None and config is None
