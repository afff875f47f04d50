"""The interactive viewer: ViewerState without a GUI, the ImGui layer headless.

* ViewerState: actions, potentials, and exact identities of the computed results (adding a
  torsion potential f rotates the parallel field by exactly f − f(seed), Sec. 3.3 / MATH.md §4;
  the Hodge parts sum to τ; curvature is 2πk/n at singularities and 0 elsewhere).
* ViewerUI: driven for several frames by polyscope's ``openGL_mock`` backend (ps.frame_tick())
  with a scripted ImGui stand-in that "presses" buttons and moves sliders.
* Screenshots with ``openGL3_egl`` (skipped without EGL): adding a singularity and editing the
  torsion potential changes the picture.

polyscope can be initialised once per process with one backend, so the two GUI sessions run in
subprocesses.
"""

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from torsion import load_mesh, meshgen
from torsion.errors import InputError
from torsion.mesh import Mesh, TorsionWarning
from torsion.viewer import ViewerState, dual_form_to_face_vectors

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TorsionWarning)
        yield


@pytest.fixture(scope="module")
def torus():
    return load_mesh(DATA / "torus.obj")


@pytest.fixture(scope="module")
def sphere():
    return load_mesh(DATA / "jittered_sphere.obj")


def _wrap(x, n):
    q = 2 * np.pi / n
    return (np.asarray(x) + q / 2) % q - q / 2


# --------------------------------------------------------------------------------------------
# ViewerState (no GUI)
# --------------------------------------------------------------------------------------------

def test_default_singularities_satisfy_poincare_hopf(sphere, torus):
    for n in (1, 2, 4):
        st = ViewerState(sphere, n=n)
        assert sum(st.singularities.values()) == n * sphere.euler_characteristic
        st.compute()
        assert "field" in st.results, st.status
    assert ViewerState(torus, n=4).singularities == {}


def test_torsion_bump_rotates_field_by_exactly_the_potential(sphere):
    st = ViewerState(sphere, n=4)
    before = st.compute()["field"].copy()
    st.add_bump(face=200, radius=0.2, amplitude=2.5)
    st.set_linear_potential(1.5, "x")
    after = st.compute()["field"]
    f = st.potential()
    rot = np.angle(after / before)
    np.testing.assert_allclose(_wrap(rot - (f - f[st.seed_face]), 4), 0.0, atol=1e-9)
    assert np.abs(_wrap(rot, 4)).max() > 0.3            # the edit did change the field


def test_bump_and_linear_potential_values(torus):
    st = ViewerState(torus)
    b = st.add_bump(point=torus.V[0], radius=0.1, amplitude=2.0)
    f = st.potential(at="vertices")
    assert f[0] == pytest.approx(2.0)
    r = np.linalg.norm(torus.V - torus.V[0], axis=1)
    np.testing.assert_allclose(f, 2.0 * np.exp(-0.5 * (r / b.radius) ** 2))
    st.clear_bumps()
    st.set_linear_potential(3.0, "z")
    fz = st.potential(at="vertices")
    assert fz.max() - fz.min() == pytest.approx(3.0)      # amplitude = twist end to end
    np.testing.assert_allclose(np.corrcoef(fz, torus.V[:, 2])[0, 1], 1.0)


def test_singularity_actions_and_curvature(sphere):
    st = ViewerState(sphere, n=1, singularities={})
    assert st.compute() == {} and "Poincaré–Hopf" in st.status and "χ = 2" in st.status
    st.add_singularity(10, 1)
    st.add_singularity(500, 1)
    res = st.compute()
    assert "field" in res, st.status
    curv = res["curvature"]
    np.testing.assert_allclose(curv[[10, 500]], 2 * np.pi, atol=1e-8)
    others = np.setdiff1d(np.arange(sphere.nV), [10, 500])
    np.testing.assert_allclose(curv[others], 0.0, atol=1e-8)
    # moving a singularity: remove + add keeps Poincaré–Hopf
    assert st.remove_singularity(500) and not st.remove_singularity(500)
    st.add_singularity(st.nearest_vertex(sphere.V[300] * 1.01), 1)
    assert 300 in st.singularities
    curv = st.compute()["curvature"]
    np.testing.assert_allclose(curv[300], 2 * np.pi, atol=1e-8)
    # two +1/2 at one vertex add up; +1 and −1 cancel
    st.add_singularity(42, 1)
    st.add_singularity(42, -1)
    assert 42 not in st.singularities


