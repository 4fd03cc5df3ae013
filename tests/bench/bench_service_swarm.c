/*
 * bench_service_swarm: 64 simulated workers against one mcstatd for a set time.
 *
 * Jobs of 512² mcl (64 tiles of 64², a fixed 16 spp per iteration, stop at 64 spp: four
 * iterations, images and so denoises at 32 and 64 spp) are submitted one after another while
 * the time lasts; the last one is then finished. Each worker thread has its own TCP
 * connection and loops WORK_REQUEST(want 1) → pre-rendered TILE_RESULT (encoded once per tile,
 * re-addressed to the lease) → TILE_ACK, sleeping 20 ms on WORK_NONE. With 64 workers and 64
 * tiles the queue runs dry at once, so the daemon hands out duplicates of outstanding leases
 * (max_duplicates=1, the default): the first result wins, the other is acked DUPLICATE.
 * A monitor thread sends HEALTH every 50 ms and records its round trip, split by whether an
 * end of iteration was running (the reply's iterations_running).
 * Checked at the end: every finished job has exactly 64 mean spp; the daemon's
 * results_accepted equals the MERGED acks the workers saw and jobs × 4 iterations × 64 tiles
 * (no tile lost or merged twice); duplicate_results equals the DUPLICATE acks.
 * Reported: daemon peak RSS, lease latency (request → WORK_LEASE) p50/p99, HEALTH p50/p99.
 *
 * Usage: bench_service_swarm [SECONDS [DEVICE [KEY=VALUE]]]  (default 60 s, DEVICE default
 *        auto; KEY=VALUE: one more daemon setting, e.g. decode_on_pool=0)
 */
#include <pthread.h>
#include <stdatomic.h>

#include "bench_service.h"

#define SIDE          512
#define TILE          64
#define TILES         ((SIDE / TILE) * (SIDE / TILE))
#define SPP_ITER      16
#define STOP_SPP      64
#define ITERS_PER_JOB (STOP_SPP / SPP_ITER)
#define WORKERS       64
#define SECONDS_DEF   60
#define SECONDS_MAX   3600
#define LAT_CAP       (1u << 16) /* latencies kept per worker and kind */
#define HEALTH_US     50000
#define JOBS_MAX      1024
#define FINISH_WAIT_S 600.0
#define P50           0.50
#define P99           0.99

#define SET_EXTRA 4 /* index of the optional setting from the command line */
static const char *sets[] = {"tile_size=64", "lease_timeout_ms=60000", "idle_timeout_ms=600000",
                             "max_connections=1024", NULL, NULL};

struct cache {
    pthread_mutex_t lock;
    struct mcs_buf frame[TILES];
    bool built[TILES];
};

struct worker {
    pthread_t th;
    int port;
    struct cache *cache;
    atomic_bool *stop;
    double *lat;
    uint32_t nlat;
    uint64_t merged, duplicate, stale, none;
};

static uint32_t tile_index(const struct mcs_msg_work_lease *l)
{
    return l->tile.y / TILE * (SIDE / TILE) + l->tile.x / TILE;
}

/* This tile's frame, copied into mine (built once, under the lock). */
static void frame_of(struct cache *c, const struct mcs_msg_work_lease *l, struct mcs_buf *mine,
                     bool raw_blocks)
{
    uint32_t k = tile_index(l);
    pthread_mutex_lock(&c->lock);
    if (!c->built[k]) {
        svc_tile_encode(l, &c->frame[k], raw_blocks);
        c->built[k] = true;
    }
    mine->len = 0;
    if (mcs_buf_append(mine, c->frame[k].data, c->frame[k].len) != MCS_OK)
        svc_die("out of memory");
    pthread_mutex_unlock(&c->lock);
}

