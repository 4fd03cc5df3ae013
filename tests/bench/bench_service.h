/*
 * bench_service: what the mcstatd benchmarks (bench_service_*.c) share — an MCSP peer without
 * cmocka (errors end the benchmark with a message), mcstatd started beside the benchmark's own
 * binary on 127.0.0.1 port 0 and a Unix socket, /proc figures of a process (CPU seconds, peak
 * RSS), and pre-rendered tile results that are encoded once and then re-addressed to each
 * lease by patching their ids and checksum.
 *
 * Header-only (static inline): every bench_*.c is its own executable (tests/bench/CMakeLists.txt).
 * A benchmark is not a test: a failure prints "bench_service: what" and exits 1.
 */
#ifndef BENCH_SERVICE_H
#define BENCH_SERVICE_H

#include <arpa/inet.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "mcs_bench.h"
#include "mcs_wire.h"

extern char **environ;

#define SVC_START_S    30.0  /* mcstatd writes its port file within this */
#define SVC_POLL_US    20000 /* polling period of waits */
#define SVC_READ_CHUNK 65536 /* bytes asked of one recv() */
#define SVC_PATH       1024
#define SVC_HASH_ZERO  "xxh3:0000000000000000"
#define SVC_MAXDEPTH   5 /* synthetic jobs: the daemon only forwards it */
#define SVC_SEED       7
#define SVC_MAX_ARGS   48
#define SVC_KIB        1024.0
#define SVC_GB         1e9
#define SVC_MS_PER_S   1000.0
/* Byte offsets of the ids a TILE_RESULT payload starts with (PROTOCOL.md §4.5: rect, then
 * job_id, lease_id, iteration); svc_tile_check decodes a patched frame to prove them. */
#define SVC_RESULT_JOB_AT   16
#define SVC_RESULT_LEASE_AT 24
#define SVC_RESULT_ITER_AT  32
#define SVC_HDR_RID_AT      8
#define SVC_HDR_CHECK_AT    20

static inline void svc_die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("bench_service: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

static inline void svc_nap(void)
{
    struct timespec t = {0, SVC_POLL_US * 1000L};
    nanosleep(&t, NULL);
}

/* ---- connections ----------------------------------------------------------------------- */

struct svc_peer {
    int fd;
    uint32_t next_id;
    struct mcs_buf in;
    uint32_t caps; /* WELCOME's capabilities: without MCS_CAP_ZSTD, send raw blocks */
};

static inline int svc_connect_tcp(int port)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || connect(fd, (struct sockaddr *)&a, sizeof a) != 0)
        svc_die("cannot connect to 127.0.0.1:%d", port);
    return fd;
}

static inline void svc_send_all(int fd, const void *p, size_t n)
{
    const uint8_t *b = p;
    while (n > 0) {
        ssize_t k = send(fd, b, n, MSG_NOSIGNAL);
        if (k <= 0)
            svc_die("send failed");
        b += k;
        n -= (size_t)k;
    }
}

