/*
 * bench_service_ingest: mcstatd's tile ingest over TCP loopback (receive + checksum + decode +
 * validating merge on the loop thread), against a raw TCP loopback stream of the same bytes
 * in the same run, and the same decode (+ validate, + validating merge) in-process on one
 * thread, which splits the loop's CPU between the three.
 *
 * A 1024² mcl job with a fixed 4 spp per iteration and max_duplicates=0. One worker
 * connection per iteration leases all 256 tiles of 64² first (WORK_REQUEST want=64, a PING
 * marks the end of each batch), so no lease round trip falls in the measured window; then
 *   raw:    the iteration's encoded TILE_RESULT frames go to a thread that recv()s and
 *           discards them (64 KiB reads), until it has every byte;
 *   daemon: the same frames (re-addressed to their leases: ids and checksum patched) go to
 *           mcstatd, timed from the first send to the last TILE_ACK (every one MERGED).
 * Frames are rendered and encoded once, in the first (unmeasured) iteration. The daemon's CPU
 * seconds over the window come from /proc (its whole process; the loop does the ingest).
 * "Statistics payload" = the raw accumulators the frames carry: per pixel a 4-byte count and
 * 8 bytes per plane (404 B/px for mcl), before the wire codec compresses them.
 *
 * Four daemon configurations, each a daemon of its own with its own job, in one run: zstd
 * blocks or raw blocks (compress_local=1: WELCOME offers MCS_CAP_ZSTD and the frames are
 * shuffle+zstd; 0: it does not and the frames carry raw blocks, as mcstat-worker sends them),
 * times decode on the loop thread or on the thread pool (decode_on_pool). The raw loopback
 * figure is measured beside each iteration, with that configuration's frames.
 *
 * Usage: bench_service_ingest [RUNS [CONFIG]]   (measured iterations per configuration, default
 *        5; CONFIG 1-4 runs only that row of the table below, e.g. under perf)
 */
#include <pthread.h>

#include "bench_service.h"

#define SIDE         1024
#define TILE         64
#define TILES        ((SIDE / TILE) * (SIDE / TILE))
#define SPP          4 /* per iteration and pixel: M2..M4 are nonzero, mantissas noisy */
#define RUNS_DEFAULT 5
#define RUNS_MAX     50
#define WANT         MCS_PROTO_MAX_WANT
#define SINK_CHUNK   65536
#define SINK_DONE    'k'

#define SETS_FIXED 4 /* the --set pairs every configuration shares */

struct config {
    const char *name;
    const char *compress, *pool; /* --set pairs */
};

static const struct config configs[] = {
    {"zstd blocks, decode on the loop", "compress_local=1", "decode_on_pool=0"},
    {"raw blocks, decode on the loop", "compress_local=0", "decode_on_pool=0"},
    {"zstd blocks, decode on the pool", "compress_local=1", "decode_on_pool=1"},
    {"raw blocks, decode on the pool", "compress_local=0", "decode_on_pool=1"},
};
#define NCONFIGS (sizeof configs / sizeof configs[0])

/* Medians of one configuration, for the summary table. */
struct figures {
    double wall, cpu, raw, ratio, wire_ratio, inproc_merge, inproc_validate, inproc_decode;
};

struct tiles {
    struct mcs_buf frame[TILES];
    size_t raw[TILES];
    struct mcs_msg lease[TILES]; /* this iteration's, in the order granted */
    uint32_t nleases;
};

static uint32_t tile_index(const struct mcs_msg_work_lease *l)
{
    return l->tile.y / TILE * (SIDE / TILE) + l->tile.x / TILE;
}

/* Lease every tile of the next iteration (waiting through the barrier). */
static void lease_all(struct svc_peer *w, struct tiles *t)
{
    svc_lease_all(w, TILES, t->lease);
    t->nleases = TILES;
}

static void free_leases(struct tiles *t)
{
    for (uint32_t i = 0; i < t->nleases; i++)
        mcs_msg_free(&t->lease[i]);
}

/* ---- raw TCP sink ---------------------------------------------------------------------- */

struct sink {
    int listen_fd, port;
    size_t expect;
};

static void *sink_main(void *arg)
{
    struct sink *s = arg;
    int fd = accept(s->listen_fd, NULL, NULL);
    static uint8_t buf[SINK_CHUNK];
    size_t got = 0;
    while (fd >= 0 && got < s->expect) {
        ssize_t k = recv(fd, buf, sizeof buf, 0);
        if (k <= 0)
            break;
        got += (size_t)k;
    }
    char done = SINK_DONE;
    if (fd >= 0 && send(fd, &done, 1, MSG_NOSIGNAL) != 1)
        got = 0;
    if (fd >= 0)
        close(fd);
    return NULL;
}

