"""The front door: one flag vocabulary for every subcommand, documented in one table
(docs/CLI.md, "Options"), help text for every option, the final ``files:`` line listing exactly
the files a command wrote, one-line warnings everywhere (also from batch workers)."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from torsion import cli
from torsion.apps import MESH_APPS

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
SUBCOMMANDS = [k for k in cli.COMMANDS] + [f"accuracy {s}" for s in cli.STUDIES]
#: subcommands that write no pictures of their own (batch: per-mesh runs; figures: always;
#: view: --screenshot is its picture)
NO_PICTURES = {"batch", "figures", "view"}


def torsion_cmd(*args, cwd=None, timeout=300):
    env = dict(os.environ)
    env.pop("TORSION_DEBUG", None)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return subprocess.run([sys.executable, "-m", "torsion", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd or REPO, env=env, timeout=timeout)


def visible_options(sub: str) -> dict:
    """``{option or positional metavar: help}`` of a subcommand's parser (hidden ones left out)."""
    out = {}
    for a in cli.subcommand_parser(sub)._actions:
        if isinstance(a, argparse._HelpAction) or a.help == argparse.SUPPRESS:
            continue
        for name in a.option_strings or [a.metavar or a.dest]:
            if name.startswith("--") or not a.option_strings:
                out[name] = a.help
    return out


def documented_pairs() -> set:
    """(option, subcommand) pairs of the Options table of docs/CLI.md."""
    text = (REPO / "docs" / "CLI.md").read_text(encoding="utf-8")
    table = text.split("## Options", 1)[1].split("\n## ", 1)[0]
    pairs = set()
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        names = set()
        for code in re.findall(r"`([^`]+)`", cells[0]):
            first = code.split()[0].rstrip(",")
            if first in ("MESH", "APP", "FOLDER"):              # a positional argument
                names.update(w.strip(",") for w in code.split() if w.strip(",") in ("MESH", "APP", "FOLDER"))
            names.update(re.findall(r"--[a-z][a-z-]*", code))  # flags (their metavars are not options)
        for sub in (s.strip() for s in cells[2].split(",")):
            for n in names:
                pairs.add((n, sub))
    return pairs


def test_every_option_is_in_the_one_table_and_every_row_is_an_option():
    actual = {(opt, sub) for sub in SUBCOMMANDS for opt in visible_options(sub)}
    documented = documented_pairs()
    assert actual - documented == set(), f"options missing from docs/CLI.md, Options: {sorted(actual - documented)}"
    assert documented - actual == set(), f"docs/CLI.md lists options that do not exist: {sorted(documented - actual)}"


def test_every_option_has_help_and_the_shared_flags_are_everywhere():
    for sub in SUBCOMMANDS:
        opts = visible_options(sub)
        missing = [o for o, h in opts.items() if not h or h == "None"]
        assert not missing, f"torsion {sub}: options without help text: {missing}"
        assert "--out" in opts, sub
        if sub.split()[0] not in NO_PICTURES:
            assert "--no-pictures" in opts, sub
        for old in ("--no-render", "--no-plot", "--singularity", "--log-source"):
            assert old not in opts, f"torsion {sub} shows the old spelling {old}"


def test_old_spellings_still_work_and_say_so(tmp_path):
    p = torsion_cmd("logmap", DATA / "disk.obj", "--no-render", "--out", tmp_path)
    assert p.returncode == 0, p.stderr
    assert "warning: --no-render is deprecated; use --no-pictures" in p.stderr
    assert not list(tmp_path.glob("*.png"))


def test_batch_help_lists_the_applications_and_explains_its_options():
    p = torsion_cmd("batch", "--help")
    assert p.returncode == 0
    for name in MESH_APPS:
        assert f"  {name} " in p.stdout, name
    for opt in ("--set", "--grid", "--key", "--recursive"):
        assert opt in p.stdout
    assert "--solver NAME" in torsion_cmd("optimal", "--help").stdout


def test_files_line_lists_exactly_what_the_command_wrote(tmp_path):
    stale = tmp_path / "stale.npz"
    stale.write_bytes(b"old")
    future = time.time() + 3600
    os.utime(stale, (future, future))                 # newer than the run: must still not be listed
    p = torsion_cmd("connections", DATA / "disk.obj", "--out", tmp_path, "--no-pictures")
    assert p.returncode == 0, p.stderr
    last = [ln for ln in p.stdout.splitlines() if ln.strip()][-1]
    assert last.startswith("files: ")
    listed = {Path(f.strip()) for f in last[len("files: "):].split(",")}
    on_disk = {q for q in tmp_path.iterdir() if q.is_file()} - {stale}
    assert listed == on_disk, (listed, on_disk)
    assert {q.name for q in listed} == {"connections.npz", "connections.ply", "stats.json"}


def test_info_writes_its_default_folder_and_no_negative_zero(tmp_path):
    from torsion.apps.info import _fixed

    assert _fixed(-1e-12) == "0.000000" and _fixed(-0.0) == "0.000000" and _fixed(2.0) == "2.000000"
    p = torsion_cmd("info", DATA / "torus.obj", "--no-pictures", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "ΣK/2π = 0.000000" in p.stdout and "-0.000000" not in p.stdout
    assert (tmp_path / "out" / "info" / "info.json").exists()
    assert (tmp_path / "out" / "info" / "info.ply").exists()


@pytest.mark.parametrize("mode", ["--serial", pytest.param("--parallel", marks=pytest.mark.slow)])
def test_batch_warnings_are_one_line(tmp_path, mode):
    """A task that warns prints one ``warning:`` line, from a Dask worker as from the command."""
    import numpy as np
    import torsion
    from torsion import meshgen

    V, F = meshgen.jittered_icosphere(2, jitter=0.25, seed=0)     # obtuse: non-positive cotan weights
    m = torsion.Mesh(V, F)
    assert (torsion.dec.star1_diagonal(m, "cotan") <= 0).any()
    folder = tmp_path / "meshes"
    folder.mkdir()
    import igl
    igl.write_triangle_mesh(str(folder / "j.obj"), V, np.asarray(F, dtype=np.int64))
    p = torsion_cmd("batch", "connections", folder, "--out", tmp_path / "o", "--workers", "1", "--no-progress", mode,
                    "--set", "pictures=false")
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if "cotan weights" in ln]
    assert lines and all(ln.startswith("warning: ") for ln in lines), p.stderr
    assert "TorsionWarning" not in p.stderr and "hodge_decomposition(" not in p.stderr


def test_the_readme_install_line_leaves_no_import_trap():
    """A script saved beside a clone named ``torsion/`` imports the clone's folder (a namespace
    package without ``load_mesh``) instead of the package.  No file in the clone can catch that
    (a root ``__init__.py`` would be imported by pytest as the package itself), so the README
    clones into another name and says why."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    clones = [ln.split() for ln in readme.splitlines() if "git clone" in ln]
    assert clones, "the README has no git clone line"
    for words in clones:
        i = words.index("clone")
        target = words[i + 2] if len(words) > i + 2 and not words[i + 2].startswith("&&") else ""
        assert target and target.rstrip("/") != "torsion", words
    assert "has no attribute 'load_mesh'" in readme        # the symptom is explained
    # ... and the whole story (why no file in the clone can catch it) on the installation page
    install = (REPO / "docs" / "install.md").read_text(encoding="utf-8")
    assert "## The import trap" in install and "has no attribute 'load_mesh'" in install
    assert "pytest itself would import such a guard as the package" in install
    assert "docs/install.md" in readme
