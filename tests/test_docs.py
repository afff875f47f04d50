"""The documentation site builds without a warning, and its three worked examples run and
check what they claim (on small meshes)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"


def _example(name: str):
    spec = importlib.util.spec_from_file_location(f"docs_example_{name}", REPO / "docs" / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_trivial_cross_field_example(tmp_path):
    r = _example("trivial_cross_field").main([str(DATA / "torus.obj"), "--out", str(tmp_path)])
    assert r["same_singularities"]
    assert r["rotation_error"] < 1e-9 and r["curvature_change"] < 1e-9
    assert (tmp_path / "cross_with_torsion.rawfield").exists() and (tmp_path / "cross.sing").exists()
    import torsion
    from torsion import io

    raw = io.read_raw_field(tmp_path / "cross_with_torsion.rawfield")
    assert raw.N == 4 and raw.vectors.shape[0] == torsion.load_mesh(DATA / "torus.obj").nF


def test_smoothest_field_example(tmp_path):
    r = _example("smoothest_field").main([str(DATA / "torus.obj"), "--out", str(tmp_path)])
    lam_plain, lam_twisted, lam_coexact = r["eigenvalues"]
    assert abs(lam_twisted / lam_plain - 1) < 1e-6            # a gradient torsion is a gauge change
    assert r["overlap"] > 1 - 1e-8
    assert lam_coexact > 1.5 * lam_plain                      # a co-exact torsion is not
    assert (tmp_path / "field_twisted.ply").exists()


def test_log_map_example(tmp_path):
    r = _example("log_map").main([str(DATA / "genus2.obj"), "--out", str(tmp_path), "--twist", "0.5"])
    assert r["twist_error"] < 1e-9 and r["distance_change"] < 1e-9 and r["shortcut_error"] < 1e-9
    from torsion import io

    t = io.read_tangent_field(tmp_path / "log_twisted.npz")
    assert t.shared_basis and np.all(np.isfinite(t.coords))


def test_docs_build_without_warnings(tmp_path):
    pytest.importorskip("sphinx", reason="the docs extra is not installed (pip install -e '.[docs]')")
    pytest.importorskip("myst_parser", reason="the docs extra is not installed (pip install -e '.[docs]')")
    p = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                        str(REPO / "docs"), str(tmp_path / "html")], capture_output=True, text=True, cwd=REPO,
                       timeout=600)
    assert p.returncode == 0, (p.stdout + p.stderr)[-4000:]
    for page in ("index.html", "conventions.html", "examples.html", "CLI.html", "VIEWER.html",
                 "api/io.html", "api/trivial.html"):
        assert (tmp_path / "html" / page).exists(), page
    api = (tmp_path / "html" / "api" / "io.html").read_text(encoding="utf-8")
    assert "write_raw_field" in api and "read_singularities" in api


# ------------------------------------------------------------------ the README as a front door
import re

README = REPO / "README.md"
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.])")


def _sections(text: str) -> dict:
    """``{heading: body}`` of the README's ``## `` sections."""
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts), 2)}


def _slug(heading: str) -> str:
    """GitHub's (and MyST's) anchor of a Markdown heading."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")


def _code_blocks(text: str) -> list:
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def test_readme_is_short_and_keeps_the_two_setup_commands():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 300
    fast = 'python3 -m venv .venv && .venv/bin/pip install -q -e ".[fast]" && .venv/bin/torsion connections'
    tests = 'python3 -m venv .venv && .venv/bin/pip install -q -e ".[test]" && .venv/bin/python -m pytest -q'
    blocks = [b.strip() for b in _code_blocks(text)]
    assert blocks[0] == fast and blocks[1] == tests
    ci = [ln.strip() for ln in (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
          if ln.strip() and not ln.lstrip().startswith("#")]
    assert ci[-1] == tests                               # .ci/run runs exactly the README's second command


def test_readme_links_resolve():
    """Every relative link of the README names a file of the repository, and an anchor into a
    Markdown page names one of its headings."""
    text = README.read_text(encoding="utf-8")
    links = [m for m in _LINK.findall(text) if not re.match(r"[a-z]+://", m)]
    assert any(m.startswith("docs/") for m in links)
    for link in links:
        path, _, anchor = link.partition("#")
        target = REPO / path
        assert target.exists(), link
        if anchor:
            heads = re.findall(r"^#+ (.+)$", target.read_text(encoding="utf-8"), flags=re.M)
            assert anchor in {_slug(h) for h in heads}, (link, [_slug(h) for h in heads])


@pytest.mark.parametrize("section", ["Speed", "Accuracy", "Reliability"])
def test_readme_numbers_are_traceable(section):
    """Each headline paragraph links a docs page and a results file in benchmarks/results/, and
    every number in it appears on one of the pages or in one of the results files it links."""
    body = _sections(README.read_text(encoding="utf-8"))[section]
    links = [REPO / m.partition("#")[0] for m in _LINK.findall(body)]
    pages = [p for p in links if p.parent == REPO / "docs" and p.suffix == ".md"]
    results = [p for p in links if p.parent == REPO / "benchmarks" / "results"]
    assert pages and results, section
    sources = "\n".join(p.read_text(encoding="utf-8") for p in pages + results)
    prose = _LINK.sub("]", body)                          # numbers in the link targets do not count
    numbers = set(_NUMBER.findall(prose)) - {str(k) for k in range(10)}   # small counts (“8 of the 9”)
    assert numbers, section
    missing = sorted(n for n in numbers if n not in sources)
    assert not missing, f"{section}: numbers not on the linked pages or results files: {missing}"


def test_moved_pages_keep_what_the_readme_said():
    """The tables that left the README (issue 20) are on the docs pages, with their results."""
    speed = (REPO / "docs" / "speed.md").read_text(encoding="utf-8")
    assert "**Log map** against potpourri3d" in speed and "| ico7 | 327,680 |" in speed
    assert "**Trivial cross field, 8 singularities**" in speed and "**Command-line start-up**" in speed
    acc = (REPO / "docs" / "accuracy.md").read_text(encoding="utf-8")
    assert "| cotan ⋆1, at circumcentres | 2.9e-3 |" in acc and "We do not reproduce the paper's" in acc
    rel = (REPO / "docs" / "reliability.md").read_text(encoding="utf-8")
    assert "| the long run above | 6,697 | 3,303 | **0** |" in rel and "**Fins**" in rel
    assert "(`benchmarks/results/fuzz_issue20.txt`) | 6,698 | 3,302 | **0** |" in rel
    heat = (REPO / "docs" / "heat.md").read_text(encoding="utf-8")
    assert "| camelhead | 22,704 |" in heat and "**Against potpourri3d**" in heat
    for page in ("speed", "accuracy", "reliability", "heat", "fields", "files", "limitations", "install"):
        assert page in (REPO / "docs" / "index.md").read_text(encoding="utf-8"), page
