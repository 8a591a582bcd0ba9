"""one_blas_thread limits every BLAS library, scipy's own included (it loads when scipy.linalg is first imported)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

SCRIPT = """
import json, os
from threadpoolctl import threadpool_info
from calibrate.estimation.threads import one_blas_thread
with one_blas_thread():
    import scipy.linalg  # first import inside the block, as the hand fits do
    inside = [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]
after = [(i["filepath"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]
print(json.dumps({"inside": inside, "after": after}))
"""


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: every BLAS library already runs one thread")
def test_every_blas_library_runs_one_thread_inside_and_its_default_after():
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, check=True)
    result = json.loads(done.stdout)
    assert len(result["inside"]) >= 2, result                   # numpy's and scipy's OpenBLAS
    assert all(threads == 1 for _, threads in result["inside"]), result
    assert any(threads > 1 for _, threads in result["after"]), result