def test_hodge_parts_sum_to_torsion_and_are_orthogonal(torus):
    from torsion import hodge

    st = ViewerState(torus, n=2)
    st.add_bump(face=5, radius=0.2, amplitude=1.0)
    r = st.compute()
    np.testing.assert_allclose(r["tau_exact"] + r["tau_coexact"] + r["tau_harmonic"], r["tau"], atol=1e-9)
    ip = lambda a, b: hodge.inner(torus, a, b, r["hodge_star"])
    scale = ip(r["tau"], r["tau"])
    assert abs(ip(r["tau_exact"], r["tau_coexact"])) < 1e-8 * scale
    assert abs(ip(r["tau_exact"], r["tau_harmonic"])) < 1e-8 * scale
    # the potential is (up to the minimal-torsion part, which is co-exact + harmonic) exact
    f = st.potential()
    st2 = ViewerState(torus, n=2)
    r0 = st2.compute()
    d = r["tau_exact"] - r0["tau_exact"]
    from torsion.hodge import exact_form
    ex = exact_form(torus, f)
    np.testing.assert_allclose(d, ex, atol=1e-8)


def test_reference_and_n_switches(torus):
    st = ViewerState(torus, n=4, reference="lc")
    assert st.reference == "levi_civita"
    a_lc = st.compute()["alpha"].copy()
    st.set_reference("hinge")
    a_h = st.compute()["alpha"]
    assert np.abs(a_lc - a_h).max() > 1e-6
    st.set_reference(dual="mixed")
    st.compute()
    assert "field" in st.results
    with pytest.raises(InputError):
        st.set_reference("nonsense")
    st.set_n(2)
    assert st.n == 2
    with pytest.raises(InputError):
        st.set_n(0)


def test_set_n_rescales_indices(sphere):
    st = ViewerState(sphere, n=1)               # two +1
    st.set_n(4)
    assert sorted(st.singularities.values()) == [4, 4] and st.index_sum() == 2
    st.set_n(2)
    assert sorted(st.singularities.values()) == [2, 2]


def test_bad_actions_raise_input_error(sphere):
    disk = load_mesh(DATA / "disk.obj")
    st = ViewerState(sphere)
    for call in (lambda: st.add_singularity(-1), lambda: st.add_singularity(10 ** 6),
                 lambda: st.add_singularity(3, 0.5), lambda: st.add_bump(), lambda: st.add_bump(face=10 ** 7),
                 lambda: st.add_bump(face=1, radius=-1.0), lambda: st.set_linear_potential(1.0, "w"),
                 lambda: ViewerState(sphere, n=0), lambda: st.set_log_source(10 ** 6),
                 lambda: st.set_n("four"), lambda: st.add_singularity("a"), lambda: st.add_singularity(3, "x")):
        with pytest.raises(InputError):
            call()
    b = int(np.flatnonzero(disk.is_boundary_vertex)[0])
    with pytest.raises(InputError, match="boundary"):
        ViewerState(disk).add_singularity(b, 1)


