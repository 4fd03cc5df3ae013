/*
 * test_adaptive_gain: adaptive sampling pays where the variance is strongly non-uniform.
 *
 * tests/scenes/split (64×64: a fast-converging directly lit compartment beside a noisy one lit
 * only by bounced light) rendered by a real mcstatd and mcstat-worker three times to the same
 * mean sample count, with the same seed, against the shipped reference: uniform noisy, uniform
 * mcl and asm+mcl. From each job's convergence.csv: asm+mcl's final denoised relMSE is below
 * uniform mcl's, which is below uniform noisy's (each by a stated factor), and asm+mcl's
 * denoised relMSE falls from each written image to the next (by a stated factor). Wall time is
 * left to the benchmark.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_daemon_peer.h"

#define SCENE_REL    "tests/scenes/split/scene.pbrt"
#define REF_REL      "tests/scenes/split/reference.exr"
#define SPP          "128" /* asm+mcl: 32 uniform, then 3 iterations of 32 per pixel on average */
#define RUN_S        120.0
#define ROWS_MAX     64 /* convergence.csv rows read */
#define CSV_COLS     16
#define COL_SPP      8    /* mean_spp */
#define COL_NOISY    10   /* relmse_noisy */
#define COL_DENOISED 11   /* relmse_denoised */
#define IMAGES_MIN   3    /* asm+mcl to 128 spp writes images at 32, 64 and 128 */
#define SPP_SLACK    0.01 /* asm+mcl's mean spp: its rounded budgets may miss the target a little */
/* Bounds on the ratios, above those measured (README.md of the scene has them). The guard of
   the 4-spp fixes made uniform mcl 24 % better here and asm+mcl 2 %, so the gain over mcl has
   the smallest margin: 0.95 still fails a budget that spreads samples uniformly (≈ 1.0) or
   inverts them (1.2). */
#define GAIN_OVER_MCL   0.95 /* asm+mcl denoised ≤ this × uniform mcl (0.894 relative, r 10) */
#define GAIN_OVER_NOISY 0.6  /* uniform mcl denoised ≤ this × uniform noisy (0.32) */
#define FALL_PER_IMAGE  0.9  /* each written image's error ≤ this × the one before (≤ 0.74) */

static struct peer_farm farm;

/* The measured rows of one convergence.csv: mean spp and the two relMSE. */
struct curve {
    int n;
    double spp[ROWS_MAX], noisy[ROWS_MAX], denoised[ROWS_MAX];
};

/* Run `mcstat args...` to exit status 0; its stdout (malloc'd). */
static char *mcstat(const char *const *args)
{
    const char *out = mcs_test_tmp_path("cmd.out"), *err = mcs_test_tmp_path("cmd.err");
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, out, err, RUN_S), 0, args[0],
                           err);
    return mcs_test_read_file(out);
}

/* Split one CSV line into cols fields (an empty field is -1: not measured); the fields read. */
static int csv_fields(const char *line, double *f, int cols)
{
    int k = 0;
    for (const char *p = line; k < cols;) {
        f[k++] = *p == ',' || *p == '\n' || *p == '\0' ? -1 : strtod(p, NULL);
        const char *q = strpbrk(p, ",\n");
        if (!q || *q == '\n')
            break;
        p = q + 1;
    }
    return k;
}

/* The rows of path with a measured relmse_noisy (the header line skipped). */
static void read_curve(const char *path, struct curve *c)
{
    char *text = mcs_test_read_file(path);
    assert_non_null(text);
    c->n = 0;
    for (const char *line = strchr(text, '\n'); line && line[1] && c->n < ROWS_MAX;
         line = strchr(line + 1, '\n')) {
        double f[CSV_COLS];
        if (csv_fields(line + 1, f, CSV_COLS) != CSV_COLS)
            fail_msg("%s: a row without %d fields: %.80s", path, CSV_COLS, line + 1);
        if (f[COL_NOISY] < 0)
            continue;
        c->spp[c->n] = f[COL_SPP];
        c->noisy[c->n] = f[COL_NOISY];
        c->denoised[c->n] = f[COL_DENOISED];
        c->n++;
    }
    free(text);
    if (c->n == 0)
        fail_msg("%s: no measured row", path);
}

