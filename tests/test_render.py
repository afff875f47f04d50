"""Tests for torsion.render: headless polyscope pictures and the RenderError path."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import igl
import matplotlib.image as mpimg

from torsion import render
from torsion.render import RenderError

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


# ---------------------------------------------------------------------------
# fixtures and helpers
# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sphere():
    V, F = igl.icosahedron()
    V, F = igl.upsample(V, F, 3)
    V = np.asarray(V, dtype=float)
    V /= np.linalg.norm(V, axis=1)[:, None]
    return V, np.asarray(F, dtype=np.int64)


@pytest.fixture(scope="module")
def egl():
    if not render.available():
        pytest.skip("no EGL backend: cannot render here")
    if render.init() != "openGL3_egl":
        pytest.skip(f"polyscope runs the {render.init()!r} backend in this process")
    return True


def read(path):
    img = mpimg.imread(str(path))
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    return img


def foreground(img):
    """Pixels that are not the white background."""
    return np.any(img[..., :3] < 0.97, axis=2)


def barycentres(V, F):
    return V[F].mean(axis=1)


# ---------------------------------------------------------------------------
# pictures
# ---------------------------------------------------------------------------

def test_face_scalar_and_vectors(tmp_path, sphere, egl):
    V, F = sphere
    C = barycentres(V, F)
    az = np.radians(35.0)  # the auto camera looks from azimuth 35 degrees about +y
    across = C @ np.array([np.cos(az), 0.0, -np.sin(az)])  # left-to-right on the screen
    out = tmp_path / "sub" / "dir" / "scalar.png"  # parent folders are created
    with render.figure(out) as fig:
        m = fig.mesh(V, F)
        m.scalar("across", across, on="faces", cmap="coolwarm", symmetric=True)
        m.vectors("rotation", np.cross(C, [0.0, 1.0, 0.0]), on="faces")
    assert fig.saved == out and out.is_file()

    img = read(out)
    assert img.shape[:2] == (768, 1024)
    assert img[..., :3].std() > 0.1  # not blank
    rgb = img[..., :3]
    red = (rgb[..., 0] - rgb[..., 2] > 0.25).sum()
    blue = (rgb[..., 2] - rgb[..., 0] > 0.25).sum()
    assert red > 2000 and blue > 2000, (red, blue)  # both ends of the signed colormap show

    # the sphere is centred and fills the frame
    ys, xs = np.nonzero(foreground(img))
    h, w = img.shape[:2]
    assert abs((xs.min() + xs.max()) / 2 - w / 2) < 0.03 * w
    assert abs((ys.min() + ys.max()) / 2 - h / 2) < 0.03 * h
    assert ys.max() - ys.min() > 0.85 * h
    assert img[0, 0, :3].min() > 0.99 and img[-1, -1, :3].min() > 0.99  # white background


def test_vectors_are_visible(tmp_path, sphere, egl):
    V, F = sphere
    C = barycentres(V, F)
    plain = render.figure(tmp_path / "plain.png")
    plain.mesh(V, F)
    arrows = render.figure(tmp_path / "arrows.png")
    arrows.mesh(V, F).vectors("rotation", np.cross(C, [0.0, 1.0, 0.0]))
    dark = [(read(f.save())[..., :3].max(axis=2) < 0.4).sum() for f in (plain, arrows)]
    assert dark[1] > dark[0] + 5000, dark


def test_different_scalar_gives_different_image(tmp_path, sphere, egl):
    V, F = sphere
    C = barycentres(V, F)
    paths = []
    for k, values in enumerate((C[:, 0], C[:, 1])):
        with render.figure(tmp_path / f"s{k}.png") as fig:
            fig.mesh(V, F).scalar("s", values, cmap="viridis")
        paths.append(fig.saved)
    a, b = (read(p)[..., :3] for p in paths)
    assert np.abs(a - b).mean() > 0.02


def test_scene_is_cleared_after_saving(tmp_path, sphere, egl):
    import polyscope as ps

    V, F = sphere
    with render.figure(tmp_path / "a.png") as fig:
        fig.mesh(V, F, name="first")
    assert not ps.has_surface_mesh("first")
    # the next figure holds only its own structures
    with render.figure(tmp_path / "b.png") as fig:
        fig.points(V[:5], name="few points")
    assert not ps.has_point_cloud("few points")
    assert foreground(read(tmp_path / "b.png")).mean() < foreground(read(tmp_path / "a.png")).mean()


def test_nothing_written_when_the_block_raises(tmp_path, sphere, egl):
    V, F = sphere
    out = tmp_path / "never.png"
    with pytest.raises(KeyError):
        with render.figure(out) as fig:
            fig.mesh(V, F)
            raise KeyError("boom")
    assert not out.exists()


def test_transparent_background_and_size(tmp_path, sphere, egl):
    V, F = sphere
    with render.figure(tmp_path / "t.png", size=(400, 300), transparent=True) as fig:
        fig.mesh(V, F)
    img = read(tmp_path / "t.png")
    assert img.shape == (300, 400, 4)
    assert img[0, 0, 3] == 0 and img[-1, -1, 3] == 0
    assert img[150, 200, 3] == 1


def test_other_quantities_render(tmp_path, sphere, egl):
    V, F = sphere
    C = barycentres(V, F)
    field = np.cross(C, [0.0, 1.0, 0.0])
    theta = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    uv_corners = np.stack([np.arctan2(V[:, 2], V[:, 0]), V[:, 1]], axis=1)[F]  # (F, 3, 2)
    with render.figure(tmp_path / "all.png") as fig:
        m = fig.mesh(V, F, edges=True)
        m.uv("uv", uv_corners, style="checker", checker_size=0.2)
        m.directions("cross", field, n=4)
        m.singularities([int(np.argmax(V[:, 1])), int(np.argmin(V[:, 1]))], [1, -1])
        fig.curve(1.01 * np.stack([np.cos(theta), 0 * theta, np.sin(theta)], axis=1), "loop")
        fig.points(1.02 * V[:8], values=np.arange(8.0) - 4, symmetric=True)
    img = read(tmp_path / "all.png")
    assert img[..., :3].std() > 0.1

    with render.figure(tmp_path / "loc.png") as fig:
        fig.mesh(V, F, smooth=True).uv("log map", V[:, :2], style="local_rad", checker_size=0.05)
        fig.mesh(V + [2.5, 0, 0], F).scalar("K", V[:, 0] * V[:, 1], cmap="RdBu", symmetric=True)
    assert read(tmp_path / "loc.png")[..., :3].std() > 0.1

    # polyscope's own colormaps and lighting: an explicit material, corner values, a matplotlib colormap
    with render.figure(tmp_path / "native.png") as fig:
        fig.mesh(V, F, material="wax").scalar("corner x", V[F].reshape(-1, 3)[:, 0], on="corners",
                                             cmap="RdBu", symmetric=True)
        fig.mesh(V + [2.5, 0, 0], F, material="clay").scalar("iso", V[:, 1], cmap="viridis",
                                                              isolines_enabled=True)
    assert read(tmp_path / "native.png")[..., :3].std() > 0.1


def test_complex_directions_in_a_basis(tmp_path, sphere, egl):
    V, F = sphere
    N = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N /= np.linalg.norm(N, axis=1)[:, None]
    X = V[F[:, 1]] - V[F[:, 0]]
    X /= np.linalg.norm(X, axis=1)[:, None]
    Y = np.cross(N, X)
    z = np.exp(1j * np.linspace(0, np.pi, len(F)))
    with render.figure(tmp_path / "lines.png") as fig:
        fig.mesh(V, F).directions("lines", z, n=2, basis=(X, Y))
    assert read(tmp_path / "lines.png")[..., :3].std() > 0.1


def test_cameras(tmp_path, sphere, egl):
    V, F = sphere
    F_half = F[barycentres(V, F)[:, 2] > 0]  # a hemisphere: views differ
    fig = render.figure(tmp_path / "auto.png")
    fig.mesh(V, F_half).scalar("y", V[:, 1], cmap="viridis")
    a = read(fig.save())
    b = read(fig.save(tmp_path / "top.png", camera=dict(direction=(0, 1, 0), up=(0, 0, 1))))
    c = read(fig.save(tmp_path / "fixed.png", camera=dict(position=(0, 0, 6), target=(0, 0, 0))))
    assert np.abs(a - b).mean() > 0.02
    # from far away the mesh is small and centred
    ys, xs = np.nonzero(foreground(c))
    assert ys.max() - ys.min() < 0.5 * c.shape[0]
    assert abs((xs.min() + xs.max()) / 2 - c.shape[1] / 2) < 0.03 * c.shape[1]


def test_screenshot_of_a_polyscope_scene(tmp_path, sphere, egl):
    import polyscope as ps

    V, F = sphere
    ps.register_surface_mesh("direct", V, F)
    out = render.screenshot(tmp_path / "direct.png", size=(320, 240))
    assert not ps.has_surface_mesh("direct")  # cleared
    img = read(out)
    assert img.shape[:2] == (240, 320)
    ys, xs = np.nonzero(foreground(img))  # framed by its bounding box: smaller, but centred
    assert ys.max() - ys.min() > 0.5 * 240
    assert abs((xs.min() + xs.max()) / 2 - 160) < 0.03 * 320


def test_render_panels(tmp_path, sphere, egl):
    V, F = sphere
    paths = []
    for k, cmap in enumerate(("reds", "blues")):
        with render.figure(tmp_path / f"p{k}.png", size=(300, 300)) as fig:
            fig.mesh(V, F).scalar("z", V[:, 2], cmap=cmap)
        paths.append(fig.saved)
    out = render.render_panels(paths, tmp_path / "panels" / "both.png", titles=["reds", "blues"])
    img = read(out)
    assert img.shape[1] > 1.5 * img.shape[0]


def test_init_is_idempotent(egl):
    assert render.init() == render.init() == render.init("openGL3_egl") == "openGL3_egl"
    with pytest.raises(RenderError, match="cannot switch"):
        render.init("openGL_mock")


# ---------------------------------------------------------------------------
# argument checking (no backend needed)
# ---------------------------------------------------------------------------

def test_bad_arguments(tmp_path, sphere):
    V, F = sphere
    fig = render.figure(tmp_path / "x.png")
    m = fig.mesh(V, F)
    with pytest.raises(ValueError, match="rows"):
        m.scalar("wrong", np.zeros(7))
    with pytest.raises(ValueError, match="colormap"):
        m.scalar("cm", np.zeros(len(F)), cmap="no-such-map")
    with pytest.raises(ValueError, match="on must be"):
        m.vectors("v", np.zeros((len(F), 3)), on="edges")
    with pytest.raises(ValueError, match="basis"):
        m.directions("d", np.zeros((len(F), 2)))
    with pytest.raises(ValueError, match="style"):
        m.uv("uv", np.zeros((len(V), 2)), style="stripes")
    m.scalar("ok", np.zeros(len(F)))
    with pytest.raises(ValueError, match="already"):
        m.scalar("ok", np.zeros(len(F)))
    with pytest.raises(ValueError, match=".png"):
        render.figure(tmp_path / "x.pdf")
    with pytest.raises(ValueError, match="unknown polyscope backend"):
        render.init("bogus")
    # a mesh where #V == #F: the location must be given
    Vt = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    Ft = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    with pytest.raises(ValueError, match="on="):
        render.figure(tmp_path / "t.png").mesh(Vt, Ft).scalar("s", np.zeros(4))


# ---------------------------------------------------------------------------
# no backend: one clear line
# ---------------------------------------------------------------------------

def test_render_error_when_backend_fails(tmp_path, sphere, monkeypatch):
    import polyscope as ps

    def broken_init(*args, **kwargs):
        raise RuntimeError("[polyscope]  [EXCEPTION] ERROR: Failed to initialize EGL")

    monkeypatch.setattr(render.backend._Backend, "name", None)
    monkeypatch.setattr(render.backend._Backend, "failed", {})
    monkeypatch.setattr(render.backend._Backend, "atexit_guard", True)
    monkeypatch.setattr(ps, "is_initialized", lambda: False)
    monkeypatch.setattr(ps, "init", broken_init)

    V, F = sphere
    out = tmp_path / "fig.png"
    with pytest.raises(RenderError) as info:
        with render.figure(out) as fig:
            fig.mesh(V, F).scalar("z", V[:, 2])
    message = str(info.value)
    assert message == f"cannot render {out}: no OpenGL/EGL backend available (Failed to initialize EGL)"
    assert "\n" not in message
    assert isinstance(info.value, RuntimeError)
    assert info.value.path == out and info.value.reason == "Failed to initialize EGL"
    assert not out.exists()
    assert not render.available()  # the failure is remembered, no second attempt
    with pytest.raises(RenderError, match="no OpenGL/EGL backend available"):
        render.init()


def _run(script, env_extra):
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""), **env_extra)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                          env=env, cwd=REPO, timeout=120)


def test_render_error_without_egl_in_a_fresh_process(tmp_path):
    # With no EGL vendor library, libglvnd finds no device: the situation on a machine without EGL.
    out = tmp_path / "fig.png"
    script = f"""
        import numpy as np
        from torsion import render
        V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float); F = np.array([[0, 1, 2]])
        try:
            with render.figure({str(out)!r}) as fig:
                fig.mesh(V, F)
            print("RENDERED")
        except render.RenderError as err:
            print("ERROR:" + str(err))
        print("numbers written")
    """
    res = _run(script, {"__EGL_VENDOR_LIBRARY_FILENAMES": str(tmp_path / "no-such-vendor.json")})
    if "RENDERED" in res.stdout:
        pytest.skip("EGL still initialised without a vendor library on this machine")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[-1] == "numbers written"
    error = [ln for ln in lines if ln.startswith("ERROR:")]
    assert len(error) == 1
    assert error[0].startswith(f"ERROR:cannot render {out}: no OpenGL/EGL backend available (")
    assert "Traceback" not in res.stderr and "Exception ignored" not in res.stderr, res.stderr
    assert not out.exists()


def test_mock_backend_in_a_fresh_process(tmp_path):
    out = tmp_path / "mock.png"
    script = f"""
        import numpy as np
        from torsion import render
        assert render.init("openGL_mock") == "openGL_mock"
        assert render.init() == "openGL_mock"
        V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float); F = np.array([[0, 1, 2]])
        with render.figure({str(out)!r}) as fig:
            fig.mesh(V, F).scalar("s", np.ones(1), on="faces")
        try:
            render.init("openGL3_egl")
        except render.RenderError as err:
            print("SWITCH:" + str(err))
        print("OK")
    """
    res = _run(script, {})
    assert res.returncode == 0, res.stderr
    assert "SWITCH:" in res.stdout and res.stdout.splitlines()[-1] == "OK"
    assert out.exists()


# ---------------------------------------------------------------------------
# one camera policy, legible wireframes and glyphs
# ---------------------------------------------------------------------------

def test_camera_policy_is_upright():
    """+y up unless the shape is flat in z (then +z up, seen from above); ``facing`` turns the
    camera about the up axis only."""
    tall = np.random.default_rng(0).normal(size=(200, 3)) * [1.0, 2.0, 1.0]
    flat = np.random.default_rng(1).normal(size=(200, 3)) * [2.0, 1.5, 0.2]
    np.testing.assert_array_equal(render.upright_up(tall), [0, 1, 0])
    np.testing.assert_array_equal(render.upright_up(flat), [0, 0, 1])
    cam = render.upright_camera(tall)
    d = np.asarray(cam["direction"])
    assert np.degrees(np.arcsin(d @ cam["up"])) == pytest.approx(25.0)          # above the horizon
    cam = render.upright_camera(flat)
    assert np.degrees(np.arcsin(np.asarray(cam["direction"]) @ [0, 0, 1])) == pytest.approx(55.0)
    for p in ([5.0, 0.3, 0.0], [-3.0, 2.0, 1.0], [0.0, -1.0, -4.0]):
        cam = render.upright_camera(tall, facing=p)
        d = np.asarray(cam["direction"])
        h = d - (d @ cam["up"]) * np.asarray(cam["up"])
        target = np.asarray(p) - 0.5 * (tall.min(0) + tall.max(0))
        target -= (target @ cam["up"]) * np.asarray(cam["up"])
        assert h @ target / (np.linalg.norm(h) * np.linalg.norm(target)) == pytest.approx(1.0)   # seen from p's side
        np.testing.assert_array_equal(cam["up"], [0, 1, 0])


def test_up_axis_override(tmp_path):
    """``render.set_up_axis`` (the CLI's ``--up``) fixes the up axis of every picture; "auto"
    restores the policy; a bad axis is refused.  ``torsion info --up y`` sets it for the command."""
    flat = np.random.default_rng(1).normal(size=(200, 3)) * [2.0, 1.5, 0.2]
    try:
        render.set_up_axis("y")
        np.testing.assert_array_equal(render.upright_up(flat), [0, 1, 0])
        np.testing.assert_array_equal(render.upright_camera(flat)["up"], [0, 1, 0])
        render.set_up_axis("-z")
        cam = render.upright_camera(flat)
        np.testing.assert_array_equal(cam["up"], [0, 0, -1])
        assert np.degrees(np.arcsin(np.asarray(cam["direction"]) @ [0, 0, -1])) == pytest.approx(55.0)
        with pytest.raises(ValueError, match="up axis"):
            render.set_up_axis("w")
    finally:
        render.set_up_axis("auto")
    np.testing.assert_array_equal(render.upright_up(flat), [0, 0, 1])
    from torsion.apps import info
    from torsion.apps.options import parse_args
    from torsion.render import camera
    try:
        parse_args(info.parser(), ["--up=-x", "--out", str(tmp_path)])   # a negative axis: --up=-x
        np.testing.assert_array_equal(camera.upright_up(flat), [-1, 0, 0])
    finally:
        render.set_up_axis("auto")
    with pytest.raises(SystemExit):
        parse_args(info.parser(), ["--up", "sideways"])


def test_wireframe_width_follows_the_on_screen_edge_length():
    assert render.edge_width_for(3.0) == 0.0 and render.edge_width_for(render.EDGE_MIN_PIXELS - 0.1) == 0.0
    assert render.edge_width_for(render.EDGE_MIN_PIXELS) == pytest.approx(0.35)
    assert render.edge_width_for(10 * render.EDGE_MIN_PIXELS) == 0.7
    assert render.edge_width_for(float("nan")) == 0.0


def test_glyphs_are_spread_and_never_overlap():
    from scipy.spatial import cKDTree

    V, F = igl.icosahedron()
    V, F = igl.upsample(V, F, 5)                     # 20k faces
    V = np.asarray(V) / np.linalg.norm(V, axis=1)[:, None]
    for n in (1, 4):
        mask, length, spacing = render.glyph_layout(V, np.asarray(F), 900, n)
        assert 700 <= mask.sum() <= 1000
        C = barycentres(V, np.asarray(F))[mask]
        d = cKDTree(C).query(C, k=2)[0][:, 1]
        assert np.percentile(d, 5) > 0.5 * np.median(d)              # no clumps
        span = 2 * length if n == 1 else 2 * length                   # an arrow / a cross's full width
        assert span < 1.5 * spacing and length > 0.3 * spacing
    small = render.glyph_mask(V[:12], np.array([[0, 1, 2]]), 900)
    assert small.all()


def test_wireframe_auto_keeps_a_fine_mesh_readable(tmp_path, sphere, egl):
    """``info.png`` on a mesh small on screen: ``edges=True`` darkens it, ``edges="auto"`` does not."""
    V, F = igl.upsample(*sphere, 2)                  # 20k faces in 512 × 512: edges ≈ 5 px
    bright = {}
    for edges in (True, "auto"):
        path = tmp_path / f"e{edges}.png"
        with render.figure(path, size=(512, 512)) as fig:
            fig.mesh(np.asarray(V), np.asarray(F), edges=edges).scalar("z", np.asarray(V)[:, 2], cmap="viridis",
                                                                      lighten=0.3)
        img = read(path)
        bright[edges] = float(img[..., :3][foreground(img)].mean())
    assert bright["auto"] > bright[True] + 0.1, bright