def test_optimal_field_and_log_map_on_demand(torus):
    st = ViewerState(torus, n=2)
    z = st.optimal_field()
    assert z is not None and z.shape == (torus.nF,)
    np.testing.assert_allclose(np.abs(z), 1.0)
    st.add_bump(face=3, radius=0.2, amplitude=2.0)
    z2 = st.optimal_field()                      # recomputed (warm start) after the edit
    assert np.abs(z2 - z).max() > 1e-3
    assert st.log_map() is None
    st.set_log_source(7)
    lm = st.log_map()
    assert lm.shape == (torus.nV, 2) and np.allclose(lm[7], 0.0)
    # the potential twists the log map by −(u(x) − u(source)) (torsion.heat), norms unchanged
    st2 = ViewerState(torus, n=2)
    st2.set_log_source(7)
    lm0 = st2.log_map()
    u = st.potential(at="vertices")
    far = np.linalg.norm(lm0, axis=1) > 1e-6
    lm, lm0, u0 = lm[far], lm0[far], u[7]
    u = u[far]
    np.testing.assert_allclose(np.linalg.norm(lm, axis=1), np.linalg.norm(lm0, axis=1), rtol=1e-6, atol=1e-9)
    ang = np.angle((lm[:, 0] + 1j * lm[:, 1]) / (lm0[:, 0] + 1j * lm0[:, 1]))
    np.testing.assert_allclose(_wrap(ang + (u - u0), 1), 0.0, atol=1e-5)


def test_stripes_follow_the_field(torus):
    st = ViewerState(torus, n=1)
    v = st.stripes()
    assert v is not None and v.shape == (3 * torus.nF,)
    assert np.all(np.abs(v) <= 1.0) and v.std() > 0.3            # cos α: real stripes, not constant
    st.set_stripe_frequency(2 * st.stripe_frequency)
    v2 = st.stripes()
    # twice the frequency: about twice as many sign changes of cos α along the mesh edges
    c1 = np.sign(v.reshape(-1, 3))
    c2 = np.sign(v2.reshape(-1, 3))
    ch1 = (c1 != np.roll(c1, 1, axis=1)).sum()
    ch2 = (c2 != np.roll(c2, 1, axis=1)).sum()
    assert 1.5 < ch2 / ch1 < 2.5
    st.set_n(4)
    assert st.stripes() is None and "n = 1" in st.status


def test_save_writes_npz_and_ply(tmp_path, torus):
    from torsion.io import read_ply

    st = ViewerState(torus, n=4)
    st.add_bump(face=3, radius=0.2, amplitude=2.0)
    files = st.save(tmp_path, screenshot=False)
    assert {p.name for p in files} == {"viewer.npz", "viewer.ply"}
    z = np.load(tmp_path / "viewer.npz")
    np.testing.assert_allclose(z["alpha"], st.results["alpha"])
    assert int(z["n"]) == 4
    r = read_ply(tmp_path / "viewer.ply")
    np.testing.assert_allclose(r["face"]["potential"], st.potential())
    np.testing.assert_allclose(r["face"]["field_x"], st.results["field_3d"][:, 0])
    np.testing.assert_allclose(r["edge"]["tau"], st.results["tau"])
    assert "singularity_index" in r["vertex"]


def test_dual_form_sharp_exact_on_equilateral_lattice():
    g = meshgen.equilateral_lattice(8)
    m = g if isinstance(g, Mesh) else Mesh(*g)
    w = np.array([0.3, -0.7, 0.0])
    L, R = m.edge_faces.T
    c = m.face_barycenters
    inner = R >= 0
    omega = np.where(inner, (c[L] - c[np.where(inner, R, 0)]) @ w, 0.0)   # ∫ along *e (R → L)
    W = dual_form_to_face_vectors(m, omega)
    interior_faces = np.all(inner[m.he_edge.reshape(-1, 3)], axis=1)
    np.testing.assert_allclose(W[interior_faces], np.broadcast_to(w, W[interior_faces].shape), atol=1e-12)


# --------------------------------------------------------------------------------------------
# the ImGui layer, headless
# --------------------------------------------------------------------------------------------

class _FakeSelection:
    def __init__(self, name, element_type, index, position):
        self.is_hit, self.structure_name, self.local_index = True, name, index
        self.structure_data = {"element_type": element_type, "index": index}
        self.position = np.asarray(position, float)


class _FakePolyscope:
    """Just the selection API of polyscope 2.x, for the click path of ViewerUI."""
    def __init__(self):
        self.selection = None
    def have_selection(self):
        return self.selection is not None
    def get_selection(self):
        return self.selection
    def reset_selection(self):
        self.selection = None


