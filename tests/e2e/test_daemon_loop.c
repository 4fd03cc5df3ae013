/*
 * test_daemon_loop: mcstatd end to end on 127.0.0.1 port 0 and a temporary Unix socket.
 *
 * A client submits a job over TCP; a simulated worker on the Unix socket leases tiles,
 * accumulates synthetic samples of exactly the leased ranges (value a function of pixel and
 * sample index, so any worker produces the same bits) and returns them, until the job is done
 * and its outputs exist. Malformed input (bad magic, unknown type, wrong state, counts that
 * do not match the lease) gets its typed ERROR or a close while HEALTH is still answered, and
 * a non-loopback listen address is refused at start.
 */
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

#define DAEMON_START_S   20.0 /* the daemon writes its port file within this */
#define RECV_TIMEOUT_S   20   /* one reply arrives within this */
#define JOB_SIDE         64   /* film side, pixels (4 tiles of 32) */
#define JOB_TILE         "tile_size=32"
#define JOB_SPP          8    /* exponential schedule: iterations of 4 and 4 spp */
#define JOB_DONE_S       60.0
#define POLL_SLEEP_US    20000
#define HASH_ZERO        "xxh3:0000000000000000"

static pid_t daemon_pid;
static int daemon_port;

/* ---- simulated peer ------------------------------------------------------------------------ */

struct peer {
    int fd;
    uint32_t next_id;
    struct mcs_buf in;
};

static void peer_timeouts(int fd)
{
    struct timeval tv = {RECV_TIMEOUT_S, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
}

static int connect_tcp(int port)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(connect(fd, (struct sockaddr *)&a, sizeof a), 0);
    peer_timeouts(fd);
    return fd;
}

static int connect_unix(const char *path)
{
    int fd = socket(AF_UNIX, SOCK_STREAM, 0);
    struct sockaddr_un a = {.sun_family = AF_UNIX};
    snprintf(a.sun_path, sizeof a.sun_path, "%s", path);
    assert_int_equal(connect(fd, (struct sockaddr *)&a, sizeof a), 0);
    peer_timeouts(fd);
    return fd;
}

static void send_all(int fd, const void *p, size_t n)
{
    const uint8_t *b = p;
    while (n > 0) {
        ssize_t k = send(fd, b, n, MSG_NOSIGNAL);
        assert_true(k > 0);
        b += k;
        n -= (size_t)k;
    }
}

static uint32_t peer_send(struct peer *p, const struct mcs_msg *m)
{
    struct mcs_buf out;
    char err[MCS_ERR_LEN];
    mcs_buf_init(&out, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    uint32_t id = ++p->next_id;
    assert_int_equal(mcs_wire_encode(&out, id, 0, m, err), MCS_OK);
    send_all(p->fd, out.data, out.len);
    mcs_buf_fini(&out);
    return id;
}

/* Receive one frame; returns 0 and fills h, m (decoded) or -1 when the peer closed. */
static int peer_recv(struct peer *p, struct mcs_proto_header *h, struct mcs_msg *m)
{
    for (;;) {
        size_t flen = 0;
        char err[MCS_ERR_LEN];
        if (p->in.len > 0) {
            assert_int_equal(mcs_wire_frame_scan(p->in.data, p->in.len, MCS_PROTO_MAX_PAYLOAD, h,
                                                 &flen, err),
                             MCS_OK);
            if (flen > 0) {
                assert_int_equal(mcs_wire_decode(h->type, p->in.data + MCS_PROTO_HEADER_SIZE,
                                                 h->payload_len, m, err),
                                 MCS_OK);
                if (m->type == MCS_MSG_HEALTH_REPLY || m->type == MCS_MSG_STATUS_REPLY ||
                    m->type == MCS_MSG_RESULT_DATA) /* they point into the buffer: keep it */
                    return 0;
                mcs_buf_consume(&p->in, flen);
                return 0;
            }
        }
        assert_int_equal(mcs_buf_reserve(&p->in, 65536), MCS_OK);
        ssize_t k = recv(p->fd, p->in.data + p->in.len, 65536, 0);
        if (k <= 0)
            return -1;
        p->in.len += (size_t)k;
    }
}

/* Drop the frame a JSON reply pointed into. */
static void peer_consume_json(struct peer *p, const struct mcs_proto_header *h)
{
    mcs_buf_consume(&p->in, MCS_PROTO_HEADER_SIZE + h->payload_len);
}

static void peer_open(struct peer *p, int fd, uint8_t role)
{
    memset(p, 0, sizeof *p);
    p->fd = fd;
    mcs_buf_init(&p->in, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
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

static void peer_close(struct peer *p)
{
    close(p->fd);
    mcs_buf_fini(&p->in);
}

/* The synthetic sample k of pixel (x, y): a deterministic hash, so results do not depend on
 * which worker renders it. */
static void synth_sample(uint32_t x, uint32_t y, uint64_t k, struct mcs_sample *s)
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
static void build_result(const struct mcs_msg_work_lease *l, struct mcs_msg *out, int count_bias)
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
                synth_sample(l->tile.x + x, l->tile.y + y, k, &s);
                mcs_stats_add(&r->stats, x, y, &s);
            }
        }
}

