/*
 * test_outfile: lib/mcs_outfile (atomic output files) and the EXR writer on top of it.
 *
 * A symlink planted at the old fixed temporary name "<out>.tmp" is neither followed nor
 * becomes the output; two forked writers to one output leave a complete EXR of one of them;
 * output == input (same inode, also through a hard link or a symlink) and a missing or
 * unwritable directory are refused by the precheck; abort leaves nothing behind; created
 * files get mode 0644 under umask 022. Files live in a fresh directory under $TMPDIR.
 */
#include "mcs_test.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "mcs_exr.h"
#include "mcs_outfile.h"

#define VICTIM_TEXT    "precious\n"
#define PAYLOAD_TEXT   "payload bytes\n"
#define BUF_BYTES      256
#define RACE_W         512 /* big enough that two writers overlap in time */
#define RACE_H         384
#define RACE_ROUNDS    4 /* writes per writer process */
#define RACE_WRITERS   2
#define TEST_UMASK     022
#define EXPECTED_MODE  0644
#define MODE_BITS      0777
#define READ_ONLY_MODE 0500
#define FULL_MODE      0700
#define LINK_BYTES     (MCS_OUTFILE_PATH_MAX + 8) /* an output path plus ".tmp" */

static size_t read_file(const char *path, char *buf, size_t size)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return 0;
    const size_t n = fread(buf, 1, size - 1, f);
    buf[n] = '\0';
    fclose(f);
    return n;
}

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fputs(text, f) >= 0, 1);
    assert_int_equal(fclose(f), 0);
}

/* Entries of the test directory whose name starts with prefix. */
static int count_prefixed(const char *prefix)
{
    DIR *d = opendir(mcs_test_tmpdir());
    assert_non_null(d);
    int n = 0;
    for (struct dirent *e; (e = readdir(d)) != NULL;)
        n += strncmp(e->d_name, prefix, strlen(prefix)) == 0;
    closedir(d);
    return n;
}

static void test_symlink_not_followed(void **state)
{
    (void)state;
    char victim[MCS_OUTFILE_PATH_MAX], out[MCS_OUTFILE_PATH_MAX], link[LINK_BYTES];
    snprintf(victim, sizeof victim, "%s", mcs_test_tmp_path("victim.txt"));
    snprintf(out, sizeof out, "%s", mcs_test_tmp_path("sl.out"));
    snprintf(link, sizeof link, "%s.tmp", out);
    write_text(victim, VICTIM_TEXT);
    assert_int_equal(symlink(victim, link), 0);

    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_outfile_write_all(out, PAYLOAD_TEXT, strlen(PAYLOAD_TEXT), err), MCS_OK);
    char buf[BUF_BYTES];
    read_file(victim, buf, sizeof buf);
    assert_string_equal(buf, VICTIM_TEXT);
    struct stat st;
    assert_int_equal(lstat(out, &st), 0);
    assert_true(S_ISREG(st.st_mode)); /* not the planted link */
    read_file(out, buf, sizeof buf);
    assert_string_equal(buf, PAYLOAD_TEXT);

    /* The same through the EXR writer. */
    char exr[MCS_OUTFILE_PATH_MAX], exr_link[LINK_BYTES];
    snprintf(exr, sizeof exr, "%s", mcs_test_tmp_path("sl.exr"));
    snprintf(exr_link, sizeof exr_link, "%s.tmp", exr);
    assert_int_equal(symlink(victim, exr_link), 0);
    float rgb[MCS_EXR_RGB_CHANNELS] = {1.0f, 2.0f, 3.0f};
    assert_int_equal(mcs_exr_write_rgb(exr, rgb, 1, 1, MCS_EXR_FLOAT, err), MCS_OK);
    read_file(victim, buf, sizeof buf);
    assert_string_equal(buf, VICTIM_TEXT);
    assert_int_equal(lstat(exr, &st), 0);
    assert_true(S_ISREG(st.st_mode));
    /* Only the planted links remain beside the outputs: no stray temporary files. */
    assert_int_equal(count_prefixed("sl."), 4);
}

/* Image of one writer: every sample holds its id, so the winner is recognisable. */
static void race_writer(const char *path, float id)
{
    const size_t n = (size_t)RACE_W * RACE_H * MCS_EXR_RGB_CHANNELS;
    float *rgb = malloc(n * sizeof *rgb);
    if (!rgb)
        _exit(EXIT_FAILURE);
    for (size_t i = 0; i < n; i++)
        rgb[i] = id;
    int rc = EXIT_SUCCESS;
    for (int k = 0; k < RACE_ROUNDS && rc == EXIT_SUCCESS; k++)
        if (mcs_exr_write_rgb(path, rgb, RACE_W, RACE_H, MCS_EXR_FLOAT, NULL) != MCS_OK)
            rc = EXIT_FAILURE;
    free(rgb);
    _exit(rc);
}

