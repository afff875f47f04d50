// Exact polyhedral geodesics (MMP, Kirsanov's implementation as shipped in the pygeodesic
// package) from one source to many targets with ONE propagation: the window propagation covers
// the whole mesh once, then every target's shortest path is traced back through the windows.
// pygeodesic's geodesicDistance() propagates anew for every (source, target) pair; the paths are
// the same (trace_back reads the windows of a complete propagation).  Used by
// benchmarks/mmp_paths.py (built on first use into out/build/, C ABI through ctypes).
#include <cmath>
#include <cstring>
#include <iostream>
#include <sstream>
#include <vector>
#include "geodesic_algorithm_exact.h"

extern "C" int mmp_source_paths(const double* V, int nV, const int* F, int nF, int source,
                                const int* targets, int nT, double* dist, double* first, double* length)
{
    // dist (nV): exact distance from source at every vertex (inf where unreachable);
    // first (nT x 3): the point of each target's shortest path next to the source (NaN if none);
    // length (nT): the length of that path.
    std::vector<double> points(V, V + 3 * (size_t)nV);
    std::vector<unsigned> faces(F, F + 3 * (size_t)nF);
    geodesic::Mesh mesh;
    std::ostringstream quiet;                 // initialize_mesh_data prints mesh statistics to cout
    std::streambuf* out = std::cout.rdbuf(quiet.rdbuf());
    mesh.initialize_mesh_data(points, faces);
    std::cout.rdbuf(out);
    geodesic::GeodesicAlgorithmExact algorithm(&mesh);
    std::vector<geodesic::SurfacePoint> sources(1, geodesic::SurfacePoint(&mesh.vertices()[source]));
    algorithm.propagate(sources, geodesic::GEODESIC_INF, NULL);
    for (int i = 0; i < nV; ++i) {
        geodesic::SurfacePoint p(&mesh.vertices()[i]);
        double d;
        algorithm.best_source(p, d);
        dist[i] = d;
    }
    const double* s = V + 3 * (size_t)source;
    std::vector<geodesic::SurfacePoint> path;
    for (int k = 0; k < nT; ++k) {
        geodesic::SurfacePoint t(&mesh.vertices()[targets[k]]);
        path.clear();
        algorithm.trace_back(t, path);
        for (int c = 0; c < 3; ++c) first[3 * k + c] = NAN;
        length[k] = geodesic::length(path);
        if (path.size() < 2) continue;
        double d0 = 0, d1 = 0;
        for (int c = 0; c < 3; ++c) {
            d0 += (path.front().xyz()[c] - s[c]) * (path.front().xyz()[c] - s[c]);
            d1 += (path.back().xyz()[c] - s[c]) * (path.back().xyz()[c] - s[c]);
        }
        geodesic::SurfacePoint& q = d0 < d1 ? path[1] : path[path.size() - 2];
        for (int c = 0; c < 3; ++c) first[3 * k + c] = q.xyz()[c];
    }
    return 0;
}