/* Submit variant to SPP mean spp with the reference, wait, fetch; its convergence curve. */
static void run_job(const char *variant, struct curve *c)
{
    char scene[PEER_PATH_MAX], reference[PEER_PATH_MAX];
    snprintf(scene, sizeof scene, "%s/" SCENE_REL, mcs_test_source_dir());
    snprintf(reference, sizeof reference, "%s/" REF_REL, mcs_test_source_dir());
    const char *submit[] = {"submit", scene,       "--variant",    variant,
                            "--spp",  SPP,         "--reference",  reference,
                            "--wait", "--connect", farm.unix_addr, NULL};
    char *out = mcstat(submit);
    char id[32], dir[PEER_PATH_MAX], csv[2 * PEER_PATH_MAX];
    snprintf(id, sizeof id, "%llu", strtoull(out, NULL, 10));
    free(out);
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(variant));
    const char *fetch[] = {"fetch", id, "-o", dir, "--connect", farm.unix_addr, NULL};
    free(mcstat(fetch));
    snprintf(csv, sizeof csv, "%s/convergence.csv", dir);
    read_curve(csv, c);
    print_message("%s:", variant);
    for (int i = 0; i < c->n; i++)
        print_message(" %g spp %.4g/%.4g", c->spp[i], c->noisy[i], c->denoised[i]);
    print_message(" (relMSE noisy/denoised)\n");
}

static void test_adaptive_gain(void **state)
{
    (void)state;
    struct curve noisy, mcl, asm_mcl;
    run_job("noisy", &noisy);
    run_job("mcl", &mcl);
    run_job("asm+mcl", &asm_mcl);
    const double spp = strtod(SPP, NULL);
    assert_true(noisy.spp[noisy.n - 1] == spp && mcl.spp[mcl.n - 1] == spp);
    if (fabs(asm_mcl.spp[asm_mcl.n - 1] - spp) > SPP_SLACK * spp)
        fail_msg("asm+mcl ended at %g mean spp, not %g", asm_mcl.spp[asm_mcl.n - 1], spp);
    const double e_noisy = noisy.noisy[noisy.n - 1];
    const double e_mcl = mcl.denoised[mcl.n - 1];
    const double e_asm = asm_mcl.denoised[asm_mcl.n - 1];
    print_message("final relMSE at %s spp: noisy %.4g, mcl %.4g, asm+mcl %.4g (asm+mcl/mcl "
                  "%.3f, mcl/noisy %.3f)\n",
                  SPP, e_noisy, e_mcl, e_asm, e_asm / e_mcl, e_mcl / e_noisy);
    if (!(e_mcl <= GAIN_OVER_NOISY * e_noisy))
        fail_msg("uniform mcl %.4g is not below %.2f x uniform noisy %.4g", e_mcl, GAIN_OVER_NOISY,
                 e_noisy);
    if (!(e_asm <= GAIN_OVER_MCL * e_mcl))
        fail_msg("asm+mcl %.4g is not below %.2f x uniform mcl %.4g", e_asm, GAIN_OVER_MCL, e_mcl);
    assert_true(asm_mcl.n >= IMAGES_MIN);
    for (int i = 1; i < asm_mcl.n; i++)
        if (!(asm_mcl.denoised[i] <= FALL_PER_IMAGE * asm_mcl.denoised[i - 1]))
            fail_msg("asm+mcl: relMSE %.4g at %g spp is not below %.2f x %.4g at %g spp",
                     asm_mcl.denoised[i], asm_mcl.spp[i], FALL_PER_IMAGE, asm_mcl.denoised[i - 1],
                     asm_mcl.spp[i - 1]);
}

static int setup(void **state)
{
    (void)state;
    return peer_farm_start(&farm, "adaptive_gain");
}

static int teardown(void **state)
{
    (void)state;
    return peer_farm_stop(&farm);
}

int main(void)
{
    mcs_test_bin_dir();
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_adaptive_gain)};
    return cmocka_run_group_tests(tests, setup, teardown);
}