static inline void svc_attach(struct svc_peer *p, int fd)
{
    memset(p, 0, sizeof *p);
    p->fd = fd;
    mcs_buf_init(&p->in, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
}

static inline void svc_close(struct svc_peer *p)
{
    close(p->fd);
    mcs_buf_fini(&p->in);
}

static inline uint32_t svc_send(struct svc_peer *p, const struct mcs_msg *m)
{
    struct mcs_buf out;
    char err[MCS_ERR_LEN];
    mcs_buf_init(&out, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    uint32_t id = ++p->next_id;
    if (mcs_wire_encode(&out, id, 0, m, err) != MCS_OK)
        svc_die("encode %s: %s", mcs_wire_type_name(m->type), err);
    svc_send_all(p->fd, out.data, out.len);
    mcs_buf_fini(&out);
    return id;
}

/* Receive and decode one frame. JSON replies are copied to *json (malloc'ed; NULL for other
 * types) and nothing points into the receive buffer afterwards. */
static inline void svc_recv(struct svc_peer *p, struct mcs_msg *m, char **json)
{
    char err[MCS_ERR_LEN];
    if (json)
        *json = NULL;
    for (;;) {
        struct mcs_proto_header h;
        size_t flen = 0;
        if (mcs_wire_frame_scan(p->in.data, p->in.len, MCS_PROTO_MAX_PAYLOAD, &h, &flen, err) !=
            MCS_OK)
            svc_die("bad frame from mcstatd: %s", err);
        if (flen > 0) {
            if (mcs_wire_decode(h.type, p->in.data + MCS_PROTO_HEADER_SIZE, h.payload_len, m,
                                err) != MCS_OK)
                svc_die("decode %s: %s", mcs_wire_type_name(h.type), err);
            if ((m->type == MCS_MSG_HEALTH_REPLY || m->type == MCS_MSG_STATUS_REPLY) && json) {
                *json = strndup(m->u.json.json, m->u.json.len);
                if (!*json)
                    svc_die("out of memory");
            }
            if (m->type == MCS_MSG_RESULT_DATA)
                svc_die("unexpected RESULT_DATA");
            mcs_buf_consume(&p->in, flen);
            return;
        }
        if (mcs_buf_reserve(&p->in, SVC_READ_CHUNK) != MCS_OK)
            svc_die("receive buffer full");
        ssize_t k = recv(p->fd, p->in.data + p->in.len, SVC_READ_CHUNK, 0);
        if (k <= 0)
            svc_die("mcstatd closed the connection");
        p->in.len += (size_t)k;
    }
}

/* One request, one reply of type want (ERROR ends the benchmark). */
static inline void svc_call(struct svc_peer *p, const struct mcs_msg *m, uint16_t want,
                            struct mcs_msg *r, char **json)
{
    svc_send(p, m);
    svc_recv(p, r, json);
    if (r->type != want)
        svc_die("%s: got %s%s%s", mcs_wire_type_name(m->type), mcs_wire_type_name(r->type),
                r->type == MCS_MSG_ERROR ? ": " : "",
                r->type == MCS_MSG_ERROR ? r->u.error.text : "");
}

static inline void svc_hello(struct svc_peer *p, uint8_t role)
{
    struct mcs_msg m = {.type = MCS_MSG_HELLO}, r;
    m.u.hello = (struct mcs_msg_hello){.version_min = MCS_PROTO_VERSION,
                                       .version_max = MCS_PROTO_VERSION,
                                       .role = role,
                                       .capabilities = MCS_CAP_ZSTD | MCS_CAP_PREFETCH,
                                       .max_payload = MCS_PROTO_MAX_PAYLOAD,
                                       .node = "bench"};
    svc_call(p, &m, MCS_MSG_WELCOME, &r, NULL);
    p->caps = r.u.welcome.capabilities;
}

/* Whether p's tile results go as raw blocks (the daemon left zstd out, as a worker does). */
static inline bool svc_raw_blocks(const struct svc_peer *p)
{
    return !(p->caps & MCS_CAP_ZSTD);
}

static inline void svc_open(struct svc_peer *p, int port, uint8_t role)
{
    svc_attach(p, svc_connect_tcp(port));
    svc_hello(p, role);
}

/* HEALTH (full false) or STATUS as a malloc'ed JSON string. */
static inline char *svc_json(struct svc_peer *p, bool full)
{
    struct mcs_msg m, r;
    char *text;
    memset(&m, 0, sizeof m);
    m.type = full ? MCS_MSG_STATUS : MCS_MSG_HEALTH;
    svc_call(p, &m, full ? MCS_MSG_STATUS_REPLY : MCS_MSG_HEALTH_REPLY, &r, &text);
    return text;
}

/* The integer after the first "key": of a JSON text; -1 when absent. */
static inline long long svc_json_int(const char *text, const char *key)
{
    char pat[MCS_PROTO_NAME_MAX + 4];
    snprintf(pat, sizeof pat, "\"%s\":", key);
    const char *at = strstr(text, pat);
    return at ? strtoll(at + strlen(pat), NULL, 10) : -1;
}

/* A side × side synthetic job of variant v: fixed_spp per iteration (0: the variant's
 * schedule), stopping at stop_spp mean spp, with option lagged_budget when lagged. Its id. */
static inline uint64_t svc_submit_lagged(struct svc_peer *client, const char *v, uint32_t side,
                                         uint32_t fixed_spp, uint64_t stop_spp, bool lagged)
{
    static struct mcs_msg m; /* large (paths, options): not on the stack */
    struct mcs_msg r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_SUBMIT;
    m.u.job_submit = (struct mcs_msg_job_submit){
        .scene_path = "synthetic.pbrt",
        .scene_hash = SVC_HASH_ZERO,
        .width = side,
        .height = side,
        .maxdepth = SVC_MAXDEPTH,
        .film_scale = 1,
        .seed = SVC_SEED,
        .stop = {.kind = MCS_STOP_SPP, .spp = stop_spp},
        .noptions = fixed_spp ? 1 : 0,
        .options = {{.type = MCS_OPT_U64, .key = "spp_per_iteration", .u64 = fixed_spp}}};
    snprintf(m.u.job_submit.variant, sizeof m.u.job_submit.variant, "%s", v);
    if (lagged)
        m.u.job_submit.options[m.u.job_submit.noptions++] =
            (struct mcs_msg_option){.type = MCS_OPT_BOOL, .key = "lagged_budget", .b = true};
    svc_call(client, &m, MCS_MSG_JOB_ACCEPTED, &r, NULL);
    return r.u.job_ref.job_id;
}

/* svc_submit_lagged of a synchronous job. */
static inline uint64_t svc_submit(struct svc_peer *client, const char *v, uint32_t side,
                                  uint32_t fixed_spp, uint64_t stop_spp)
{
    return svc_submit_lagged(client, v, side, fixed_spp, stop_spp, false);
}

static inline struct mcs_msg_job_info svc_job_info(struct svc_peer *client, uint64_t id)
{
    struct mcs_msg m = {.type = MCS_MSG_JOB_STATUS, .u.job_ref.job_id = id}, r;
    svc_call(client, &m, MCS_MSG_JOB_INFO, &r, NULL);
    return r.u.job_info;
}

/* One WORK_REQUEST for up to want leases, followed by a PING so that the end of the batch is
 * known (replies come in request order). Stores the leases in out[0..] and returns how many
 * (0: WORK_NONE). */
static inline uint32_t svc_lease_batch(struct svc_peer *w, uint32_t want, struct mcs_msg *out)
{
    struct mcs_msg m = {.type = MCS_MSG_WORK_REQUEST, .u.work_request.want = want}, r;
    svc_send(w, &m);
    m = (struct mcs_msg){.type = MCS_MSG_PING};
    svc_send(w, &m);
    uint32_t got = 0;
    for (;;) {
        svc_recv(w, &r, NULL);
        if (r.type == MCS_MSG_PONG)
            return got;
        if (r.type == MCS_MSG_WORK_LEASE && got < want)
            out[got++] = r;
        else if (r.type != MCS_MSG_WORK_NONE)
            svc_die("WORK_REQUEST: got %s", mcs_wire_type_name(r.type));
    }
}

/* Lease n tiles (every tile of the next iteration), polling through the barrier. */
static inline void svc_lease_all(struct svc_peer *w, uint32_t n, struct mcs_msg *out)
{
    for (uint32_t have = 0; have < n;) {
        uint32_t want = n - have < MCS_PROTO_MAX_WANT ? n - have : MCS_PROTO_MAX_WANT;
        uint32_t got = svc_lease_batch(w, want, out + have);
        have += got;
        if (!got)
            svc_nap();
    }
}

/* ---- the daemon ------------------------------------------------------------------------ */

struct svc_daemon {
    pid_t pid;
    int port;
    char dir[SVC_PATH];     /* state directory (a fresh mkdtemp) */
    char err[2 * SVC_PATH]; /* its stderr */
};

/* The directory of this executable: mcstatd and mcstat-render are built beside it (bin/). */
static inline void svc_bin_path(const char *name, char *out, size_t size)
{
    char self[SVC_PATH / 2];
    ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    if (n <= 0)
        svc_die("cannot read /proc/self/exe");
    self[n] = '\0';
    char *slash = strrchr(self, '/');
    *slash = '\0';
    snprintf(out, size, "%s/%s", self, name);
    if (access(out, X_OK) != 0)
        svc_die("%s is not built (build its target first)", out);
}

static inline pid_t svc_spawn(const char *const *argv, const char *err_path)
{
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, err_path, O_WRONLY | O_CREAT | O_TRUNC,
                                     0600);
    pid_t pid;
    if (posix_spawn(&pid, argv[0], &fa, NULL, (char *const *)argv, environ) != 0)
        svc_die("cannot start %s", argv[0]);
    posix_spawn_file_actions_destroy(&fa);
    return pid;
}

/* Start mcstatd with the NULL-terminated KEY=VALUE list sets on 127.0.0.1 port 0. */
static inline void svc_daemon_start(struct svc_daemon *d, const char *device,
                                    const char *const *sets)
{
    char bin[SVC_PATH], port_file[2 * SVC_PATH];
    snprintf(d->dir, sizeof d->dir, "/tmp/bench_service.XXXXXX");
    if (!mkdtemp(d->dir))
        svc_die("mkdtemp failed");
    snprintf(port_file, sizeof port_file, "%s/port", d->dir);
    snprintf(d->err, sizeof d->err, "%s/mcstatd.err", d->dir);
    svc_bin_path("mcstatd", bin, sizeof bin);
    const char *argv[SVC_MAX_ARGS] = {bin,    "--listen",    "127.0.0.1:0",   "--state-dir",
                                      d->dir, "--port-file", port_file,       "--device",
                                      device, "--set",       "log_level=warn"};
    size_t n = 11;
    for (size_t i = 0; sets && sets[i] && n + 3 < SVC_MAX_ARGS; i++) {
        argv[n++] = "--set";
        argv[n++] = sets[i];
    }
    argv[n] = NULL;
    d->pid = svc_spawn(argv, d->err);
    for (double t = 0; t < SVC_START_S; t += SVC_POLL_US / 1e6) {
        FILE *f = fopen(port_file, "r");
        int ok = f && fscanf(f, "%d", &d->port) == 1;
        if (f)
            fclose(f);
        if (ok)
            return;
        svc_nap();
    }
    svc_die("mcstatd did not start (see %s)", d->err);
}

/* SIGTERM, wait, and remove the state directory. */
static inline void svc_daemon_stop(struct svc_daemon *d)
{
    int st = 0;
    kill(d->pid, SIGTERM);
    waitpid(d->pid, &st, 0);
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
        fprintf(stderr, "bench_service: mcstatd ended with status %d (see %s)\n", st, d->err);
    else {
        char cmd[2 * SVC_PATH];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", d->dir);
        if (system(cmd) != 0)
            fprintf(stderr, "bench_service: could not remove %s\n", d->dir);
    }
}

/* ---- /proc figures --------------------------------------------------------------------- */

/* User + system CPU seconds of process pid (all its threads), from /proc/PID/stat. */
static inline double svc_proc_cpu_s(pid_t pid)
{
    char path[64], buf[4096];
    snprintf(path, sizeof path, "/proc/%d/stat", (int)pid);
    FILE *f = fopen(path, "r");
    size_t n = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f)
        fclose(f);
    buf[n] = '\0';
    const char *p = strrchr(buf, ')'); /* the command name may hold spaces */
    unsigned long long ut = 0, stime = 0;
    if (!p ||
        sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &ut, &stime) != 2)
        svc_die("cannot read %s", path);
    return (double)(ut + stime) / (double)sysconf(_SC_CLK_TCK);
}

