/*
 * bench_service_overhead: mcstatd's CPU time per iteration of a 1-megapixel adaptive job at
 * 32 spp per iteration, divided by the render CPU time the workers spend on that iteration.
 *
 * An asm+mcl 1024² job (ALGORITHM.md §7.1: 32 spp uniform, then 32 spp per pixel on average
 * per iteration) is driven by one simulated worker that leases every tile of an iteration,
 * renders each lease's exact per-pixel counts with a cheap synthetic sampler, and returns it.
 * The daemon's CPU seconds (user + system, all threads, /proc/PID/stat) are read when an
 * iteration's first leases arrive, after its last TILE_ACK, and when the next iteration's
 * first leases arrive:
 *   ingest  = transfer + validating merge of the iteration's 256 results (loop thread);
 *   barrier = the end of the iteration: finalize, the variance passes, mcs_budget, the
 *             checkpoint, and at 32·2^k mean spp and at the end the mean pass and the EXRs.
 * The worker's idle wall time at the barrier is its last TILE_ACK to its next lease.
 * The render side is mcstat-render on the shipped Cornell box, 1024² × 32 spp and × 1 spp,
 * 2 threads, in the same run: (CPU(32) − CPU(1)) · 32/31 is the CPU of 32 spp per pixel
 * without the scene load and the EXR write both runs share.
 *
 *
 * MODE "both" runs the job twice in one run, synchronous then with lagged budgets (option
 * lagged_budget: iteration k+1 leased at k's last ACK, with the budgets of k−1, while k's end
 * runs); "sync" or "lagged" runs one. PACE_S spreads each iteration's results over that many
 * wall seconds (the worker sleeps between tiles: a farm that renders an iteration in PACE_S
 * without taking the daemon's CPU); the default is the measured render CPU of 32 spp divided by
 * the 2 render threads, 0 sends as fast as it can. Only with a pace can the lagged mode show
 * what it hides: the end of k−1 has the render time of k to finish in. In lagged mode an end
 * overlaps the next iteration's ingest, so the per-window split is only indicative: compare
 * the whole job's daemon CPU and the idle sums.
 *
 * Usage: bench_service_overhead [ITERATIONS [DEVICE [MODE [PACE_S]]]]  (default 4 iterations:
 * stop at 128 spp, so iteration 3 is one without an image; DEVICE is mcstatd's --device,
 * default auto; MODE sync|lagged|both, default sync)
 * Needs MCSTAT_SHARED_DIR (the shared scenes). MCSTAT_BENCH_SET=KEY=VALUE[,KEY=VALUE...] adds
 * daemon settings (e.g. budget_radius=7). The daemon logs at info, and its lines of each
 * finished iteration (the checkpoint's wall and CPU seconds, the process CPU of each step of
 * the end) are printed after the job; with log_level=debug also each checkpoint's prune CPU.
 */
#include <math.h>
#include <sys/resource.h>
#include <time.h>

#include "bench_service.h"

#define SIDE           1024
#define TILE           64
#define TILES          ((SIDE / TILE) * (SIDE / TILE))
#define MEAN_SPP       32 /* per iteration (the adaptive schedule) */
#define ITER_DEFAULT   4
#define ITER_MAX       16
#define RENDER_SPP     "32"
#define RENDER_ONE     "1"
#define RENDER_SPAN    31.0 /* samples per pixel between the two renders */
#define IMAGE_FIRST    32   /* images at 32·2^k mean spp (DESIGN.md, iteration.c) */
#define DONE_WAIT_S    1200.0
#define RENDER_THREADS 2.0 /* mcstat-render --threads 2: the farm the default pace models */
#define NS_PER_S       1e9

#define SETS_MAX   16
#define SETS_BYTES 1024
static const char *sets[SETS_MAX + 1] = {"max_duplicates=0",        "tile_size=64",
                                         "lease_timeout_ms=3600000", "idle_timeout_ms=3600000",
                                         "log_level=info",          NULL};

/* Append $MCSTAT_BENCH_SET's comma-separated KEY=VALUE pairs to sets. */
static void sets_from_env(void)
{
    static char buf[SETS_BYTES];
    const char *env = getenv("MCSTAT_BENCH_SET");
    if (!env || !*env)
        return;
    if (strlen(env) >= sizeof buf)
        svc_die("MCSTAT_BENCH_SET is longer than %d bytes", SETS_BYTES - 1);
    strcpy(buf, env);
    size_t n = 0;
    while (sets[n])
        n++;
    for (char *tok = strtok(buf, ","); tok; tok = strtok(NULL, ",")) {
        if (n >= SETS_MAX)
            svc_die("MCSTAT_BENCH_SET has more than %d settings", SETS_MAX);
        sets[n++] = tok;
    }
    sets[n] = NULL;
}

