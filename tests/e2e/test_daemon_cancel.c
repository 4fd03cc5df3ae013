/*
 * test_daemon_cancel: JOB_CANCEL of a running job, synchronous and lagged, through mcstatd
 * and a synthetic worker. The job answers CANCELLED, leases nothing more, and the daemon gives
 * back the memory its ends kept (the finalized frame, reused from end to end, and in lagged
 * mode the snapshot of the accumulators) instead of holding it until it exits: its resident
 * set falls by at least most of the frame's float32 size. The buffers are single allocations far
 * above glibc's mmap threshold, held fixed for the daemon, so freeing them unmaps their pages
 * at once. A synchronous job
 * between iterations has no end running, so the cancel itself must free them; a lagged job's
 * end may still be on the pool, and then frees them when it returns.
 */
#include <stdio.h>
#include <stdlib.h>

#include "mcs_layout.h"
#include "mcs_variant.h"
#include "test_daemon_peer.h"

#define SIDE           128     /* 4 tiles of 64: a frame of about 3.2 MB in float32 */
#define STOP_SPP       1000000 /* never reached: the job is cancelled first */
#define ENDS_BEFORE    2       /* iterations whose ends ran (frame and snapshot allocated) */
#define FRAME_SHARE    0.8     /* of the float32 frame: room for the allocator's own pages */
#define RSS_TIMEOUT_S  20.0    /* a lagged end still on the pool frees them when it returns */
#define LINE_BYTES     256
#define MMAP_THRESHOLD "131072" /* glibc's default, fixed (M_MMAP_THRESHOLD) */
#define KIB            1024.0

static const char *const sets[] = {"tile_size=64", NULL};

/* Resident set of process pid in bytes, from /proc/PID/status (VmRSS). */
static double rss_bytes(pid_t pid)
{
    char path[LINE_BYTES], line[LINE_BYTES];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    double kib = -1;
    while (fgets(line, sizeof line, f))
        if (sscanf(line, "VmRSS: %lf kB", &kib) == 1)
            break;
    fclose(f);
    assert_true(kib >= 0);
    return kib * KIB;
}

/* The float32 bytes of the job's frame: what the drop must exceed. */
static double frame_bytes(void)
{
    struct mcs_layout l;
    enum mcs_variant v;
    assert_true(mcs_variant_parse("asm+mcl", &v));
    assert_int_equal(mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &l), MCS_OK);
    return (double)mcs_layout_bytes_f32(&l) * SIDE * SIDE;
}

static uint64_t submit(struct peer *client, bool lagged)
{
    static struct mcs_msg m; /* too large for a small stack frame */
    peer_submit_msg(&m, "asm+mcl", SIDE, STOP_SPP);
    if (lagged) {
        struct mcs_msg_option *o = &m.u.job_submit.options[m.u.job_submit.noptions++];
        snprintf(o->key, sizeof o->key, "lagged_budget");
        o->type = MCS_OPT_BOOL;
        o->b = true;
    }
    return peer_submit_send(client, &m);
}

static void cancel_frees_end_buffers(bool lagged)
{
    struct peer_daemon dmn;
    /* glibc raises its mmap threshold to the size of each mmapped chunk it frees, so the next
     * frame-sized buffers would come from a heap that is not given back: a fixed threshold
     * keeps every large buffer mmapped and unmapped when freed. ASan's quarantine would keep
     * the freed pages resident as well. */
    assert_int_equal(setenv("MALLOC_MMAP_THRESHOLD_", MMAP_THRESHOLD, 1), 0);
    peer_asan_option("quarantine_size_mb=0");
    peer_daemon_start(&dmn, mcs_test_tmp_path(lagged ? "lagged" : "sync"), sets);
    struct peer client, w;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&w, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    const uint64_t id = submit(&client, lagged);
    peer_drive(&client, &w, id, ENDS_BEFORE + 1);
    const double before = rss_bytes(dmn.pid), want = FRAME_SHARE * frame_bytes();

    assert_int_equal(peer_job_request(&client, MCS_MSG_JOB_CANCEL, id).state, MCS_JOB_CANCELLED);
    assert_int_equal(peer_job_info(&client, id).state, MCS_JOB_CANCELLED);
    assert_false(peer_work_once(&w)); /* no lease of a cancelled job */
    double after = rss_bytes(dmn.pid);
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; before - after < want && t < RSS_TIMEOUT_S; t += PEER_POLL_US / 1e6) {
        nanosleep(&nap, NULL);
        after = rss_bytes(dmn.pid);
    }
    printf("  %s: resident %.1f MB before the cancel, %.1f MB after (%.1f MB needed)\n",
           lagged ? "lagged" : "synchronous", before / (KIB * KIB), after / (KIB * KIB),
           want / (KIB * KIB));
    if (before - after < want)
        fail_msg("the cancel gave back %.1f MB, less than %.1f MB", (before - after) / (KIB * KIB),
                 want / (KIB * KIB));
    peer_health_ok(&client); /* the daemon still serves */
    peer_close(&w);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

static void test_cancel_synchronous(void **state)
{
    (void)state;
    cancel_frees_end_buffers(false);
}

static void test_cancel_lagged(void **state)
{
    (void)state;
    cancel_frees_end_buffers(true);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cancel_synchronous),
        cmocka_unit_test(test_cancel_lagged),
    };
    return mcs_test_run_in_tmpdir("daemon_cancel", tests, sizeof tests / sizeof tests[0]);
}