def test_clicks_go_through_polyscope_selection(sphere):
    from torsion.viewer import CLICK_MODES, ViewerUI

    st = ViewerState(sphere, n=1, singularities={})
    fake = _FakePolyscope()
    ui = ViewerUI(st, imgui=object(), ps=fake)
    ui.click_mode = CLICK_MODES.index("add singularity")
    f = 77
    fake.selection = _FakeSelection("mesh", "face", f, sphere.face_barycenters[f])
    ui._poll_selection()
    assert fake.selection is None                          # consumed
    (v,) = st.singularities
    assert v in sphere.F[f]
    ui.click_mode = CLICK_MODES.index("torsion bump")
    fake.selection = _FakeSelection("mesh", "vertex", 3, sphere.V[3])
    ui._poll_selection()
    np.testing.assert_allclose(st.bumps[-1].center, sphere.V[3])
    ui.click_mode = CLICK_MODES.index("remove singularity")
    ui._sing_vertices = np.array([v])
    fake.selection = _FakeSelection("singularities", "", 0, sphere.V[v])   # a click on its sphere
    ui._poll_selection()
    assert st.singularities == {}
    fake.selection = _FakeSelection("some other structure", "face", 1, sphere.V[0])
    ui._poll_selection()
    assert fake.selection is None and st.singularities == {}


class _FakeIO:
    WantCaptureMouse = False


class _FakeMouse:
    """The few ImGui mouse calls of the constraint drag: a press, then a release, at given pixels."""
    def __init__(self):
        self.clicked = self.released = False
        self.pos = (0.0, 0.0)
    def GetIO(self):
        return _FakeIO()
    def IsMouseClicked(self, button):
        return self.clicked
    def IsMouseReleased(self, button):
        return self.released
    def GetMousePos(self):
        return self.pos


class _FakePick:
    def __init__(self, face, position):
        self.is_hit, self.structure_name, self.local_index = True, "mesh", face
        self.structure_data = {"element_type": "face", "index": face}
        self.position = np.asarray(position, float)


class _FakePickingPolyscope(_FakePolyscope):
    """Picking at screen positions (a table pixel → (face, point)) and the navigation style."""
    def __init__(self, picks):
        super().__init__()
        self.picks, self.nav = picks, "turntable"
    def pick(self, screen_coords):
        return self.picks[tuple(screen_coords)]
    def get_navigation_style(self):
        return self.nav
    def set_navigation_style(self, nav):
        self.nav = nav


def test_constraint_by_press_and_drag(torus):
    """Click mode 'constraint': the press picks a face (and stops the camera from turning), the
    release point gives the direction, projected onto that face; 'remove constraint' removes
    the nearest one."""
    from torsion.viewer import CLICK_MODES, ViewerUI

    st = ViewerState(torus, n=1)
    f = 120
    c = torus.face_barycenters[f]
    e1, e2 = torus.frames
    h = torus.mean_edge_length
    fake = _FakePickingPolyscope({(10.0, 10.0): _FakePick(f, c),
                                  (30.0, 12.0): _FakePick(f + 1, c + h * (e2[f] + 0.3 * torus.face_normals[f]))})
    mouse = _FakeMouse()
    ui = ViewerUI(st, imgui=mouse, ps=fake)
    ui.click_mode = CLICK_MODES.index("constraint (press on a face, drag a direction)")
    mouse.pos, mouse.clicked = (10.0, 10.0), True
    ui._poll_drag()
    assert ui._drag is not None and fake.nav == "none"
    mouse.clicked, mouse.released, mouse.pos = False, True, (30.0, 12.0)
    ui._poll_drag()
    assert ui._drag is None and fake.nav == "turntable"
    np.testing.assert_allclose(st.constraints[f], e2[f], atol=1e-12)          # the normal part is dropped
    msg = ui.message
    assert msg.startswith("constraint at face")
    ui.handle_pick("face", f, c)              # polyscope's click selection after the drag: no new pick
    assert ui.message == msg and list(st.constraints) == [f]
    ui.handle_pick("face", f, c)              # a plain click (no drag) in this mode says what to do
    assert "drag a direction" in ui.message
    z = st.optimal_field()                                                     # soft: near e2 at face f
    assert abs(np.angle(z[f] * np.conj(1j))) < 0.2
    st.set_hard_constraints(True)
    z = st.optimal_field()
    assert abs(np.angle(z[f] * np.conj(1j))) < 1e-9                           # hard: exactly e2
    ui.click_mode = CLICK_MODES.index("remove constraint")
    ui.handle_pick("face", f + 3, torus.face_barycenters[f + 3])
    assert st.constraints == {} and "removed" in ui.message


