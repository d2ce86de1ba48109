/*
 * A C client of nape's C ABI (crates/nape-capi/include/nape.h): loads a baked model,
 * steps its scene STEPS times at dt = 1/60 s and prints the state digest, computed here in
 * C from the state read through the ABI, beside the library's own nape_state_digest.
 *
 *   flexion_digest MODEL.nape [STEPS]      (STEPS defaults to 100)
 *
 * Output, one "key value" per line: steps, time, skin_vertices, fe_nodes, bodies,
 * digest_c, digest_abi (digests as 0x%016llx). Exit status 0 on success, 1 when a nape
 * call fails (the message is printed on stderr), 2 on wrong usage.
 *
 * The digest (docs/embedding.md): FNV-1a 64 over the little-endian bytes of every skin
 * vertex coordinate (x y z, model order), then every FE node coordinate (FE body by FE
 * body), then every body pose (translation x y z, quaternion w x y z).
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "nape.h"

static uint64_t fnv1a_f64s(uint64_t h, const double *values, size_t n) {
    for (size_t i = 0; i < n; i++) {
        uint64_t bits;
        memcpy(&bits, &values[i], sizeof bits);
        for (int byte = 0; byte < 8; byte++) { /* little-endian, whatever the host */
            h ^= (bits >> (8 * byte)) & 0xffu;
            h *= UINT64_C(0x100000001b3);
        }
    }
    return h;
}

static int fail(const char *what, NapeStatus status) {
    fprintf(stderr, "flexion_digest: %s failed: %s: %s\n", what, nape_status_name(status),
            nape_last_error());
    return 1;
}

/* Reads a state array through the size-query-then-copy protocol into a malloc'd *out. */
static NapeStatus read_all(NapeWorld *world,
                           NapeStatus (*read)(NapeWorld *, double *, size_t, size_t *),
                           double **out, size_t *len) {
    NapeStatus s = read(world, NULL, 0, len);
    if (s != NAPE_STATUS_OK) return s;
    *out = malloc((*len ? *len : 1) * sizeof **out);
    if (!*out) {
        fprintf(stderr, "flexion_digest: out of memory\n");
        exit(1);
    }
    return read(world, *out, *len, len);
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: flexion_digest MODEL.nape [STEPS]\n");
        return 2;
    }
    long steps = argc == 3 ? strtol(argv[2], NULL, 10) : 100;
    if (steps < 0) {
        fprintf(stderr, "flexion_digest: STEPS must be >= 0\n");
        return 2;
    }

    NapeModel *model = NULL;
    NapeStatus s = nape_model_load_file(argv[1], &model);
    if (s != NAPE_STATUS_OK) return fail("nape_model_load_file", s);
    NapeWorld *world = NULL;
    s = nape_world_new(model, NULL, &world);
    if (s != NAPE_STATUS_OK) return fail("nape_world_new", s);
    NapeCounts counts;
    s = nape_model_counts(model, &counts);
    if (s != NAPE_STATUS_OK) return fail("nape_model_counts", s);
    nape_model_free(model); /* the world owns what it needs */

    const double dt = 1.0 / 60.0;
    for (long i = 0; i < steps; i++) {
        s = nape_world_step(world, dt, NULL);
        if (s != NAPE_STATUS_OK) return fail("nape_world_step", s);
    }

    uint64_t h = UINT64_C(0xcbf29ce484222325);
    size_t skin_len = 0, poses_len = 0, fe_len_total = 0;
    double *skin = NULL, *poses = NULL;
    s = read_all(world, nape_world_skin_positions, &skin, &skin_len);
    if (s != NAPE_STATUS_OK) return fail("nape_world_skin_positions", s);
    h = fnv1a_f64s(h, skin, skin_len);
    for (size_t f = 0; f < counts.fe_bodies; f++) {
        const double *nodes = NULL;
        size_t len = 0;
        s = nape_world_fe_nodes_borrow(world, f, &nodes, &len);
        if (s != NAPE_STATUS_OK) return fail("nape_world_fe_nodes_borrow", s);
        h = fnv1a_f64s(h, nodes, len);
        fe_len_total += len;
    }
    s = read_all(world, nape_world_body_poses, &poses, &poses_len);
    if (s != NAPE_STATUS_OK) return fail("nape_world_body_poses", s);
    h = fnv1a_f64s(h, poses, poses_len);

    uint64_t abi = 0;
    s = nape_state_digest(world, &abi);
    if (s != NAPE_STATUS_OK) return fail("nape_state_digest", s);
    double time = 0.0;
    s = nape_world_time(world, &time);
    if (s != NAPE_STATUS_OK) return fail("nape_world_time", s);

    printf("steps %ld\n", steps);
    printf("time %.17g\n", time);
    printf("skin_vertices %zu\n", skin_len / 3);
    printf("fe_nodes %zu\n", fe_len_total / 3);
    printf("bodies %zu\n", poses_len / 7);
    printf("digest_c 0x%016" PRIx64 "\n", h);
    printf("digest_abi 0x%016" PRIx64 "\n", abi);
    free(skin);
    free(poses);
    nape_world_free(world);
    return 0;
}