/* ---- daemon ------------------------------------------------------------------------------ */

static void start_daemon_in(const char *state_dir)
{
    const char *port_file = mcs_test_tmp_path("port");
    unlink(port_file);
    const char *argv[] = {mcs_test_bin("mcstatd"), "--listen", "127.0.0.1:0",
                          "--unix", mcs_test_tmp_path("sock"),
                          "--state-dir", state_dir,
                          "--port-file", port_file, "--device", "cpu",
                          "--set", JOB_TILE, "--set", "log_level=warn", NULL};
    daemon_pid = mcs_test_spawn(argv, NULL, NULL, mcs_test_tmp_path("daemon.err"));
    struct timespec nap = {0, POLL_SLEEP_US * 1000};
    for (double t = 0; t < DAEMON_START_S; t += POLL_SLEEP_US / 1e6) {
        FILE *f = fopen(port_file, "r");
        if (f && fscanf(f, "%d", &daemon_port) == 1) {
            fclose(f);
            return;
        }
        if (f)
            fclose(f);
        nanosleep(&nap, NULL);
    }
    fail_msg("mcstatd did not write its port file");
}

static void start_daemon(void)
{
    start_daemon_in(mcs_test_tmp_path("state"));
}

static void stop_daemon(void)
{
    kill(daemon_pid, SIGTERM);
    mcs_test_assert_status(mcs_test_wait(daemon_pid, JOB_DONE_S), 0, "mcstatd after SIGTERM",
                           mcs_test_tmp_path("daemon.err"));
}

static uint64_t submit(struct peer *client)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_SUBMIT;
    struct mcs_msg_job_submit *s = &m.u.job_submit;
    snprintf(s->scene_path, sizeof s->scene_path, "synthetic.pbrt");
    snprintf(s->scene_hash, sizeof s->scene_hash, HASH_ZERO);
    s->width = s->height = JOB_SIDE;
    s->maxdepth = 5;
    s->film_scale = 1;
    s->seed = 7;
    snprintf(s->variant, sizeof s->variant, "mcl");
    s->stop.kind = MCS_STOP_SPP;
    s->stop.spp = JOB_SPP;
    peer_send(client, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(client, &h, &r), 0);
    if (r.type != MCS_MSG_JOB_ACCEPTED)
        fail_msg("submit: %s", r.type == MCS_MSG_ERROR ? r.u.error.text : "?");
    return r.u.job_ref.job_id;
}

static uint8_t job_state(struct peer *client, uint64_t id)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_STATUS;
    m.u.job_ref.job_id = id;
    peer_send(client, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_JOB_INFO);
    return r.u.job_info.state;
}