/* Peak resident set of process pid in MiB (VmHWM of /proc/PID/status). */
static inline double svc_proc_peak_mib(pid_t pid)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    double kib = -1;
    while (f && fgets(line, sizeof line, f))
        if (sscanf(line, "VmHWM: %lf", &kib) == 1)
            break;
    if (f)
        fclose(f);
    return kib / SVC_KIB;
}

/* ---- pre-rendered tile results --------------------------------------------------------- */

/* A splitmix64 step: cheap, finite, well-spread sample values (any finite sample will do:
 * the daemon checks counts, finiteness and layout, not which samples these are). */
static inline uint64_t svc_mix(uint64_t *z)
{
    uint64_t x = (*z += 0x9e3779b97f4a7c15ull);
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

#define SVC_UNIT_53 (1.0 / 9007199254740992.0) /* 2^-53: 53 random bits to [0, 1) */

/*
 * A TILE_RESULT frame of lease l: count[i] samples in pixel i, as the lease asks, encoded
 * into *frame (initialised here; mcs_buf_fini it). svc_tile_address re-addresses it to
 * another lease of the same tile with the same counts. Returns the raw statistics bytes it
 * carries (4-byte count + 8 bytes per plane, per pixel: what the frame holds before
 * compression). raw_blocks: no zstd blocks (svc_raw_blocks).
 */
static inline size_t svc_tile_encode(const struct mcs_msg_work_lease *l, struct mcs_buf *frame,
                                     bool raw_blocks)
{
    struct mcs_msg m;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_TILE_RESULT;
    struct mcs_msg_tile_result *r = &m.u.tile_result;
    r->job_id = l->job_id;
    r->lease_id = l->lease_id;
    r->iteration = l->iteration;
    r->tile = l->tile;
    r->raw_blocks = raw_blocks;
    if (mcs_stats_init(&r->stats, &l->layout, l->tile.w, l->tile.h) != MCS_OK)
        svc_die("out of memory");
    uint64_t z = ((uint64_t)l->tile.x << 32) ^ l->tile.y ^ ((uint64_t)l->iteration << 48);
    for (uint32_t y = 0; y < l->tile.h; y++)
        for (uint32_t x = 0; x < l->tile.w; x++)
            for (uint32_t k = 0; k < l->count[(size_t)y * l->tile.w + x]; k++) {
                struct mcs_sample s;
                memset(&s, 0, sizeof s);
                for (int c = 0; c < MCS_CHANNELS; c++)
                    s.rgb[c] = (double)(svc_mix(&z) >> 11) * SVC_UNIT_53 * (c + 1);
                s.u = (double)(svc_mix(&z) >> 11) * SVC_UNIT_53;
                s.v = (double)(svc_mix(&z) >> 11) * SVC_UNIT_53;
                s.albedo[0] = s.albedo[1] = s.albedo[2] = 0.5f;
                s.normal[2] = 1.0f;
                mcs_stats_add(&r->stats, x, y, &s);
            }
    mcs_buf_init(frame, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    if (mcs_wire_encode(frame, 1, 0, &m, err) != MCS_OK)
        svc_die("encode TILE_RESULT: %s", err);
    size_t raw =
        (size_t)l->tile.w * l->tile.h * (sizeof(uint32_t) + l->layout.nplanes * sizeof(double));
    mcs_stats_fini(&r->stats);
    return raw;
}

/* Point an encoded TILE_RESULT at lease l (same tile) with request id rid: ids and checksum. */
static inline void svc_tile_address(struct mcs_buf *frame, const struct mcs_msg_work_lease *l,
                                    uint32_t rid)
{
    uint8_t *pl = frame->data + MCS_PROTO_HEADER_SIZE;
    size_t n = frame->len - MCS_PROTO_HEADER_SIZE;
    mcs_store_le64(pl + SVC_RESULT_JOB_AT, l->job_id);
    mcs_store_le64(pl + SVC_RESULT_LEASE_AT, l->lease_id);
    mcs_store_le32(pl + SVC_RESULT_ITER_AT, l->iteration);
    mcs_store_le32(frame->data + SVC_HDR_RID_AT, rid);
    mcs_store_le32(frame->data + SVC_HDR_CHECK_AT, mcs_wire_checksum(pl, n));
}

/* Decode a re-addressed frame and check it says what svc_tile_address wrote. */
static inline void svc_tile_check(const struct mcs_buf *frame, const struct mcs_msg_work_lease *l)
{
    struct mcs_proto_header h;
    struct mcs_msg m;
    size_t flen = 0;
    char err[MCS_ERR_LEN];
    if (mcs_wire_frame_scan(frame->data, frame->len, MCS_PROTO_MAX_PAYLOAD, &h, &flen, err) !=
            MCS_OK ||
        flen != frame->len ||
        mcs_wire_decode(h.type, frame->data + MCS_PROTO_HEADER_SIZE, h.payload_len, &m, err) !=
            MCS_OK)
        svc_die("re-addressed tile result does not decode: %s", err);
    if (m.u.tile_result.job_id != l->job_id || m.u.tile_result.lease_id != l->lease_id ||
        m.u.tile_result.iteration != l->iteration)
        svc_die("re-addressed tile result carries other ids (PROTOCOL.md layout changed?)");
    mcs_msg_free(&m);
}

#endif
