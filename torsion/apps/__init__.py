"""Batch applications, one module per experiment of the paper.

Each module has ``run(mesh_path=None, out=..., **options) -> dict`` (the API the ``torsion``
command, the batch runner and the figure script call), ``parser()`` (its options, built from the
shared vocabulary of :mod:`torsion.apps._common`) and ``main(argv=None)``.  ``apps/NAME.py`` in
the repository are thin scripts calling the command.  Default mesh: a bundled one from ``data/``.

:data:`MESH_APPS` names the applications that run on one mesh (what ``torsion batch APP FOLDER``
runs on every mesh of a folder) by their command name; :data:`STUDIES` the accuracy studies.
"""

#: command name -> (module in torsion.apps, one-line description): applications on one mesh
MESH_APPS = {
    "info": ("info", "mesh counts, χ, genus, boundary loops, components, triangle quality, validation"),
    "connections": ("connections", "α^LC (Eq. 10), torsion τ = α − α^LC (Eq. 11) statistics and pictures"),
    "trivial": ("fig3", "torsion-controlled trivial connections and their parallel fields (Fig. 3)"),
    "optimal": ("fig4", "smoothest (Knöppel 2013) fields for connections with torsion (Fig. 4)"),
    "stripes": ("fig4", "stripe patterns (Knöppel 2015) of optimal fields with torsion (Fig. 4)"),
    "logmap": ("fig1", "log map by the vector heat method with a torsion-twisted connection (Fig. 1)"),
    "distance": ("distance", "geodesic distance to one or many sources by the heat method (Crane et al. 2013)"),
    "transport": ("transport", "tangent vectors from many sources transported in one vector heat solve, with torsion"),
    "parametrize": ("parametrize", "seamless and integer-grid parametrization through the torsion of a cross field, quad mesh"),
    "curvature": ("curvature", "curvature of α^LC vs the angle defect on one mesh (Sec. 5)"),
}

#: study name -> (module, description): ``torsion accuracy STUDY``
STUDIES = {
    "fig5": ("fig5", "hinge vs α^LC error on random quadratic surfaces (Fig. 5)"),
    "fig6": ("fig6", "convergence of trivial connections to the analytic sphere field (Fig. 6)"),
    "dual": ("dual_sensitivity", "sensitivity of α^LC to the choice of dual mesh (Sec. 4.4)"),
    "curvature": ("curvature", "curvature of α^LC vs the angle defect (Sec. 5)"),
}


def app_module(name: str) -> str:
    """The module (in torsion.apps) of a command or study name, or of a module name itself."""
    if name in MESH_APPS:
        return MESH_APPS[name][0]
    if name in STUDIES:
        return STUDIES[name][0]
    return name
