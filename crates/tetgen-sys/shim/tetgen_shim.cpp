// C ABI shim over Debian's TetGen 1.5 library (libtet). TetGen is AGPL-3.0-or-later; so is
// the crate that builds this file.
//
// TetGen reports errors by throwing an int (when built with TETLIBRARY, as Debian's libtet
// is); this shim catches it and every other C++ exception so that none crosses into Rust.
// Assertion failures inside TetGen still abort the process: callers that cannot trust their
// input run this in a child process.

#ifndef TETLIBRARY
#define TETLIBRARY
#endif
#include <tetgen.h>

#include <cstdlib>
#include <cstring>
#include <new>

namespace {

// Copies `count` elements into a fresh malloc'd block (NULL for count 0). Returns false on
// allocation failure.
template <typename T>
bool copy_out(const T *src, long count, T **dst) {
    *dst = nullptr;
    if (count <= 0 || src == nullptr) {
        return true;
    }
    *dst = static_cast<T *>(std::malloc(sizeof(T) * static_cast<size_t>(count)));
    if (*dst == nullptr) {
        return false;
    }
    std::memcpy(*dst, src, sizeof(T) * static_cast<size_t>(count));
    return true;
}

}  // namespace

extern "C" {

struct nape_tet_input {
    const double *points;              // 3 * n_points
    int n_points;
    const int *facet_sizes;            // n_facets corner counts (one polygon per facet)
    const int *facet_corners;          // concatenated corner indices, zero-based
    const int *facet_markers;          // n_facets markers, or NULL
    int n_facets;
    const double *holes;               // 3 * n_holes
    int n_holes;
    const double *regions;             // 5 * n_regions: x, y, z, attribute, max volume
    int n_regions;
};

struct nape_tet_output {
    double *points;                    // 3 * n_points
    int n_points;
    int *tets;                         // 4 * n_tets, zero-based
    int n_tets;
    double *tet_attributes;            // n_tet_attributes * n_tets
    int n_tet_attributes;
    int *faces;                        // 3 * n_faces boundary triangles, zero-based
    int *face_markers;                 // n_faces
    int n_faces;
};

void nape_tet_free(nape_tet_output *out) {
    if (out == nullptr) {
        return;
    }
    std::free(out->points);
    std::free(out->tets);
    std::free(out->tet_attributes);
    std::free(out->faces);
    std::free(out->face_markers);
    std::memset(out, 0, sizeof(*out));
}

// Runs tetrahedralize(switches, in, out). Returns 0 on success, TetGen's thrown code (1 out
// of memory, 2 internal error, 3 self-intersection, 4 small feature, 5 close facets, 10
// input error), -1 for std::bad_alloc, -2 for any other exception, -3 when the switch string
// is too long, -4 when copying the result failed.
int nape_tet_run(const char *switches, const nape_tet_input *in, nape_tet_output *result) {
    std::memset(result, 0, sizeof(*result));
    char sw[1024];
    if (std::strlen(switches) >= sizeof(sw)) {
        return -3;
    }
    std::strcpy(sw, switches);
    try {
        tetgenio tin;
        tetgenio tout;
        tin.firstnumber = 0;
        tin.numberofpoints = in->n_points;
        tin.pointlist = new REAL[3 * static_cast<size_t>(in->n_points)];
        std::memcpy(tin.pointlist, in->points, sizeof(REAL) * 3 * static_cast<size_t>(in->n_points));

        tin.numberoffacets = in->n_facets;
        tin.facetlist = new tetgenio::facet[static_cast<size_t>(in->n_facets)];
        tin.facetmarkerlist = new int[static_cast<size_t>(in->n_facets)];
        // Zero the facets first so that deinitialize() can free a partially filled list.
        for (int f = 0; f < in->n_facets; ++f) {
            tin.facetlist[f].polygonlist = nullptr;
            tin.facetlist[f].numberofpolygons = 0;
            tin.facetlist[f].holelist = nullptr;
            tin.facetlist[f].numberofholes = 0;
            tin.facetmarkerlist[f] = in->facet_markers ? in->facet_markers[f] : 0;
        }
        size_t k = 0;
        for (int f = 0; f < in->n_facets; ++f) {
            tetgenio::facet &fa = tin.facetlist[f];
            fa.polygonlist = new tetgenio::polygon[1];
            fa.numberofpolygons = 1;
            tetgenio::polygon &p = fa.polygonlist[0];
            int n = in->facet_sizes[f];
            p.numberofvertices = n;
            p.vertexlist = new int[static_cast<size_t>(n)];
            for (int c = 0; c < n; ++c) {
                p.vertexlist[c] = in->facet_corners[k++];
            }
        }
        if (in->n_holes > 0) {
            tin.numberofholes = in->n_holes;
            tin.holelist = new REAL[3 * static_cast<size_t>(in->n_holes)];
            std::memcpy(tin.holelist, in->holes, sizeof(REAL) * 3 * static_cast<size_t>(in->n_holes));
        }
        if (in->n_regions > 0) {
            tin.numberofregions = in->n_regions;
            tin.regionlist = new REAL[5 * static_cast<size_t>(in->n_regions)];
            std::memcpy(tin.regionlist, in->regions, sizeof(REAL) * 5 * static_cast<size_t>(in->n_regions));
        }

        tetrahedralize(sw, &tin, &tout);

        bool ok = true;
        result->n_points = tout.numberofpoints;
        ok = ok && copy_out(tout.pointlist, 3L * tout.numberofpoints, &result->points);
        if (tout.numberofcorners != 4 && tout.numberoftetrahedra > 0) {
            nape_tet_free(result);
            return 2;
        }
        result->n_tets = tout.numberoftetrahedra;
        ok = ok && copy_out(tout.tetrahedronlist, 4L * tout.numberoftetrahedra, &result->tets);
        result->n_tet_attributes = tout.numberoftetrahedronattributes;
        ok = ok && copy_out(tout.tetrahedronattributelist,
                            static_cast<long>(tout.numberoftetrahedronattributes) * tout.numberoftetrahedra,
                            &result->tet_attributes);
        result->n_faces = tout.numberoftrifaces;
        ok = ok && copy_out(tout.trifacelist, 3L * tout.numberoftrifaces, &result->faces);
        ok = ok && copy_out(tout.trifacemarkerlist, static_cast<long>(tout.numberoftrifaces),
                            &result->face_markers);
        if (!ok) {
            nape_tet_free(result);
            return -4;
        }
        return 0;
    } catch (int code) {
        nape_tet_free(result);
        return code;
    } catch (const std::bad_alloc &) {
        nape_tet_free(result);
        return -1;
    } catch (...) {
        nape_tet_free(result);
        return -2;
    }
}

}  // extern "C"