static int sink_listen(void)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd < 0 || bind(fd, (struct sockaddr *)&a, sizeof a) != 0 || listen(fd, 1) != 0 ||
        getsockname(fd, (struct sockaddr *)&a, &len) != 0)
        svc_die("cannot listen for the raw stream");
    return fd;
}

/* Seconds to stream every frame of t to a discarding reader over loopback TCP. */
static double raw_stream_s(const struct tiles *t, size_t wire)
{
    struct sink s = {.listen_fd = sink_listen(), .expect = wire};
    struct sockaddr_in a;
    socklen_t len = sizeof a;
    getsockname(s.listen_fd, (struct sockaddr *)&a, &len);
    pthread_t th;
    pthread_create(&th, NULL, sink_main, &s);
    int fd = svc_connect_tcp(ntohs(a.sin_port));
    double t0 = mcs_bench_wall_s();
    for (uint32_t i = 0; i < t->nleases; i++) {
        const struct mcs_buf *f = &t->frame[tile_index(&t->lease[i].u.work_lease)];
        svc_send_all(fd, f->data, f->len);
    }
    char done = 0;
    if (recv(fd, &done, 1, 0) != 1 || done != SINK_DONE)
        svc_die("raw stream incomplete");
    double dt = mcs_bench_wall_s() - t0;
    pthread_join(th, NULL);
    close(fd);
    close(s.listen_fd);
    return dt;
}

/* ---- daemon ingest --------------------------------------------------------------------- */

/* Send every leased tile's frame, then read every ACK; wall seconds. */
static double daemon_ingest_s(struct svc_peer *w, struct tiles *t)
{
    double t0 = mcs_bench_wall_s();
    for (uint32_t i = 0; i < t->nleases; i++) {
        const struct mcs_msg_work_lease *l = &t->lease[i].u.work_lease;
        struct mcs_buf *f = &t->frame[tile_index(l)];
        svc_tile_address(f, l, ++w->next_id);
        svc_send_all(w->fd, f->data, f->len);
    }
    for (uint32_t i = 0; i < t->nleases; i++) {
        struct mcs_msg r;
        svc_recv(w, &r, NULL);
        if (r.type != MCS_MSG_TILE_ACK || r.u.tile_ack.outcome != MCS_ACK_MERGED)
            svc_die("tile result: got %s (outcome %d)", mcs_wire_type_name(r.type),
                    r.type == MCS_MSG_TILE_ACK ? r.u.tile_ack.outcome : -1);
    }
    return mcs_bench_wall_s() - t0;
}

/* Render and encode every tile once, from the first iteration's leases. */
static void encode_tiles(struct tiles *t, size_t *raw, size_t *wire, bool raw_blocks)
{
    *raw = *wire = 0;
    for (uint32_t i = 0; i < t->nleases; i++) {
        const struct mcs_msg_work_lease *l = &t->lease[i].u.work_lease;
        uint32_t k = tile_index(l);
        t->raw[k] = svc_tile_encode(l, &t->frame[k], raw_blocks);
        *raw += t->raw[k];
        *wire += t->frame[k].len;
        if (i == 0) {
            svc_tile_address(&t->frame[k], l, 1);
            svc_tile_check(&t->frame[k], l);
        }
    }
}

/* ---- in-process decode + validating merge ---------------------------------------------- */

/* How far the in-process figure goes after the scan and decode. */
enum inproc_step { STEP_DECODE, STEP_VALIDATE, STEP_MERGE };

/* Thread CPU seconds to scan and decode (with the daemon's reused buffers) every frame, then
 * mcs_stats_validate it against the lease's counts (STEP_VALIDATE) or merge_checked it into
 * acc (STEP_MERGE). */
