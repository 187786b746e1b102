"""The single-threaded BLAS block: one thread inside, the previous counts restored after,
whatever the nesting."""
import json

import numpy  # noqa: F401  (loads the BLAS libraries)
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_info, threadpool_limits

from flexctl._blas import blas_info, single_threaded_blas


def _blas_threads():
    return [d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"]


def test_one_thread_inside_and_the_counts_restored_after():
    """In a fresh interpreter (the test runner's own process has had its thread counts set by
    many tests before this one)."""
    import json
    import subprocess
    import sys

    code = """
import json
import numpy, scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits
from flexctl._blas import single_threaded_blas
def blas():
    return [d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"]
with threadpool_limits(limits=2, user_api="blas"):
    before = blas()
    with single_threaded_blas():
        inside = blas()
        with single_threaded_blas():
            nested = blas()
        after_nested = blas()
    print(json.dumps([before, inside, nested, after_nested, blas()]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    before, inside, nested, after_nested, after = json.loads(out)
    assert before and all(n == 2 for n in before)
    assert inside == nested == after_nested == [1] * len(before)
    assert after == before


def test_blas_info_names_every_loaded_blas():
    info = blas_info()
    assert len(info) == len(_blas_threads()) >= 1
    assert all(d["internal_api"] and d["library"] for d in info)


def test_a_blas_loaded_after_the_first_block_is_limited_too():
    import subprocess
    import sys

    code = """
import numpy, scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits
from flexctl._blas import single_threaded_blas
with single_threaded_blas():
    pass
n0 = len([d for d in threadpool_info() if d["user_api"] == "blas"])
import slycot  # noqa: F401  (brings its own OpenBLAS)
with threadpool_limits(limits=2, user_api="blas"):
    n_before = len([d for d in threadpool_info() if d["user_api"] == "blas"])
    with single_threaded_blas():
        print(n_before - n0, n_before, sorted(d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split(" ", 2)
    added, n = int(out[0]), int(out[1])
    assert added == 1                                   # slycot's wheel loaded one more BLAS
    assert out[2].strip() == str([1] * n)


def test_a_nested_block_is_free_until_a_module_is_imported():
    """Inside a block, a nested one does not search for the libraries again (they are limited
    already) unless a module was imported since; one loaded by that import is limited too."""
    import subprocess
    import sys

    code = """
import json
import numpy, scipy.linalg
import threadpoolctl
from threadpoolctl import threadpool_info, threadpool_limits
from flexctl._blas import single_threaded_blas
calls = []
real = threadpoolctl.threadpool_limits
def counted(*a, **k):
    calls.append(1)
    return real(*a, **k)
threadpoolctl.threadpool_limits = counted
def blas():
    return sorted(d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas")
with real(limits=2, user_api="blas"):
    with single_threaded_blas():
        with single_threaded_blas():
            free = (len(calls), blas())
        import slycot  # noqa: F401  (brings its own OpenBLAS)
        with real(limits=2, user_api="blas"):
            with single_threaded_blas():
                found = (len(calls), blas())
print(json.dumps([free, found]))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    (n_free, free), (n_found, found) = json.loads(out)
    assert n_free == 1 and free == [1] * len(free)
    assert n_found == 2 and found == [1] * len(found) and len(found) == len(free) + 1
