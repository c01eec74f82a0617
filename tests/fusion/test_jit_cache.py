"""Compiled code is cached per version of all of fusion's sources, not per file.

numba checks a cached function against its own file only; the filter and the smoother inline
helpers from other modules, so a change in one of those alone must not load stale machine code.
"""

import shutil
from pathlib import Path

import pytest

from fusion import jit


def test_a_change_in_any_fusion_module_gets_a_new_cache(tmp_path):
    sources = Path(jit.__file__).parent
    copy = tmp_path / "fusion"
    copy.mkdir()
    for path in sources.glob("*.py"):
        shutil.copy(path, copy / path.name)
    before = jit.cache_dir(copy)
    assert jit.cache_dir(copy) == before  # the same sources: the same cache
    heading = copy / "heading.py"  # inlined into the filter's step, compiled from attitude.py
    heading.write_text(heading.read_text() + "\n# a change in a helper only\n")
    assert jit.cache_dir(copy) != before


def test_the_compiled_functions_use_that_cache():
    if not jit.NUMBA_ENABLED:
        pytest.skip("MREC_NO_NUMBA: nothing is compiled")
    from fusion.attitude import forward_compact
    from fusion.live_kernel import counts_to_si
    from fusion.smoother import smooth

    for dispatcher in (forward_compact, smooth, counts_to_si):
        assert dispatcher._cache._cache_path.startswith(jit.cache_dir())


def test_the_warm_up_compiles_the_live_conversion():
    """`make install` and a worker's start run warm_up: the live kernel must be among what it compiles."""
    if not jit.NUMBA_ENABLED:
        pytest.skip("MREC_NO_NUMBA: nothing is compiled")
    from backend.usecases.fusion import _warm_live
    from fusion.live_kernel import counts_to_si

    _warm_live()
    assert counts_to_si.signatures  # compiled (or loaded from the cache) for the live records