/* One WORK_REQUEST; returns 1 when a lease was rendered and merged, 0 on WORK_NONE. */
static int work_once(struct peer *w, int count_bias, uint16_t *error_code)
{
    struct mcs_msg m, r, res;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_WORK_REQUEST;
    m.u.work_request.want = 1;
    peer_send(w, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(w, &h, &r), 0);
    if (r.type == MCS_MSG_WORK_NONE)
        return 0;
    assert_int_equal(r.type, MCS_MSG_WORK_LEASE);
    build_result(&r.u.work_lease, &res, count_bias);
    mcs_msg_free(&r);
    peer_send(w, &res);
    mcs_msg_free(&res);
    assert_int_equal(peer_recv(w, &h, &r), 0);
    if (error_code) {
        *error_code = r.type == MCS_MSG_ERROR ? h.status : 0;
        mcs_msg_free(&r);
        return 1;
    }
    assert_int_equal(r.type, MCS_MSG_TILE_ACK);
    assert_int_equal(r.u.tile_ack.outcome, MCS_ACK_MERGED);
    return 1;
}

static void health_ok(struct peer *client)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_HEALTH;
    peer_send(client, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_HEALTH_REPLY);
    assert_non_null(memmem(r.u.json.json, r.u.json.len, "\"status\"", 8));
    peer_consume_json(client, &h);
}

/* ---- tests ------------------------------------------------------------------------------- */

static void test_job_end_to_end(void **state)
{
    (void)state;
    start_daemon();
    struct peer client, worker;
    peer_open(&client, connect_tcp(daemon_port), MCS_ROLE_CLIENT);
    peer_open(&worker, connect_unix(mcs_test_tmp_path("sock")), MCS_ROLE_WORKER);
    uint64_t id = submit(&client);
    uint32_t merged = 0;
    struct timespec nap = {0, POLL_SLEEP_US * 1000};
    for (double t = 0; t < JOB_DONE_S && job_state(&client, id) != MCS_JOB_DONE;) {
        if (work_once(&worker, 0, NULL)) {
            merged++;
        } else {
            nanosleep(&nap, NULL);
            t += POLL_SLEEP_US / 1e6;
        }
    }
    assert_int_equal(job_state(&client, id), MCS_JOB_DONE);
    assert_int_equal(merged, 2 * (JOB_SIDE / 32) * (JOB_SIDE / 32)); /* 2 iterations × 4 tiles */
    char path[1024];
    const char *files[] = {"result.exr", "stats.exr", "convergence.csv"};
    for (int i = 0; i < 3; i++) {
        snprintf(path, sizeof path, "%s/jobs/%llu/%s", mcs_test_tmp_path("state"),
                 (unsigned long long)id, files[i]);
        assert_true(mcs_test_exists(path));
    }
    peer_close(&worker);
    peer_close(&client);
    stop_daemon();
}

