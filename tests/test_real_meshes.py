"""Every real mesh of ../shared/meshes runs every CLI subcommand or is refused in one line
(benchmarks/real_meshes.py; about 15 minutes on two cores, so only with ``-m slow``)."""
from __future__ import annotations

import pytest

from conftest import SHARED_MESHES, load_benchmark


@pytest.mark.slow
@pytest.mark.shared
def test_every_real_mesh_runs_every_subcommand_or_is_refused_in_one_line(capsys):
    if not SHARED_MESHES.is_dir():
        pytest.skip(f"public test meshes not available ({SHARED_MESHES})")
    mod = load_benchmark("real_meshes")
    status = mod.main(["--meshes", str(SHARED_MESHES)])
    out = capsys.readouterr().out
    assert status == 0, out[out.find("FAILURES:"):]
