/*
 * test_daemon_peer.h: what the mcstatd end-to-end tests share — a simulated MCSP peer (client
 * or worker) over TCP or a Unix socket, a daemon started on 127.0.0.1 port 0 and a temporary
 * Unix socket, job submission, and a synthetic renderer whose sample k of pixel (x, y) is a
 * pure function of (x, y, k), so any worker, in any order, produces the same bits.
 *
 * Header-only (static inline) because each test_daemon_*.c is its own executable. Every
 * helper asserts with cmocka: call them from inside a test.
 */
#ifndef TEST_DAEMON_PEER_H
#define TEST_DAEMON_PEER_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <arpa/inet.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "mcs_test.h"
#include "mcs_wire.h"

#define PEER_DAEMON_START_S 20.0 /* the daemon writes its port file within this */
#define PEER_RECV_TIMEOUT_S 20   /* one reply arrives within this */
#define PEER_DONE_S         60.0 /* a test job finishes within this */
#define PEER_POLL_US        20000
#define PEER_READ_CHUNK     65536
#define PEER_HASH_ZERO      "xxh3:0000000000000000"
#define PEER_MAX_SETS       16 /* --set pairs of one daemon start */
#define PEER_ARGV_FIXED     14 /* argv entries besides the --set pairs */
#define PEER_PATH_MAX       1024

struct peer {
    int fd;
    uint32_t next_id;
    struct mcs_buf in;
};

struct peer_daemon {
    pid_t pid;
    int port;
    char sock[PEER_PATH_MAX], err[PEER_PATH_MAX];
};

static inline void peer_timeouts(int fd)
{
    struct timeval tv = {PEER_RECV_TIMEOUT_S, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
}

static inline int peer_connect_tcp(int port)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(connect(fd, (struct sockaddr *)&a, sizeof a), 0);
    peer_timeouts(fd);
    return fd;
}

static inline int peer_connect_unix(const char *path)
{
    int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    struct sockaddr_un a = {.sun_family = AF_UNIX};
    size_t n = strlen(path);
    assert_true(n < sizeof a.sun_path);
    memcpy(a.sun_path, path, n + 1);
    assert_int_equal(connect(fd, (struct sockaddr *)&a, sizeof a), 0);
    peer_timeouts(fd);
    return fd;
}

static inline void peer_send_all(int fd, const void *p, size_t n)
{
    const uint8_t *b = p;
    while (n > 0) {
        ssize_t k = send(fd, b, n, MSG_NOSIGNAL);
        assert_true(k > 0);
        b += k;
        n -= (size_t)k;
    }
}

/* Encode m into out (initialised by the caller) with a fresh request id. */
static inline uint32_t peer_encode(struct peer *p, const struct mcs_msg *m, struct mcs_buf *out)
{
    char err[MCS_ERR_LEN];
    uint32_t id = ++p->next_id;
    assert_int_equal(mcs_wire_encode(out, id, 0, m, err), MCS_OK);
    return id;
}