static double inprocess_s(const struct tiles *t, struct mcs_wire_pool *pool, struct mcs_stats *acc,
                          const uint32_t *want, enum inproc_step step)
{
    char err[MCS_ERR_LEN];
    double t0 = mcs_bench_cpu_s();
    for (uint32_t k = 0; k < TILES; k++) {
        const struct mcs_buf *f = &t->frame[k];
        struct mcs_proto_header h;
        struct mcs_msg m;
        size_t flen;
        if (mcs_wire_frame_scan(f->data, f->len, MCS_PROTO_MAX_PAYLOAD, &h, &flen, err) != MCS_OK ||
            mcs_wire_decode_pooled(h.type, f->data + MCS_PROTO_HEADER_SIZE, h.payload_len, &m,
                                   pool, err) != MCS_OK)
            svc_die("in-process decode: %s", err);
        const struct mcs_msg_tile_result *r = &m.u.tile_result;
        if (step == STEP_VALIDATE && mcs_stats_validate(&r->stats, want, err) != MCS_OK)
            svc_die("in-process validate: %s", err);
        if (step == STEP_MERGE &&
            mcs_stats_merge_checked(acc, r->tile.x, r->tile.y, &r->stats, want, err) != MCS_OK)
            svc_die("in-process merge: %s", err);
        mcs_msg_recycle(&m, pool);
    }
    return mcs_bench_cpu_s() - t0;
}

static double median_of(const char *what, double bytes, double *s, int n)
{
    double rate[RUNS_MAX];
    for (int i = 0; i < n; i++)
        rate[i] = bytes / s[i] / SVC_GB;
    struct mcs_bench_summary m = mcs_bench_summarise(rate, n);
    printf("  %-48s %6.3f GB/s (%.3f–%.3f)\n", what, m.median, m.min, m.max);
    return m.median;
}

/* In-process scan + decode (+ merge) of t's frames; medians into f. */
static void inprocess_figures(const struct tiles *t, const struct mcs_layout *layout, size_t raw,
                              int runs, struct figures *f)
{
    struct mcs_stats acc;
    uint32_t want[TILE * TILE];
    double s_cpu[RUNS_MAX];
    for (size_t i = 0; i < TILE * TILE; i++)
        want[i] = SPP;
    if (mcs_stats_init(&acc, layout, SIDE, SIDE) != MCS_OK)
        svc_die("out of memory");
    struct mcs_wire_pool pool = {0};
    for (int i = 0; i < runs; i++)
        s_cpu[i] = inprocess_s(t, &pool, &acc, want, STEP_MERGE);
    f->inproc_merge = median_of("in-process scan+decode+merge, per thread CPU s", raw, s_cpu, runs);
    for (int i = 0; i < runs; i++)
        s_cpu[i] = inprocess_s(t, &pool, NULL, want, STEP_VALIDATE);
    f->inproc_validate =
        median_of("in-process scan+decode+validate, per thread CPU s", raw, s_cpu, runs);
    for (int i = 0; i < runs; i++)
        s_cpu[i] = inprocess_s(t, &pool, NULL, want, STEP_DECODE);
    f->inproc_decode = median_of("in-process scan+decode only, per thread CPU s", raw, s_cpu, runs);
    mcs_wire_pool_fini(&pool);
    mcs_stats_fini(&acc);
}

