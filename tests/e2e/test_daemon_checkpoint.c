/*
 * test_daemon_checkpoint: what a crash leaves in a job's directory does not outlive the
 * restart, and the job still ends.
 *
 * A daemon killed (SIGKILL) while it writes a checkpoint or an output leaves mcs_outfile's
 * temporary file ("ckpt-N.bin.<16 hex>.tmp", "stats.exr.<16 hex>.tmp") that no rename ever
 * claims; the restarted daemon must remove it (a 1 Mpx mcl job's is 0.4 GB) and keep every
 * other file, and the job must resume from its last good checkpoint and finish. A checkpoint
 * whose checksum holds but whose job state is unknown is refused with a message, and the
 * previous one is used.
 */
#include "test_daemon_peer.h"

#include <dirent.h>
#include <limits.h>
#include <xxhash.h>

#define JOB_SIDE      64 /* film side, pixels (4 tiles of 32) */
#define JOB_SPP       16 /* exponential schedule 4, 4, 8: three iterations */
#define JOB_AFTER     1  /* iterations before the kill */
#define STALE1        "ckpt-00000002.bin.0123456789abcdef.tmp" /* mcs_outfile's temporaries */
#define STALE2        "stats.exr.fedcba9876543210.tmp"
#define NOT_OURS1     "ckpt-00000002.bin.0123.tmp"             /* too few hex digits */
#define NOT_OURS2     "ckpt-00000002.bin.0123456789ABCDEF.tmp" /* upper case: not mcs_outfile's */
#define NOT_OURS3     "stats.exr0123456789abcdef.tmp"          /* no dot before the digits */
#define NOT_OURS4     "notes.txt"
#define STALE_BYTES   4096                /* a write cut short */
#define PATH_BUF      (2 * PEER_PATH_MAX) /* a job directory and a file name in it */
#define BAD_STATE     77                  /* no enum job_state has it */
#define BAD_STATE_AT  (sizeof(uint64_t) + sizeof(uint32_t)) /* after the id and the iteration */
#define CKPT_HASH_LEN 8                                     /* the file's trailing XXH3-64 */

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

/* A job of its own state directory `tag`, driven through JOB_AFTER iterations, then the daemon
 * SIGKILLed; its id and directories come back. */
struct crashed {
    uint64_t id;
    char dir[PEER_PATH_MAX], jobdir[PATH_BUF];
};

static void run_and_kill(const char *tag, struct crashed *c)
{
    struct peer_daemon dmn;
    struct peer client, worker;
    snprintf(c->dir, sizeof c->dir, "%s", mcs_test_tmp_path(tag));
    peer_daemon_start(&dmn, c->dir, daemon_sets);
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    c->id = peer_submit(&client, "mcl", JOB_SIDE, JOB_SPP);
    snprintf(c->jobdir, sizeof c->jobdir, "%s/jobs/%llu", c->dir, (unsigned long long)c->id);
    peer_drive(&client, &worker, c->id, JOB_AFTER);
    peer_close(&worker);
    peer_close(&client);
    kill(dmn.pid, SIGKILL);
    mcs_test_wait(dmn.pid, PEER_DAEMON_START_S);
}

/* The restarted daemon (dmn, started) has the job at iteration `resumed` and finishes it; the
 * log it wrote until then must contain `logged`. */
static void finish(struct peer_daemon *dmn, const struct crashed *c, uint32_t resumed,
                   const char *logged)
{
    struct peer client, worker;
    peer_open(&client, peer_connect_tcp(dmn->port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn->sock), MCS_ROLE_WORKER);
    assert_int_equal(peer_job_info(&client, c->id).iteration, resumed);
    char *log = mcs_test_read_file(dmn->err);
    if (!strstr(log, logged))
        fail_msg("the daemon's log lacks \"%s\": %s", logged, log);
    free(log);
    peer_drive(&client, &worker, c->id, 0);
    peer_close(&worker);
    peer_close(&client);
    peer_daemon_stop(dmn);
}