def test_alignment_constraints_and_log_strategy_actions():
    import torsion
    from torsion import aligned, heat

    disk = load_mesh(DATA / "disk.obj")
    st = ViewerState(disk, n=2)
    st.set_alignment("boundary", 1e4)
    z = st.optimal_field()
    idx, g = aligned.boundary_target(disk, 2, "faces")
    assert np.median(np.abs(np.angle(z[idx] ** 2 * np.conj(g)))) < 1e-2     # tangent to the boundary
    ref = torsion.optimal_field(disk, n=2, align="boundary", alignment_weight=1e4)
    np.testing.assert_allclose(z, ref.z, atol=1e-9)
    # hard constraints hold with torsion: the bump changes the field elsewhere, not there
    st.set_alignment("none")
    c = disk.face_barycenters[30]
    st.constraint_from_drag(30, c, c + disk.mean_edge_length * disk.frames[0][30])
    st.set_hard_constraints(True)
    z0 = st.optimal_field()
    st.add_bump(face=60, radius=0.3, amplitude=2.0)
    z1 = st.optimal_field()
    assert abs(np.angle(z1[30] ** 2)) < 1e-9 and abs(np.angle(z0[30] ** 2)) < 1e-9
    assert np.abs(np.angle(z1 ** 2 * np.conj(z0 ** 2))).max() > 0.1
    assert st.nearest_constraint(c) == 30
    files = st.save(Path(DATA).parent / "out" / "test_viewer_constraints", screenshot=False)
    a = np.load(files[0])
    assert a["constraint_faces"].tolist() == [30] and bool(a["hard_constraints"])
    st.clear_constraints()
    assert st.constraints == {}
    # the log-map strategy
    st.set_log_source(5)
    hyb = st.log_map()
    st.set_log_strategy("vector_heat")
    vh = st.log_map()
    ref = heat.VectorHeatSolver(disk, torsion_potential=st.potential(at="vertices")).log_map(5, strategy="vector_heat")
    np.testing.assert_allclose(vh, ref, atol=1e-12)
    assert np.abs(hyb - vh).max() > 1e-4
    E = InputError
    for call in (lambda: st.set_alignment("curvy"), lambda: st.set_alignment("boundary", -1.0),
                 lambda: ViewerState(load_mesh(DATA / "torus.obj")).set_alignment("boundary"),
                 lambda: st.constraint_from_drag(3, c, c), lambda: st.add_constraint(10 ** 6, (1, 0, 0)),
                 lambda: st.add_constraint(3, disk.face_normals[3]), lambda: st.add_constraint(3, (1, 0)),
                 lambda: st.set_log_strategy("exact")):
        with pytest.raises(E):
            call()