static void run_config(const struct config *cf, int runs, struct figures *f)
{
    static struct tiles t;
    const char *sets[] = {"max_duplicates=0", "tile_size=64", "lease_timeout_ms=3600000",
                          "idle_timeout_ms=3600000", cf->compress, cf->pool, NULL};
    _Static_assert(sizeof sets / sizeof sets[0] == SETS_FIXED + 3, "sets");
    struct svc_daemon d;
    struct svc_peer client, w;
    svc_daemon_start(&d, "cpu", sets);
    svc_open(&client, d.port, MCS_ROLE_CLIENT);
    svc_open(&w, d.port, MCS_ROLE_WORKER);
    uint64_t id = svc_submit(&client, "mcl", SIDE, SPP, (uint64_t)SPP * (runs + 2));
    size_t raw = 0, wire = 0;
    struct mcs_layout layout;
    double s_daemon[RUNS_MAX], s_raw[RUNS_MAX], s_cpu[RUNS_MAX], ratio[RUNS_MAX];
    double raw_cpu[RUNS_MAX], send_cpu[RUNS_MAX]; /* this process: sender (+ sink thread) */
    printf("%s (%s, %s):\n", cf->name, cf->compress, cf->pool);
    for (int it = 0; it <= runs; it++) {
        lease_all(&w, &t);
        if (it == 0) {
            encode_tiles(&t, &raw, &wire, svc_raw_blocks(&w));
            layout = t.lease[0].u.work_lease.layout;
            daemon_ingest_s(&w, &t); /* warm-up iteration: fills the daemon's buffers */
        } else {
            double b0 = svc_proc_cpu_s(getpid());
            s_raw[it - 1] = raw_stream_s(&t, wire);
            double b1 = svc_proc_cpu_s(getpid()), c0 = svc_proc_cpu_s(d.pid);
            s_daemon[it - 1] = daemon_ingest_s(&w, &t);
            s_cpu[it - 1] = svc_proc_cpu_s(d.pid) - c0;
            send_cpu[it - 1] = svc_proc_cpu_s(getpid()) - b1;
            raw_cpu[it - 1] = b1 - b0;
            ratio[it - 1] = s_raw[it - 1] / s_daemon[it - 1];
            printf("  iteration %d: daemon %.3f s wall, %.2f s CPU (sender %.2f); raw stream %.3f s"
                   " wall, %.2f s CPU (both ends); ratio %.2f\n",
                   it + 1, s_daemon[it - 1], s_cpu[it - 1], send_cpu[it - 1], s_raw[it - 1],
                   raw_cpu[it - 1], ratio[it - 1]);
        }
        free_leases(&t);
    }
    struct mcs_msg_job_info info = svc_job_info(&client, id);
    while (info.iteration < (uint32_t)runs + 1) { /* the last end of iteration is still running */
        svc_nap();
        info = svc_job_info(&client, id);
    }
    printf("  job: %u iterations merged, mean spp %.1f (expected %d)\n", info.iteration,
           info.mean_spp, SPP * (runs + 1));
    printf("  per iteration: %d tiles of %d², statistics %.1f MB, on the wire %.1f MB (%.2fx)\n",
           TILES, TILE, raw / 1e6, wire / 1e6, (double)raw / wire);
    f->wire_ratio = (double)raw / wire;
    f->wall = median_of("daemon ingest, statistics per wall s", raw, s_daemon, runs);
    f->cpu = median_of("daemon ingest, statistics per daemon CPU s", raw, s_cpu, runs);
    median_of("daemon ingest, wire bytes per wall s", wire, s_daemon, runs);
    f->raw = median_of("raw TCP loopback, wire bytes per wall s", wire, s_raw, runs);
    const struct mcs_bench_summary sc = mcs_bench_summarise(send_cpu, runs),
                                   rc = mcs_bench_summarise(raw_cpu, runs);
    printf("  %-48s %6.2f s (%.2f–%.2f)\n", "sender CPU over the daemon window", sc.median, sc.min,
           sc.max);
    printf("  %-48s %6.2f s (%.2f–%.2f)\n", "raw stream CPU, sender + sink", rc.median, rc.min,
           rc.max);
    struct mcs_bench_summary rs = mcs_bench_summarise(ratio, runs);
    f->ratio = rs.median;
    printf("  %-48s %6.2f (%.2f–%.2f)\n", "daemon / raw (same iteration)", rs.median, rs.min,
           rs.max);
    svc_close(&w);
    svc_close(&client);
    svc_daemon_stop(&d);
    inprocess_figures(&t, &layout, raw, runs, f);
    for (uint32_t k = 0; k < TILES; k++)
        mcs_buf_fini(&t.frame[k]);
}

int main(int argc, char **argv)
{
    int runs;
    if (!mcs_bench_runs(argc, argv, RUNS_DEFAULT, RUNS_MAX, &runs))
        return 2;
    size_t only = argc > 2 ? strtoul(argv[2], NULL, 10) : 0;
    if (only > NCONFIGS) {
        fprintf(stderr, "bench_service_ingest: CONFIG is 1..%zu\n", NCONFIGS);
        return 2;
    }
    struct figures f[NCONFIGS];
    for (size_t i = 0; i < NCONFIGS; i++)
        if (!only || only == i + 1)
            run_config(&configs[i], runs, &f[i]);
        else
            memset(&f[i], 0, sizeof f[i]);
    printf("\nsummary (medians; GB/s of statistics unless said):\n");
    printf("%-34s %8s %8s %10s %7s %6s %9s %9s %9s\n", "configuration", "wall", "CPU",
           "raw wire", "ratio", "stat/wire", "inproc+m", "inproc+v", "inproc");
    for (size_t i = 0; i < NCONFIGS; i++)
        if (!only || only == i + 1)
            printf("%-34s %8.3f %8.3f %10.3f %7.2f %6.2f %9.3f %9.3f %9.3f\n", configs[i].name,
                   f[i].wall, f[i].cpu, f[i].raw, f[i].ratio, f[i].wire_ratio, f[i].inproc_merge,
                   f[i].inproc_validate, f[i].inproc_decode);
    return 0;
}