/* The daemon's log lines of finished iterations (its stderr file). */
static void print_iteration_log(const struct svc_daemon *d)
{
    char line[SVC_PATH];
    FILE *f = fopen(d->err, "r");
    if (!f)
        return;
    while (fgets(line, sizeof line, f))
        if (strstr(line, " done, ") || strstr(line, "budget program") ||
            strstr(line, "lagged snapshot") || strstr(line, " pruned in "))
            printf("  log: %s", line);
    fclose(f);
}

struct iter_fig {
    double cpu_open, cpu_acked; /* daemon CPU s at the first lease and after the last ACK */
    double wall_open, wall_acked;
    double client_s; /* the simulated worker's render + encode wall time */
};

static struct mcs_msg leases[TILES];

/* Sleep until wall time t (mcs_bench_wall_s); no-op when it has passed. */
static void sleep_until(double t)
{
    double left = t - mcs_bench_wall_s();
    if (left <= 0)
        return;
    struct timespec ts = {(time_t)left, (long)((left - floor(left)) * NS_PER_S)};
    nanosleep(&ts, NULL);
}

/* Render, encode and send every lease (tile i not before pace·(i+1)/TILES s after the start),
 * then read every ACK; the render + encode wall s. */
static double run_iteration(struct svc_peer *w, double pace)
{
    double busy = 0, start = mcs_bench_wall_s();
    for (uint32_t i = 0; i < TILES; i++) {
        struct mcs_buf f;
        double b0 = mcs_bench_wall_s();
        svc_tile_encode(&leases[i].u.work_lease, &f, svc_raw_blocks(w));
        busy += mcs_bench_wall_s() - b0;
        sleep_until(start + pace * (i + 1) / TILES);
        svc_tile_address(&f, &leases[i].u.work_lease, ++w->next_id);
        svc_send_all(w->fd, f.data, f.len);
        mcs_buf_fini(&f);
        mcs_msg_free(&leases[i]);
    }
    for (uint32_t i = 0; i < TILES; i++) {
        struct mcs_msg r;
        svc_recv(w, &r, NULL);
        if (r.type != MCS_MSG_TILE_ACK || r.u.tile_ack.outcome != MCS_ACK_MERGED)
            svc_die("tile result: got %s", mcs_wire_type_name(r.type));
    }
    return busy;
}

/* CPU seconds (children's user + system) of one mcstat-render run at spp. */
static double render_cpu_s(const char *scene, const char *spp, const char *out)
{
    char bin[SVC_PATH];
    svc_bin_path("mcstat-render", bin, sizeof bin);
    const char *argv[] = {bin,   scene,       "--spp", spp,  "--res", "1024x1024", "--layout",
                          "mcl", "--threads", "2",     "-o", out,     "--quiet",   NULL};
    pid_t pid = svc_spawn(argv, "/dev/null");
    int st = 0;
    struct rusage ru;
    if (wait4(pid, &st, 0, &ru) != pid || !WIFEXITED(st) || WEXITSTATUS(st) != 0)
        svc_die("mcstat-render %s --spp %s failed (status %d)", scene, spp, st);
    unlink(out);
    return (double)ru.ru_utime.tv_sec + ru.ru_utime.tv_usec / 1e6 + (double)ru.ru_stime.tv_sec +
           ru.ru_stime.tv_usec / 1e6;
}

static bool image_at(uint32_t it, uint32_t iters)
{
    uint32_t spp = it * MEAN_SPP;
    return it == iters ||
           (spp % IMAGE_FIRST == 0 && ((spp / IMAGE_FIRST) & (spp / IMAGE_FIRST - 1)) == 0);
}

static void print_convergence(const struct svc_daemon *d, uint64_t id)
{
    char path[2 * SVC_PATH], line[SVC_PATH];
    snprintf(path, sizeof path, "%s/jobs/%llu/convergence.csv", d->dir, (unsigned long long)id);
    FILE *f = fopen(path, "r");
    if (!f)
        return;
    printf("convergence.csv:\n");
    while (fgets(line, sizeof line, f))
        printf("  %s", line);
    fclose(f);
}

/* One job's figures: per iteration at its first lease and last ACK, and at the job's end. */
struct job_run {
    bool lagged;
    struct iter_fig fig[ITER_MAX + 1];
    double peak_mib;
    uint32_t state, iterations;
};