static void test_malformed_input(void **state)
{
    (void)state;
    start_daemon();
    struct peer client, worker;
    peer_open(&client, connect_tcp(daemon_port), MCS_ROLE_CLIENT);
    struct mcs_proto_header h;
    struct mcs_msg r;

    /* bad magic: closed without an MCSP reply */
    int bad = connect_tcp(daemon_port);
    send_all(bad, "GET / HTTP/1.0\r\n\r\n", 18);
    char byte;
    assert_true(recv(bad, &byte, 1, 0) <= 0);
    close(bad);
    health_ok(&client);

    /* unknown type: typed ERROR, the connection stays usable */
    uint8_t frame[MCS_PROTO_HEADER_SIZE];
    struct mcs_proto_header uh = {MCS_PROTO_MAGIC, MCS_PROTO_VERSION, 999, 42, 0, 0, 0, 0};
    mcs_wire_header_store(frame, &uh);
    send_all(client.fd, frame, sizeof frame);
    assert_int_equal(peer_recv(&client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_ERROR);
    assert_int_equal(h.status, MCS_ERR_PROTO_TYPE);
    health_ok(&client);

    /* wrong state: a client may not ask for work */
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_WORK_REQUEST;
    m.u.work_request.want = 1;
    peer_send(&client, &m);
    assert_int_equal(peer_recv(&client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_ERROR);
    assert_int_equal(h.status, MCS_ERR_PROTO_STATE);

    /* counts that do not match the lease: typed ERROR, nothing merged */
    peer_open(&worker, connect_unix(mcs_test_tmp_path("sock")), MCS_ROLE_WORKER);
    submit(&client);
    uint16_t code = 0;
    assert_int_equal(work_once(&worker, 1, &code), 1);
    assert_int_equal(code, MCS_ERR_MISMATCH);
    health_ok(&client);
    peer_close(&worker);
    peer_close(&client);
    stop_daemon();
}

static uint32_t job_iterations(struct peer *client, uint64_t id)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_STATUS;
    m.u.job_ref.job_id = id;
    peer_send(client, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_JOB_INFO);
    return r.u.job_info.iteration;
}

/* Drive job id until it has finished `iterations` iterations (0: until done). */
static void drive(struct peer *client, struct peer *worker, uint64_t id, uint32_t iterations)
{
    struct timespec nap = {0, POLL_SLEEP_US * 1000};
    for (double t = 0; t < JOB_DONE_S; ) {
        if (iterations ? job_iterations(client, id) >= iterations
                       : job_state(client, id) == MCS_JOB_DONE)
            return;
        if (!work_once(worker, 0, NULL)) {
            nanosleep(&nap, NULL);
            t += POLL_SLEEP_US / 1e6;
        }
    }
    fail_msg("job %llu did not get there", (unsigned long long)id);
}

/* SIGKILL after iteration 1, restart: the job resumes from its checkpoint and its final
 * statistics EXR equals, byte for byte, that of an uninterrupted run. */
static void test_kill_and_resume(void **state)
{
    (void)state;
    struct peer client, worker;
    char dirs[2][512], a[1200], b[1200]; /* mcs_test_tmp_path's buffers rotate: copy */
    snprintf(dirs[0], sizeof dirs[0], "%s", mcs_test_tmp_path("state-a"));
    snprintf(dirs[1], sizeof dirs[1], "%s", mcs_test_tmp_path("state-b"));
    for (int run = 0; run < 2; run++) {
        start_daemon_in(dirs[run]);
        peer_open(&client, connect_tcp(daemon_port), MCS_ROLE_CLIENT);
        peer_open(&worker, connect_unix(mcs_test_tmp_path("sock")), MCS_ROLE_WORKER);
        uint64_t id = submit(&client);
        if (run == 1) {
            drive(&client, &worker, id, 1);
            peer_close(&worker);
            peer_close(&client);
            kill(daemon_pid, SIGKILL);
            mcs_test_wait(daemon_pid, DAEMON_START_S);
            start_daemon_in(dirs[run]);
            peer_open(&client, connect_tcp(daemon_port), MCS_ROLE_CLIENT);
            peer_open(&worker, connect_unix(mcs_test_tmp_path("sock")), MCS_ROLE_WORKER);
        }
        drive(&client, &worker, id, 0);
        snprintf(run ? b : a, sizeof a, "%s/jobs/%llu/stats.exr", dirs[run],
                 (unsigned long long)id);
        peer_close(&worker);
        peer_close(&client);
        stop_daemon();
    }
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

static void test_non_loopback_refused(void **state)
{
    (void)state;
    const char *args[] = {"--listen", "10.1.2.3:0", "--state-dir", mcs_test_tmp_path("state2"),
                          "--device", "cpu", NULL};
    const char *err = mcs_test_tmp_path("nl.err");
    int st = mcs_test_run_bin("mcstatd", args, NULL, NULL, err, DAEMON_START_S);
    mcs_test_assert_status(st, 2, "mcstatd --listen 10.1.2.3:0", NULL);
    char *text = mcs_test_read_file(err);
    assert_non_null(strstr(text, "loopback"));
    free(text);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_job_end_to_end),
        cmocka_unit_test(test_malformed_input),
        cmocka_unit_test(test_kill_and_resume),
        cmocka_unit_test(test_non_loopback_refused),
    };
    return mcs_test_run_in_tmpdir("daemon_loop", tests, sizeof tests / sizeof tests[0]);
}