MOCK_SESSION = r'''
import json, sys, warnings
import numpy as np
import polyscope as ps
import polyscope.imgui as psim
warnings.simplefilter("ignore")
from torsion import load_mesh, viewer

class Scripted:
    """polyscope.imgui, except that widgets named in `script` report a change (or a press)."""
    def __init__(self, real):
        self.real, self.script, self.seen = real, {}, set()
    def __getattr__(self, name):
        fn = getattr(self.real, name)
        if not callable(fn):
            return fn
        def call(*a, **k):
            res = fn(*a, **k)
            label = a[0] if a and isinstance(a[0], str) else None
            if label is not None:
                self.seen.add(label)
                if label in self.script:
                    val = self.script.pop(label)
                    return True if name in ("Button", "RadioButton", "SmallButton") else (True, val)
            return res
        return call

ps.set_allow_headless_backends(True)
ps.set_use_prefs_file(False)
ps.init("openGL_mock")
ps.set_frame_tick_limit_fps_mode("ignore_limits")
st = viewer.ViewerState(load_mesh(sys.argv[1]), n=1)
im = Scripted(psim)
ui = viewer.ViewerUI(st, out=sys.argv[2], imgui=im)
ui.register()
ps.set_user_callback(ui)
log = {}
def frames(k=2):
    for _ in range(k):
        ps.frame_tick()
frames(3)
log["start"] = dict(frames=ui.frames, status=st.status, singularities=len(st.singularities))
f0 = st.results["field"].copy()
# click mode "add singularity" with index -1 … then +1 … (Poincaré–Hopf kept: +1 −1)
im.script["index k (index = k/n)"] = -1
frames()
ui.handle_pick("vertex", 5, None)
im.script["index k (index = k/n)"] = 1
frames()
ui.handle_pick("face", 100, st.mesh.face_barycenters[100])
frames()
log["singularities"] = {str(k): v for k, v in st.singularities.items()}
log["status_after_sing"] = ui.message
# torsion bump through the radio button and the sliders
im.script["torsion bump"] = True
im.script["bump amplitude (rad)"] = 2.0
im.script["bump radius (× diagonal)"] = 0.2
frames()
ui.handle_pick("face", 300, st.mesh.face_barycenters[300])
frames()
im.script["linear potential (rad)"] = 1.0
frames()
log["bumps"] = [[float(b.amplitude), float(b.radius / st.diagonal)] for b in st.bumps]
log["linear"] = st.linear.amplitude
log["field_changed"] = float(np.abs(np.angle(st.results["field"] / f0)).max())
# every surface quantity and every overlay, reference / dual / n through the widgets
for q in range(len(viewer.SURFACE_QUANTITIES)):
    im.script["surface"] = q
    frames(1)
for label in list(ui.show):
    im.script[label] = True
frames(1)
im.script["reference"] = 1
frames(1)
log["reference"] = st.reference
im.script["dual"] = 2
frames(1)
log["dual"] = st.dual
im.script["n (symmetry)"] = 2
frames(1)
log["n"] = st.n
# alignment, its weight, a dragged constraint made hard, the log-map strategy
im.script["alignment"] = 1
frames(1)
im.script["alignment weight"] = 5.0
frames(1)
c = st.mesh.face_barycenters[40]
ui.handle_drag(40, c, c + 0.2 * st.mesh.frames[0][40])
im.script["hard constraints"] = True
frames(1)
im.script["log-map strategy"] = 1
frames(1)
z = st.optimal_field()
log["aligned"] = [st.alignment, st.alignment_weight, st.hard_constraints, sorted(st.constraints),
                  float(np.abs(np.angle((z[40] ** 2) * np.conj(st.mesh.frames[0][40] @ st.mesh.frames[0][40] + 0j))))]
log["log_strategy"] = st.log_strategy
# log-map source by a click, then save through the button
im.script["log-map source"] = True
frames(1)
ui.handle_pick("vertex", 11, None)
frames(1)
log["log_source"] = st.log_source
im.script["save"] = True
frames(1)
log["saved"] = [str(p) for p in ui.saved]
log["frames"] = ui.frames
log["status"] = st.status
log["message"] = ui.message
log["widgets"] = sorted(im.seen)
log["timings"] = st.timings
print("RESULT " + json.dumps(log))
'''


def _run_session(code, *args, timeout=240):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                       timeout=timeout, env=env, cwd=REPO)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
    return p, (json.loads(lines[-1][7:]) if lines else None)