static inline uint32_t peer_send(struct peer *p, const struct mcs_msg *m)
{
    struct mcs_buf out;
    mcs_buf_init(&out, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    uint32_t id = peer_encode(p, m, &out);
    peer_send_all(p->fd, out.data, out.len);
    mcs_buf_fini(&out);
    return id;
}

/* Receive one frame; returns 0 and fills h, m (decoded) or -1 when the peer closed. JSON and
 * RESULT_DATA replies point into the buffer: drop them with peer_consume_json when done. */
static inline int peer_recv(struct peer *p, struct mcs_proto_header *h, struct mcs_msg *m)
{
    for (;;) {
        size_t flen = 0;
        char err[MCS_ERR_LEN];
        if (p->in.len > 0) {
            assert_int_equal(
                mcs_wire_frame_scan(p->in.data, p->in.len, MCS_PROTO_MAX_PAYLOAD, h, &flen, err),
                MCS_OK);
            if (flen > 0) {
                assert_int_equal(mcs_wire_decode(h->type, p->in.data + MCS_PROTO_HEADER_SIZE,
                                                 h->payload_len, m, err),
                                 MCS_OK);
                if (m->type != MCS_MSG_HEALTH_REPLY && m->type != MCS_MSG_STATUS_REPLY &&
                    m->type != MCS_MSG_RESULT_DATA)
                    mcs_buf_consume(&p->in, flen);
                return 0;
            }
        }
        assert_int_equal(mcs_buf_reserve(&p->in, PEER_READ_CHUNK), MCS_OK);
        ssize_t k = recv(p->fd, p->in.data + p->in.len, PEER_READ_CHUNK, 0);
        if (k <= 0)
            return -1;
        p->in.len += (size_t)k;
    }
}

static inline void peer_consume_json(struct peer *p, const struct mcs_proto_header *h)
{
    mcs_buf_consume(&p->in, MCS_PROTO_HEADER_SIZE + h->payload_len);
}

/* Receive one reply that must be ERROR with this code. */
static inline void peer_expect_error(struct peer *p, uint16_t code)
{
    struct mcs_proto_header h;
    struct mcs_msg r;
    assert_int_equal(peer_recv(p, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_ERROR);
    assert_int_equal(h.status, code);
    mcs_msg_free(&r);
}

/* True when the daemon closed p's connection (no further frame arrives). */
static inline bool peer_closed_by_daemon(struct peer *p)
{
    struct mcs_proto_header h;
    struct mcs_msg r;
    while (peer_recv(p, &h, &r) == 0) {
        if (r.type == MCS_MSG_HEALTH_REPLY || r.type == MCS_MSG_STATUS_REPLY)
            peer_consume_json(p, &h);
        mcs_msg_free(&r);
    }
    return true;
}

static inline void peer_attach(struct peer *p, int fd)
{
    memset(p, 0, sizeof *p);
    p->fd = fd;
    mcs_buf_init(&p->in, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
}

static inline void peer_hello(struct peer *p, uint8_t role)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_HELLO;
    m.u.hello.version_min = m.u.hello.version_max = MCS_PROTO_VERSION;
    m.u.hello.role = role;
    m.u.hello.max_payload = MCS_PROTO_MAX_PAYLOAD;
    snprintf(m.u.hello.node, sizeof m.u.hello.node, "test");
    peer_send(p, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(p, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_WELCOME);
    mcs_msg_free(&r);
}

static inline void peer_open(struct peer *p, int fd, uint8_t role)
{
    peer_attach(p, fd);
    peer_hello(p, role);
}

static inline void peer_close(struct peer *p)
{
    close(p->fd);
    mcs_buf_fini(&p->in);
}

/* ---- synthetic renderer ---------------------------------------------------------------- */

static inline void peer_synth_sample(uint32_t x, uint32_t y, uint64_t k, struct mcs_sample *s)
{
    uint64_t z = ((uint64_t)x << 40) ^ ((uint64_t)y << 20) ^ k;
    memset(s, 0, sizeof *s);
    for (int c = 0; c < 3; c++) {
        z = z * 6364136223846793005ull + 1442695040888963407ull;
        s->rgb[c] = (double)(z >> 11) / 9007199254740992.0 * (1.0 + c);
    }
    s->u = (double)((z >> 7) & 1023) / 1024.0;
    s->v = (double)((z >> 17) & 1023) / 1024.0;
    s->albedo[0] = s->albedo[1] = s->albedo[2] = 0.5f;
    s->normal[2] = 1.0f;
}

/* Render a lease's exact ranges into a TILE_RESULT (count_bias added to pixel 0's count). */
static inline void peer_build_result(const struct mcs_msg_work_lease *l, struct mcs_msg *out,
                                     int count_bias)
{
    memset(out, 0, sizeof *out);
    out->type = MCS_MSG_TILE_RESULT;
    struct mcs_msg_tile_result *r = &out->u.tile_result;
    r->job_id = l->job_id;
    r->lease_id = l->lease_id;
    r->iteration = l->iteration;
    r->tile = l->tile;
    assert_int_equal(mcs_stats_init(&r->stats, &l->layout, l->tile.w, l->tile.h), MCS_OK);
    for (uint32_t y = 0; y < l->tile.h; y++)
        for (uint32_t x = 0; x < l->tile.w; x++) {
            size_t i = (size_t)y * l->tile.w + x;
            uint64_t n = l->count[i] + (i == 0 ? (uint64_t)count_bias : 0);
            for (uint64_t k = l->first[i]; k < l->first[i] + n; k++) {
                struct mcs_sample s;
                peer_synth_sample(l->tile.x + x, l->tile.y + y, k, &s);
                mcs_stats_add(&r->stats, x, y, &s);
            }
        }
}

/* ---- daemon ---------------------------------------------------------------------------- */

/* Start mcstatd with its state in state_dir and the NULL-terminated KEY=VALUE list sets. */
/*
 * In an ASan build, add opt ("key=value") to ASAN_OPTIONS for the processes the test starts
 * from now on (a no-op in other builds). A test that needs ASan to behave otherwise than by
 * default says why where it calls this.
 */
static inline void peer_asan_option(const char *opt)
{
#if defined(__SANITIZE_ADDRESS__)
    static char opts[PEER_PATH_MAX];
    char old[PEER_PATH_MAX];
    snprintf(old, sizeof old, "%s", getenv("ASAN_OPTIONS") ? getenv("ASAN_OPTIONS") : "");
    const int n = snprintf(opts, sizeof opts, "%s%s%s", old, old[0] ? ":" : "", opt);
    assert_true(n > 0 && (size_t)n < sizeof opts);
    assert_int_equal(setenv("ASAN_OPTIONS", opts, 1), 0);
#else
    (void)opt;
#endif
}

static inline void peer_daemon_start(struct peer_daemon *d, const char *state_dir,
                                     const char *const *sets)
{
    char port_file[PEER_PATH_MAX];
    snprintf(port_file, sizeof port_file, "%s", mcs_test_tmp_path("port"));
    snprintf(d->sock, sizeof d->sock, "%s", mcs_test_tmp_path("sock"));
    snprintf(d->err, sizeof d->err, "%s", mcs_test_tmp_path("daemon.err"));
    unlink(port_file);
    const char *argv[PEER_ARGV_FIXED + 2 * PEER_MAX_SETS + 1] = {mcs_test_bin("mcstatd"),
                                                                 "--listen",
                                                                 "127.0.0.1:0",
                                                                 "--unix",
                                                                 d->sock,
                                                                 "--state-dir",
                                                                 state_dir,
                                                                 "--port-file",
                                                                 port_file,
                                                                 "--device",
                                                                 "cpu",
                                                                 "--set",
                                                                 "log_level=warn"};
    size_t n = 13;
    for (size_t i = 0; sets && sets[i]; i++) {
        assert_true(i < PEER_MAX_SETS);
        argv[n++] = "--set";
        argv[n++] = sets[i];
    }
    argv[n] = NULL;
    d->pid = mcs_test_spawn(argv, NULL, NULL, d->err);
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; t < PEER_DAEMON_START_S; t += PEER_POLL_US / 1e6) {
        FILE *f = fopen(port_file, "r");
        if (f && fscanf(f, "%d", &d->port) == 1) {
            fclose(f);
            return;
        }
        if (f)
            fclose(f);
        nanosleep(&nap, NULL);
    }
    fail_msg("mcstatd did not write its port file");
}

static inline void peer_daemon_stop(struct peer_daemon *d)
{
    kill(d->pid, SIGTERM);
    mcs_test_assert_status(mcs_test_wait(d->pid, PEER_DONE_S), 0, "mcstatd after SIGTERM", d->err);
}

#define PEER_WORKER_STOP_S 20.0                 /* a worker finishes its tile and exits */
#define PEER_ADDR_MAX      (PEER_PATH_MAX + 32) /* "unix:PATH" or "127.0.0.1:PORT" */

/* A daemon in a fresh temporary directory (state in "state") with one real mcstat-worker
 * (one thread) on its Unix socket: the CLI tests' farm. */
struct peer_farm {
    struct peer_daemon daemon;
    pid_t worker;
    char unix_addr[PEER_ADDR_MAX]; /* "unix:PATH" of the daemon's socket */
    char tcp_addr[PEER_ADDR_MAX];  /* "127.0.0.1:PORT" */
};

/* cmocka group setup: 0, or -1 when the temporary directory cannot be made. */
static inline int peer_farm_start(struct peer_farm *f, const char *name)
{
    if (mcs_test_tmpdir_create(name) != 0)
        return -1;
    peer_daemon_start(&f->daemon, mcs_test_tmp_path("state"), NULL);
    snprintf(f->unix_addr, sizeof f->unix_addr, "unix:%s", f->daemon.sock);
    snprintf(f->tcp_addr, sizeof f->tcp_addr, "127.0.0.1:%d", f->daemon.port);
    const char *argv[] = {mcs_test_bin("mcstat-worker"),
                          "--connect",
                          f->unix_addr,
                          "--threads",
                          "1",
                          "--log-level",
                          "warn",
                          NULL};
    f->worker = mcs_test_spawn(argv, NULL, NULL, mcs_test_tmp_path("worker.err"));
    return 0;
}

/* cmocka group teardown: stop the worker and the daemon, remove the temporary directory. */
static inline int peer_farm_stop(struct peer_farm *f)
{
    kill(f->worker, SIGTERM);
    mcs_test_wait(f->worker, PEER_WORKER_STOP_S);
    peer_daemon_stop(&f->daemon);
    return mcs_test_tmpdir_remove();
}

/* The JOB_SUBMIT of a side×side synthetic job of variant v stopping at stop_spp mean spp. */
static inline void peer_submit_msg(struct mcs_msg *m, const char *v, uint32_t side,
                                   uint64_t stop_spp)
{
    memset(m, 0, sizeof *m);
    m->type = MCS_MSG_JOB_SUBMIT;
    struct mcs_msg_job_submit *s = &m->u.job_submit;
    snprintf(s->scene_path, sizeof s->scene_path, "synthetic.pbrt");
    snprintf(s->scene_hash, sizeof s->scene_hash, PEER_HASH_ZERO);
    s->width = s->height = side;
    s->maxdepth = 5;
    s->film_scale = 1;
    s->seed = 7;
    snprintf(s->variant, sizeof s->variant, "%s", v);
    s->stop.kind = MCS_STOP_SPP;
    s->stop.spp = stop_spp;
}

/* Send JOB_SUBMIT m and return the accepted job's id (fails the test when refused). */
static inline uint64_t peer_submit_send(struct peer *client, const struct mcs_msg *m)
{
    struct mcs_msg r;
    peer_send(client, m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(client, &h, &r), 0);
    if (r.type != MCS_MSG_JOB_ACCEPTED)
        fail_msg("submit: %s", r.type == MCS_MSG_ERROR ? r.u.error.text : "?");
    return r.u.job_ref.job_id;
}

/* Submit a side×side synthetic job of variant v stopping at stop_spp mean spp. */
static inline uint64_t peer_submit(struct peer *client, const char *v, uint32_t side,
                                   uint64_t stop_spp)
{
    struct mcs_msg m;
    peer_submit_msg(&m, v, side, stop_spp);
    return peer_submit_send(client, &m);
}

/* JOB_STATUS or JOB_CANCEL (type) of job id: its JOB_INFO reply. */
static inline struct mcs_msg_job_info peer_job_request(struct peer *client, uint16_t type,
                                                       uint64_t id)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = type;
    m.u.job_ref.job_id = id;
    peer_send(client, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_JOB_INFO);
    return r.u.job_info;
}

static inline struct mcs_msg_job_info peer_job_info(struct peer *client, uint64_t id)
{
    return peer_job_request(client, MCS_MSG_JOB_STATUS, id);
}

/* Ask for one lease: 1 and *lease filled (free it with mcs_msg_free), 0 on WORK_NONE. */
static inline int peer_lease(struct peer *w, struct mcs_msg *lease)
{
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_WORK_REQUEST;
    m.u.work_request.want = 1;
    peer_send(w, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(w, &h, lease), 0);
    if (lease->type == MCS_MSG_WORK_NONE)
        return 0;
    assert_int_equal(lease->type, MCS_MSG_WORK_LEASE);
    return 1;
}

/* Render and return a lease; the daemon's reply must be TILE_ACK with this outcome. */
static inline void peer_return(struct peer *w, const struct mcs_msg_work_lease *l, int outcome)
{
    struct mcs_msg res, r;
    peer_build_result(l, &res, 0);
    peer_send(w, &res);
    mcs_msg_free(&res);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(w, &h, &r), 0);
    if (r.type != MCS_MSG_TILE_ACK)
        fail_msg("tile result: %s", r.type == MCS_MSG_ERROR ? r.u.error.text : "not an ACK");
    assert_int_equal(r.u.tile_ack.outcome, outcome);
}