static void test_stale_temporary_removed(void **state)
{
    (void)state;
    struct crashed c;
    run_and_kill("state-tmp", &c);
    const char *const stale[] = {STALE1, STALE2};
    const char *const kept[] = {NOT_OURS1, NOT_OURS2, NOT_OURS3, NOT_OURS4};
    for (size_t i = 0; i < sizeof stale / sizeof stale[0]; i++)
        plant(c.jobdir, stale[i]);
    for (size_t i = 0; i < sizeof kept / sizeof kept[0]; i++)
        plant(c.jobdir, kept[i]);
    struct peer_daemon dmn;
    peer_daemon_start(&dmn, c.dir, daemon_sets);
    for (size_t i = 0; i < sizeof stale / sizeof stale[0]; i++)
        assert_false(present(c.jobdir, stale[i]));
    for (size_t i = 0; i < sizeof kept / sizeof kept[0]; i++)
        assert_true(present(c.jobdir, kept[i]));
    finish(&dmn, &c, JOB_AFTER, STALE2);
}

/* The whole file at path (binary) as a malloc'ed array of *len bytes. */
static uint8_t *read_all(const char *path, size_t *len)
{
    uint8_t *data = (uint8_t *)mcs_test_read_file_len(path, len);
    assert_true(*len > 0);
    return data;
}

/* The newest checkpoint of jobdir (the largest ckpt-N.bin) into path. */
static void newest_checkpoint(const char *jobdir, char *path, size_t size)
{
    DIR *dp = opendir(jobdir);
    assert_non_null(dp);
    char best[NAME_MAX + 1] = "";
    struct dirent *e;
    while ((e = readdir(dp)) != NULL) {
        const size_t len = strlen(e->d_name);
        if (strncmp(e->d_name, "ckpt-", 5) == 0 && len > 4 &&
            strcmp(e->d_name + len - 4, ".bin") == 0 && strcmp(e->d_name, best) > 0)
            snprintf(best, sizeof best, "%s", e->d_name);
    }
    closedir(dp);
    assert_true(best[0] != '\0');
    snprintf(path, size, "%s/%s", jobdir, best);
}

/* A checkpoint whose checksum holds but whose job state is none of enum job_state's: the
 * daemon says so and resumes from the previous checkpoint. The state word follows the job id
 * (u64) and the iteration (u32), little-endian; the checksum is XXH3-64 of all before it. */
static void test_bad_state_refused(void **state)
{
    (void)state;
    struct crashed c;
    run_and_kill("state-bad", &c);
    char path[PATH_BUF + NAME_MAX + 2];
    newest_checkpoint(c.jobdir, path, sizeof path);
    size_t len = 0;
    uint8_t *data = read_all(path, &len);
    uint8_t want[BAD_STATE_AT + sizeof(uint32_t)];
    mcs_store_le64(want, c.id);
    mcs_store_le32(want + sizeof(uint64_t), JOB_AFTER + 1); /* the next iteration */
    mcs_store_le32(want + BAD_STATE_AT, 0);                 /* JOB_RUNNING */
    uint8_t *at = memmem(data, len, want, sizeof want);
    assert_non_null(at);
    assert_null(memmem(at + 1, len - (size_t)(at + 1 - data), want, sizeof want));
    mcs_store_le32(at + BAD_STATE_AT, BAD_STATE);
    mcs_store_le64(data + len - CKPT_HASH_LEN, XXH3_64bits(data, len - CKPT_HASH_LEN));
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(data, 1, len, f), len);
    assert_int_equal(fclose(f), 0);
    free(data);
    struct peer_daemon dmn;
    peer_daemon_start(&dmn, c.dir, daemon_sets);
    finish(&dmn, &c, JOB_AFTER - 1, "job state 77");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_stale_temporary_removed),
        cmocka_unit_test(test_bad_state_refused),
    };
    return mcs_test_run_in_tmpdir("daemon_checkpoint", tests, sizeof tests / sizeof tests[0]);
}