static void test_concurrent_writers(void **state)
{
    (void)state;
    char out[MCS_OUTFILE_PATH_MAX];
    snprintf(out, sizeof out, "%s", mcs_test_tmp_path("race.exr"));
    pid_t pid[RACE_WRITERS];
    for (int w = 0; w < RACE_WRITERS; w++) {
        pid[w] = fork();
        assert_true(pid[w] >= 0);
        if (pid[w] == 0)
            race_writer(out, (float)(w + 1));
    }
    for (int w = 0; w < RACE_WRITERS; w++) {
        int status = 0;
        assert_int_equal(waitpid(pid[w], &status, 0), pid[w]);
        assert_true(WIFEXITED(status));
        assert_int_equal(WEXITSTATUS(status), EXIT_SUCCESS);
    }
    float *rgb = NULL;
    uint32_t w = 0, h = 0;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_exr_read_rgb(out, NULL, MCS_EXR_RGB_PLANAR, &rgb, &w, &h, err), MCS_OK);
    assert_int_equal(w, RACE_W);
    assert_int_equal(h, RACE_H);
    const float id = rgb[0];
    assert_true(id == 1.0f || id == 2.0f);
    for (size_t i = 0; i < (size_t)w * h * MCS_EXR_RGB_CHANNELS; i++)
        if (rgb[i] != id)
            fail_msg("sample %zu is %g in a file of writer %g", i, (double)rgb[i], (double)id);
    free(rgb);
    assert_int_equal(count_prefixed("race.exr."), 0); /* no temporary file left */
}

static void test_output_is_input(void **state)
{
    (void)state;
    char in[MCS_OUTFILE_PATH_MAX], hard[MCS_OUTFILE_PATH_MAX], soft[MCS_OUTFILE_PATH_MAX];
    snprintf(in, sizeof in, "%s", mcs_test_tmp_path("scene.pbrt"));
    snprintf(hard, sizeof hard, "%s", mcs_test_tmp_path("hard.pbrt"));
    snprintf(soft, sizeof soft, "%s", mcs_test_tmp_path("soft.pbrt"));
    write_text(in, VICTIM_TEXT);
    assert_int_equal(link(in, hard), 0);
    assert_int_equal(symlink(in, soft), 0);
    const char *inputs[] = {NULL, in};
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_outfile_precheck(in, inputs, 2, err), MCS_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(err, in));
    assert_int_equal(mcs_outfile_precheck(hard, inputs, 2, err), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_outfile_precheck(soft, inputs, 2, err), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_outfile_precheck(mcs_test_tmp_path("new.exr"), inputs, 2, err), MCS_OK);
    assert_int_equal(mcs_outfile_precheck(in, NULL, 0, err), MCS_OK); /* no inputs named */
}

static void test_bad_directory(void **state)
{
    (void)state;
    char err[MCS_ERR_LEN] = "";
    const char *missing = mcs_test_tmp_path("no/such/dir/out.exr");
    assert_int_equal(mcs_outfile_precheck(missing, NULL, 0, err), MCS_ERR_IO);
    assert_non_null(strstr(err, missing));
    assert_int_equal(mcs_outfile_precheck("", NULL, 0, err), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_outfile_precheck(mcs_test_tmpdir(), NULL, 0, err),
                     MCS_ERR_INVALID_ARGUMENT); /* a directory */
    struct mcs_outfile f;
    assert_int_equal(mcs_outfile_open(&f, missing, err), MCS_ERR_IO);
    assert_int_equal(f.fd, -1);
    mcs_outfile_abort(&f); /* safe after a failed open */

    const char *ro = mcs_test_tmp_path("ro");
    assert_int_equal(mkdir(ro, READ_ONLY_MODE), 0);
    char inside[LINK_BYTES];
    snprintf(inside, sizeof inside, "%s/out.exr", ro);
    if (geteuid() != 0) /* root writes anywhere */
        assert_int_equal(mcs_outfile_precheck(inside, NULL, 0, err), MCS_ERR_IO);
    assert_int_equal(chmod(ro, FULL_MODE), 0);
    assert_int_equal(mcs_outfile_precheck(inside, NULL, 0, err), MCS_OK);
}

static void test_abort_and_mode(void **state)
{
    (void)state;
    char err[MCS_ERR_LEN] = "";
    const char *out = mcs_test_tmp_path("ab.out");
    struct mcs_outfile f;
    assert_int_equal(mcs_outfile_open(&f, out, err), MCS_OK);
    assert_int_equal(write(f.fd, PAYLOAD_TEXT, strlen(PAYLOAD_TEXT)),
                     (ssize_t)strlen(PAYLOAD_TEXT));
    mcs_outfile_abort(&f);
    mcs_outfile_abort(&f); /* twice */
    struct stat st;
    assert_int_equal(stat(out, &st), -1);
    assert_int_equal(count_prefixed("ab.out"), 0);

    const mode_t old = umask(TEST_UMASK);
    assert_int_equal(mcs_outfile_open(&f, out, err), MCS_OK);
    assert_int_equal(mcs_outfile_commit(&f, err), MCS_OK);
    mcs_outfile_abort(&f); /* after commit: keeps the output */
    umask(old);
    assert_int_equal(stat(out, &st), 0);
    assert_int_equal(st.st_mode & MODE_BITS, EXPECTED_MODE);
    assert_int_equal(count_prefixed("ab.out"), 1);
}

static int setup(void **state)
{
    (void)state;
    return mcs_test_tmpdir_create("outfile");
}

static int teardown(void **state)
{
    (void)state;
    return mcs_test_tmpdir_remove();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_symlink_not_followed), cmocka_unit_test(test_concurrent_writers),
        cmocka_unit_test(test_output_is_input),      cmocka_unit_test(test_bad_directory),
        cmocka_unit_test(test_abort_and_mode),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