/* Run the asm+mcl 1024² job for iters iterations (lagged or not) against a fresh daemon. */
static void run_job(struct job_run *r, int iters, const char *device, double pace)
{
    struct svc_daemon d;
    struct svc_peer client, w;
    svc_daemon_start(&d, device, sets);
    svc_open(&client, d.port, MCS_ROLE_CLIENT);
    svc_open(&w, d.port, MCS_ROLE_WORKER);
    uint64_t id =
        svc_submit_lagged(&client, "asm+mcl", SIDE, 0, (uint64_t)MEAN_SPP * iters, r->lagged);
    struct iter_fig *fig = r->fig;
    for (int it = 0; it < iters; it++) {
        svc_lease_all(&w, TILES, leases);
        fig[it].wall_open = mcs_bench_wall_s();
        fig[it].cpu_open = svc_proc_cpu_s(d.pid);
        fig[it].client_s = run_iteration(&w, pace);
        fig[it].wall_acked = mcs_bench_wall_s();
        fig[it].cpu_acked = svc_proc_cpu_s(d.pid);
    }
    struct mcs_msg_job_info info = svc_job_info(&client, id);
    for (double t = 0; info.state != MCS_JOB_DONE && t < DONE_WAIT_S; t += SVC_POLL_US / 1e6) {
        svc_nap();
        info = svc_job_info(&client, id);
    }
    fig[iters].wall_open = mcs_bench_wall_s();
    fig[iters].cpu_open = svc_proc_cpu_s(d.pid);
    r->peak_mib = svc_proc_peak_mib(d.pid);
    r->state = info.state;
    r->iterations = info.iteration;
    print_convergence(&d, id);
    print_iteration_log(&d);
    svc_close(&w);
    svc_close(&client);
    svc_daemon_stop(&d);
}

static void print_run(const struct job_run *r, int iters, const char *device, double render)
{
    const struct iter_fig *fig = r->fig;
    printf("%s: daemon --device %s, job state %u after %u iterations, peak RSS %.0f MiB\n",
           r->lagged ? "lagged" : "synchronous", device, r->state, r->iterations, r->peak_mib);
    printf("iter image  ingest CPU  barrier CPU  total CPU  / render  barrier wall  worker "
           "busy  iter wall\n");
    double idle = 0;
    for (int it = 0; it < iters; it++) {
        double ingest = fig[it].cpu_acked - fig[it].cpu_open;
        double barrier = fig[it + 1].cpu_open - fig[it].cpu_acked;
        double wait = fig[it + 1].wall_open - fig[it].wall_acked;
        idle += it + 1 < iters ? wait : 0; /* the last one waits for the job's end, not a lease */
        printf("%4d %5s %9.2f s %10.2f s %9.2f s %8.1f %% %11.2f s %9.2f s %8.2f s\n", it + 1,
               image_at((uint32_t)it + 1, (uint32_t)iters) ? "yes" : "no", ingest, barrier,
               ingest + barrier, 100.0 * (ingest + barrier) / render, wait, fig[it].client_s,
               fig[it].wall_acked - fig[it].wall_open);
    }
    double cpu = fig[iters].cpu_open - fig[0].cpu_open;
    printf("%s whole job: daemon CPU %.2f s = %.1f %% of %d x %.1f render CPU s; workers idle "
           "at the barriers %.2f s (iterations 1..%d); wall first lease -> done %.2f s\n",
           r->lagged ? "lagged" : "synchronous", cpu, 100.0 * cpu / (iters * render), iters, render,
           idle, iters - 1, fig[iters].wall_open - fig[0].wall_open);
}

int main(int argc, char **argv)
{
    int iters;
    if (!mcs_bench_runs(argc, argv, ITER_DEFAULT, ITER_MAX, &iters))
        return 2;
    const char *device = argc > 2 ? argv[2] : "auto";
    const char *mode = argc > 3 ? argv[3] : "sync";
    if (strcmp(mode, "sync") != 0 && strcmp(mode, "lagged") != 0 && strcmp(mode, "both") != 0)
        svc_die("MODE '%s' is none of sync, lagged, both", mode);
    sets_from_env();
    const char *shared = getenv("MCSTAT_SHARED_DIR");
    if (!shared)
        svc_die("set MCSTAT_SHARED_DIR to the shared directory (scenes/cornell-box)");
    char scene[SVC_PATH], out[SVC_PATH];
    snprintf(scene, sizeof scene, "%s/scenes/cornell-box/scene.pbrt", shared);
    snprintf(out, sizeof out, "/tmp/bench_service_overhead.%d.exr", (int)getpid());

    double c32 = render_cpu_s(scene, RENDER_SPP, out), c1 = render_cpu_s(scene, RENDER_ONE, out);
    double render = (c32 - c1) * MEAN_SPP / RENDER_SPAN;
    double pace = argc > 4 ? atof(argv[4]) : render / RENDER_THREADS;
    if (!isfinite(pace) || pace < 0)
        svc_die("PACE_S '%s' is not a wall time in seconds", argv[4]);
    printf("mcstat-render cornell-box 1024²: %.1f CPU s at 32 spp, %.1f at 1 spp -> %.1f CPU s "
           "per 32 spp per pixel; simulated worker paced to %.1f s per iteration\n",
           c32, c1, render, pace);
    static struct job_run runs[2];
    int nruns = 0;
    if (strcmp(mode, "lagged") != 0)
        runs[nruns++].lagged = false;
    if (strcmp(mode, "sync") != 0)
        runs[nruns++].lagged = true;
    for (int k = 0; k < nruns; k++)
        run_job(&runs[k], iters, device, pace);
    for (int k = 0; k < nruns; k++)
        print_run(&runs[k], iters, device, render);
    return 0;
}