/* One lease rendered and merged: 1, or 0 on WORK_NONE. */
static inline int peer_work_once(struct peer *w)
{
    struct mcs_msg l;
    if (!peer_lease(w, &l))
        return 0;
    peer_return(w, &l.u.work_lease, MCS_ACK_MERGED);
    mcs_msg_free(&l);
    return 1;
}

/* Drive job id with one worker until it has `iterations` iterations (0: until done). */
static inline void peer_drive(struct peer *client, struct peer *worker, uint64_t id,
                              uint32_t iterations)
{
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; t < PEER_DONE_S;) {
        struct mcs_msg_job_info info = peer_job_info(client, id);
        if (iterations ? info.iteration >= iterations : info.state == MCS_JOB_DONE)
            return;
        assert_int_not_equal(info.state, MCS_JOB_FAILED);
        if (!peer_work_once(worker)) {
            nanosleep(&nap, NULL);
            t += PEER_POLL_US / 1e6;
        }
    }
    fail_msg("job %llu did not get there", (unsigned long long)id);
}

/* The JSON reply of HEALTH (full false) or STATUS, as a heap string. */
static inline char *peer_json(struct peer *p, bool full)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = full ? MCS_MSG_STATUS : MCS_MSG_HEALTH;
    peer_send(p, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(p, &h, &r), 0);
    assert_int_equal(r.type, full ? MCS_MSG_STATUS_REPLY : MCS_MSG_HEALTH_REPLY);
    char *text = malloc(r.u.json.len + 1);
    assert_non_null(text);
    memcpy(text, r.u.json.json, r.u.json.len);
    text[r.u.json.len] = '\0';
    peer_consume_json(p, &h);
    return text;
}

static inline void peer_health_ok(struct peer *p)
{
    char *text = peer_json(p, false);
    assert_non_null(strstr(text, "\"status\""));
    free(text);
}

/* A counter of STATUS ("counters":{"name":N}). */
static inline uint64_t peer_counter(struct peer *p, const char *name)
{
    char *text = peer_json(p, true), key[128];
    snprintf(key, sizeof key, "\"%s\":", name);
    const char *at = strstr(text, key);
    if (!at)
        fail_msg("STATUS has no counter %s", name);
    uint64_t v = strtoull(at + strlen(key), NULL, 10);
    free(text);
    return v;
}

/* Byte-for-byte equality of two files. */
static inline void peer_assert_same_file(const char *a, const char *b)
{
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    assert_non_null(fa);
    assert_non_null(fb);
    int ca, cb;
    do {
        ca = fgetc(fa);
        cb = fgetc(fb);
        assert_int_equal(ca, cb);
    } while (ca != EOF);
    fclose(fa);
    fclose(fb);
}

#endif