def test_ui_callback_with_mock_backend(tmp_path):
    p, log = _run_session(MOCK_SESSION, DATA / "jittered_sphere.obj", tmp_path / "saved")
    assert log is not None, p.stdout[-3000:] + p.stderr[-3000:]
    assert log["start"]["frames"] == 3 and log["start"]["singularities"] == 2
    assert log["singularities"] and -1 in log["singularities"].values() and len(log["singularities"]) == 4
    assert log["status_after_sing"].startswith("singularity"), log
    assert log["bumps"] == [[2.0, pytest.approx(0.2)]]
    assert log["linear"] == 1.0
    assert log["field_changed"] > 0.1
    assert (log["reference"], log["dual"], log["n"]) == ("hinge", "mixed", 2)
    assert log["aligned"][:4] == ["curvature", 5.0, True, [40]]
    assert log["aligned"][4] < 1e-8                 # the hard constraint holds (along e1 of face 40)
    assert log["log_strategy"] == "vector_heat"
    assert log["log_source"] == 11
    names = {Path(f).name for f in log["saved"]}
    assert {"viewer.npz", "viewer.ply"} <= names, log["message"]
    for f in log["saved"]:
        assert Path(f).exists()
    for w in ("reference", "dual", "n (symmetry)", "add singularity", "torsion bump", "log-map source",
              "bump radius (× diagonal)", "linear potential (rad)", "surface", "save", "alignment",
              "alignment weight", "hard constraints", "clear constraints", "log-map strategy"):
        assert w in log["widgets"], w
    assert "Traceback" not in p.stderr


EGL_SESSION = r'''
import json, sys, warnings
import numpy as np
warnings.simplefilter("ignore")
from torsion import load_mesh, render, viewer
try:
    render.init("openGL3_egl")
except render.RenderError as e:
    print("RESULT " + json.dumps({"skip": str(e)}))
    sys.exit(0)
import polyscope as ps
import matplotlib.image as mpimg
st = viewer.ViewerState(load_mesh(sys.argv[1]), n=4)
ui = viewer.ViewerUI(st)
ui.surface = viewer.SURFACE_QUANTITIES.index("torsion potential f")
ui.register()
out = sys.argv[2]
def shot(name):
    path = f"{out}/{name}.png"
    ui.screenshot(path)
    return mpimg.imread(path)[..., :3]
a = shot("before")
v = st.nearest_vertex(st.mesh.V[st.mesh.V[:, 2].argmax()])
u = st.nearest_vertex(st.mesh.V[st.mesh.V[:, 2].argmin()])
st.add_singularity(v, 1)
st.add_singularity(u, -1)
b = shot("singularity")
st.add_bump(point=st.mesh.V[v], radius=0.25, amplitude=3.0)
c = shot("bump")
log = {"d_sing": float(np.abs(b - a).mean()), "d_bump": float(np.abs(c - b).mean()),
       "status": st.status, "shape": list(a.shape),
       "nonwhite": float((a.sum(-1) < 2.9).mean())}
print("RESULT " + json.dumps(log))
'''


def test_screenshots_change_with_edits(tmp_path):
    p, log = _run_session(EGL_SESSION, DATA / "torus.obj", tmp_path)
    assert log is not None, p.stdout[-3000:] + p.stderr[-3000:]
    if "skip" in log:
        pytest.skip(log["skip"])
    assert log["status"].startswith("ok"), log
    assert log["nonwhite"] > 0.1                 # the mesh fills a good part of the frame
    assert log["d_sing"] > 1e-3, log             # a singularity pair changes the field arrows
    assert log["d_bump"] > 1e-3, log             # a torsion bump changes the colours and the field
    for name in ("before", "singularity", "bump"):
        assert (tmp_path / f"{name}.png").exists()


