/*
 * test_daemon_checkpoint: what a crash leaves in a job's directory does not outlive the
 * restart, and the job still ends.
 *
 * A daemon killed (SIGKILL) while it writes a checkpoint leaves mcs_outfile's temporary file
 * ("ckpt-N.bin.<16 hex>.tmp") that no rename ever claims; the restarted daemon must remove
 * it (a 1 Mpx mcl job's is 0.4 GB) and keep every other file, and the job must resume from
 * its last good checkpoint and finish.
 */
#include "test_daemon_peer.h"

#include <dirent.h>

#define JOB_SIDE    64 /* film side, pixels (4 tiles of 32) */
#define JOB_SPP     16 /* exponential schedule 4, 4, 8: three iterations */
#define JOB_AFTER   1  /* iterations before the kill */
#define STALE       "ckpt-00000002.bin.0123456789abcdef.tmp" /* mcs_outfile's temporary form */
#define NOT_OURS1   "ckpt-00000002.bin.0123.tmp"             /* too few hex digits */
#define NOT_OURS2   "ckpt-00000002.bin.0123456789ABCDEF.tmp" /* upper case: not mcs_outfile's */
#define NOT_OURS3   "notes.txt"
#define STALE_BYTES 4096                /* a write cut short */
#define PATH_BUF    (2 * PEER_PATH_MAX) /* a job directory and a file name in it */

static const char *const daemon_sets[] = {"tile_size=32", NULL};

static void plant(const char *dir, const char *name)
{
    char path[PATH_BUF + 64];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    for (int i = 0; i < STALE_BYTES; i++)
        fputc(i & 0xff, f);
    assert_int_equal(fclose(f), 0);
}

static int present(const char *dir, const char *name)
{
    char path[PATH_BUF + 64];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return mcs_test_exists(path);
}

static void test_stale_temporary_removed(void **state)
{
    (void)state;
    struct peer_daemon dmn;
    struct peer client, worker;
    char dir[PEER_PATH_MAX], jobdir[PATH_BUF];
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path("state"));
    peer_daemon_start(&dmn, dir, daemon_sets);
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    const uint64_t id = peer_submit(&client, "mcl", JOB_SIDE, JOB_SPP);
    snprintf(jobdir, sizeof jobdir, "%s/jobs/%llu", dir, (unsigned long long)id);
    peer_drive(&client, &worker, id, JOB_AFTER);
    peer_close(&worker);
    peer_close(&client);
    kill(dmn.pid, SIGKILL);
    mcs_test_wait(dmn.pid, PEER_DAEMON_START_S);

    const char *const planted[] = {STALE, NOT_OURS1, NOT_OURS2, NOT_OURS3};
    for (size_t i = 0; i < sizeof planted / sizeof planted[0]; i++)
        plant(jobdir, planted[i]);
    peer_daemon_start(&dmn, dir, daemon_sets);
    assert_false(present(jobdir, STALE));
    for (size_t i = 1; i < sizeof planted / sizeof planted[0]; i++)
        assert_true(present(jobdir, planted[i]));
    char *log = mcs_test_read_file(dmn.err);
    assert_non_null(strstr(log, STALE));
    free(log);

    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    assert_int_equal(peer_job_info(&client, id).iteration, JOB_AFTER);
    peer_drive(&client, &worker, id, 0);
    peer_close(&worker);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stale_temporary_removed),
    };
    return mcs_test_run_in_tmpdir("daemon_checkpoint", tests, sizeof tests / sizeof tests[0]);
}