static void *worker_main(void *arg)
{
    struct worker *wk = arg;
    struct svc_peer p;
    struct mcs_buf mine;
    mcs_buf_init(&mine, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    svc_open(&p, wk->port, MCS_ROLE_WORKER);
    while (!atomic_load(wk->stop)) {
        struct mcs_msg l, r;
        double t0 = mcs_bench_wall_s();
        if (!svc_lease_batch(&p, 1, &l)) {
            wk->none++;
            svc_nap();
            continue;
        }
        if (wk->nlat < LAT_CAP)
            wk->lat[wk->nlat++] = mcs_bench_wall_s() - t0;
        frame_of(wk->cache, &l.u.work_lease, &mine, svc_raw_blocks(&p));
        svc_tile_address(&mine, &l.u.work_lease, ++p.next_id);
        svc_send_all(p.fd, mine.data, mine.len);
        svc_recv(&p, &r, NULL);
        if (r.type != MCS_MSG_TILE_ACK)
            svc_die("tile result: got %s", mcs_wire_type_name(r.type));
        wk->merged += r.u.tile_ack.outcome == MCS_ACK_MERGED;
        wk->duplicate += r.u.tile_ack.outcome == MCS_ACK_DUPLICATE;
        wk->stale += r.u.tile_ack.outcome == MCS_ACK_STALE;
        mcs_msg_free(&l);
    }
    svc_close(&p);
    mcs_buf_fini(&mine);
    return NULL;
}

struct monitor {
    pthread_t th;
    int port;
    atomic_bool *stop;
    double lat[2][LAT_CAP]; /* [0] idle, [1] an end of iteration running */
    uint32_t n[2];
};

static void *monitor_main(void *arg)
{
    struct monitor *m = arg;
    struct svc_peer p;
    svc_open(&p, m->port, MCS_ROLE_CLIENT);
    struct timespec nap = {0, HEALTH_US * 1000L};
    while (!atomic_load(m->stop)) {
        double t0 = mcs_bench_wall_s();
        char *text = svc_json(&p, false);
        double dt = mcs_bench_wall_s() - t0;
        int busy = svc_json_int(text, "iterations_running") > 0;
        if (m->n[busy] < LAT_CAP)
            m->lat[busy][m->n[busy]++] = dt;
        free(text);
        nanosleep(&nap, NULL);
    }
    svc_close(&p);
    return NULL;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void print_pct(const char *what, double *v, size_t n)
{
    if (!n) {
        printf("%-40s no samples\n", what);
        return;
    }
    qsort(v, n, sizeof *v, cmp_double);
    printf("%-40s p50 %.2f ms, p99 %.2f ms, max %.2f ms (%zu samples)\n", what,
           SVC_MS_PER_S * v[(size_t)(P50 * (n - 1))], SVC_MS_PER_S * v[(size_t)(P99 * (n - 1))],
           SVC_MS_PER_S * v[n - 1], n);
}

/* Wait for job id to end; its mean spp, which must be STOP_SPP exactly. */
static void finish_job(struct svc_peer *client, uint64_t id)
{
    struct mcs_msg_job_info info = svc_job_info(client, id);
    for (double t = 0; info.state == MCS_JOB_RUNNING && t < FINISH_WAIT_S; t += SVC_POLL_US / 1e6) {
        svc_nap();
        info = svc_job_info(client, id);
    }
    if (info.state != MCS_JOB_DONE || info.mean_spp != STOP_SPP || info.iteration != ITERS_PER_JOB)
        svc_die("job %llu: state %u, %u iterations, mean spp %.6f (expected done, %d, %d)",
                (unsigned long long)id, info.state, info.iteration, info.mean_spp, ITERS_PER_JOB,
                STOP_SPP);
}

int main(int argc, char **argv)
{
    int seconds;
    if (!mcs_bench_runs(argc, argv, SECONDS_DEF, SECONDS_MAX, &seconds))
        return 2;
    const char *device = argc > 2 ? argv[2] : "auto";
    sets[SET_EXTRA] = argc > 3 ? argv[3] : NULL;
    struct svc_daemon d;
    struct svc_peer client;
    svc_daemon_start(&d, device, sets);
    svc_open(&client, d.port, MCS_ROLE_CLIENT);
    static struct cache cache;
    static struct worker wk[WORKERS];
    static struct monitor mon;
    atomic_bool stop = false, stop_mon = false;
    pthread_mutex_init(&cache.lock, NULL);
    for (int i = 0; i < TILES; i++)
        mcs_buf_init(&cache.frame[i], MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    uint64_t id = svc_submit(&client, "mcl", SIDE, SPP_ITER, STOP_SPP);
    for (int i = 0; i < WORKERS; i++) {
        wk[i] = (struct worker){.port = d.port, .cache = &cache, .stop = &stop};
        wk[i].lat = malloc(LAT_CAP * sizeof *wk[i].lat);
        if (!wk[i].lat)
            svc_die("out of memory");
        pthread_create(&wk[i].th, NULL, worker_main, &wk[i]);
    }
    mon = (struct monitor){.port = d.port, .stop = &stop_mon};
    pthread_create(&mon.th, NULL, monitor_main, &mon);
    double t_end = mcs_bench_wall_s() + seconds;
    uint32_t jobs = 0;
    for (;;) {
        finish_job(&client, id);
        jobs++;
        if (mcs_bench_wall_s() >= t_end || jobs >= JOBS_MAX)
            break;
        id = svc_submit(&client, "mcl", SIDE, SPP_ITER, STOP_SPP);
    }
    atomic_store(&stop, true);
    for (int i = 0; i < WORKERS; i++)
        pthread_join(wk[i].th, NULL);
    atomic_store(&stop_mon, true);
    pthread_join(mon.th, NULL);

    char *status = svc_json(&client, true);
    uint64_t merged = 0, dup = 0, stale = 0, none = 0;
    size_t nlat = 0;
    static double lat[WORKERS * (size_t)LAT_CAP];
    for (int i = 0; i < WORKERS; i++) {
        merged += wk[i].merged;
        dup += wk[i].duplicate;
        stale += wk[i].stale;
        none += wk[i].none;
        for (uint32_t k = 0; k < wk[i].nlat && nlat < sizeof lat / sizeof lat[0]; k++)
            lat[nlat++] = wk[i].lat[k];
        free(wk[i].lat);
    }
    long long accepted = svc_json_int(status, "results_accepted");
    long long dup_daemon = svc_json_int(status, "duplicate_results");
    long long expected = (long long)jobs * ITERS_PER_JOB * TILES;
    printf("%d s, %d workers, daemon --device %s: %u jobs of %d² mcl finished, each at exactly "
           "%d mean spp\n",
           seconds, WORKERS, device, jobs, SIDE, STOP_SPP);
    printf("tiles merged: daemon %lld, workers' MERGED acks %llu, expected %lld -> %s\n", accepted,
           (unsigned long long)merged, expected,
           accepted == expected && (long long)merged == expected ? "none lost or duplicated"
                                                                 : "MISMATCH");
    printf("duplicates dropped: daemon %lld, workers' DUPLICATE acks %llu; STALE acks %llu; "
           "WORK_NONE replies %llu; leases_duplicated %lld\n",
           dup_daemon, (unsigned long long)dup, (unsigned long long)stale, (unsigned long long)none,
           svc_json_int(status, "leases_duplicated"));
    printf("daemon peak RSS %.0f MiB\n", svc_proc_peak_mib(d.pid));
    print_pct("lease latency (WORK_REQUEST -> LEASE)", lat, nlat);
    print_pct("HEALTH, no end of iteration running", mon.lat[0], mon.n[0]);
    print_pct("HEALTH, an end of iteration running", mon.lat[1], mon.n[1]);
    free(status);
    svc_close(&client);
    svc_daemon_stop(&d);
    for (int i = 0; i < TILES; i++)
        mcs_buf_fini(&cache.frame[i]);
    bool ok = accepted == expected && (long long)merged == expected && dup_daemon == (long long)dup;
    return ok ? 0 : 1;
}