def test_view_command_headless_screenshot(tmp_path):
    p = subprocess.run([sys.executable, "-m", "torsion", "view", DATA / "torus.obj", "--n", "4",
                        "--bump", "10:2.0:0.2", "--screenshot", tmp_path / "v.png", "--save", "--out", tmp_path],
                       capture_output=True, text=True, timeout=240, cwd=REPO,
                       env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    if "no OpenGL/EGL backend" in p.stderr:
        pytest.skip(p.stderr.strip())
    assert p.returncode == 0, p.stderr
    for f in ("v.png", "viewer.npz", "viewer.ply"):
        assert (tmp_path / f).exists(), f


def test_tau_colour_range_follows_the_data(tmp_path):
    """``--show tau`` after a torsion bump: the range is 0 … the 98th percentile (as for the
    potential), so the colours show the torsion everywhere, not one bump on a flat background."""
    import matplotlib.image as mpimg
    from torsion.viewer.ui import _upper

    v = np.r_[np.linspace(0.0, 1.0, 198), 50.0, 80.0]         # two faces (1%) next to a strong bump
    lo, hi = _upper(v)
    assert lo == 0.0 and 0.9 < hi < 1.1
    assert _upper(np.zeros(5)) == (0.0, 1.0)
    p = subprocess.run([sys.executable, "-m", "torsion", "view", DATA / "torus.obj", "--show", "tau",
                        "--bump", "100:2", "--overlay", "", "--screenshot", tmp_path / "t.png"],
                       capture_output=True, text=True, timeout=240, cwd=REPO,
                       env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    if "no OpenGL/EGL backend" in p.stderr:
        pytest.skip(p.stderr.strip())
    assert p.returncode == 0, p.stderr
    px = mpimg.imread(tmp_path / "t.png")[..., :3]
    px = px[np.any(px < 0.97, axis=2)]
    far = np.linalg.norm(px - np.median(px, axis=0), axis=1) > 0.15
    assert far.mean() > 0.3, far.mean()           # not one flat colour (measured 0.7)


@pytest.mark.parametrize("n", [1, 2])
def test_optimal_field_after_potential_edit_is_the_full_eigensolve(torus, n):
    """The viewer updates the optimal field by the gauge e^{inf} u0; it must equal a full
    eigen-solve for α^LC + d1ᵀf (same eigenvector up to one global phase)."""
    from torsion import hodge, optimal
    st = ViewerState(torus, n=n)
    st.add_bump(face=10, radius=0.3, amplitude=2.0)
    z = st.optimal_field()
    tors = hodge.exact_form(torus, st.potential())
    ref = optimal.optimal_field(torus, None, n=n, torsion=tors, on="faces", tol=1e-8)
    a, b = z ** n, ref.z ** n
    w = torus.face_areas
    overlap = abs(np.sum(w * np.conj(a) * b)) / np.sqrt(np.sum(w * abs(a) ** 2) * np.sum(w * abs(b) ** 2))
    assert overlap > 0.999


def test_parametrization_mode_re_solves_after_a_cone_drag(sphere, tmp_path):
    """The parametrization follows the design: with n = 4 its cones are the singularities; moving
    one (a drag: remove + add at a neighbour) re-solves, an unrelated view change does not."""
    st = ViewerState(sphere, n=4)
    p0 = st.parametrization()
    assert p0.singularities == {v: k for v, k in st.singularities.items() if k}
    assert st.parametrization() is p0                         # cached until an edit
    v0 = next(iter(st.singularities))
    k0 = st.singularities[v0]
    nb = sphere.E[(sphere.E == v0).any(axis=1)].ravel()
    nb = int(nb[(nb != v0) & ~np.isin(nb, list(st.singularities))][0])
    st.remove_singularity(v0)
    st.add_singularity(nb, k0)
    p1 = st.parametrization()
    assert p1 is not p0 and nb in p1.singularities and v0 not in p1.singularities
    assert p1.stats["seam_residual"] <= 1e-9 and p1.stats["integer_residual"] <= 1e-9
    assert st.status.startswith("parametrization:")
    # a torsion bump steers the grid: a new map
    st.add_bump(10)
    assert st.parametrization() is not p1
    p = subprocess.run([sys.executable, "-m", "torsion", "view", DATA / "jittered_sphere.obj", "--n", "4",
                        "--show", "param", "--overlay", "", "--screenshot", tmp_path / "param.png"],
                       capture_output=True, text=True, timeout=240, cwd=REPO,
                       env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    if "no OpenGL/EGL backend" in p.stderr:
        pytest.skip(p.stderr.strip())
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "param.png").exists()
