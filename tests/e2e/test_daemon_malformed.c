/*
 * test_daemon_malformed: mcstatd under malformed and hostile input. Each case gets its typed
 * ERROR or a close, is counted in STATUS, and another client keeps being served meanwhile:
 * bad version, bad checksum, oversize length, truncated header and payload; tile results with
 * a NaN, a negative second moment, a tile outside the frame, a duplicate of a merged tile and
 * one for an expired lease; LEASE_RELEASE of another worker's lease and of an unknown one (each
 * refused, nothing changed) and of the sender's own (its tile goes to the next asker); a slow sender (one byte per second), a half-open connection, and
 * 1,000 connections opened at once against a configured maximum (the rest get BUSY).
 */
#include "test_daemon_peer.h"

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <sys/resource.h>

#define SIDE            64 /* film side (4 tiles of 32) */
#define SPP             8
#define PING_PAYLOAD    8     /* bytes of a PING payload (its nonce) */
#define FLOOD           1000  /* connections opened at once */
#define FLOOD_MAX       100   /* the daemon's max_connections in that test */
#define FLOOD_FDS_SPARE 64    /* descriptors besides the flood */
#define FLOOD_WAIT_MS   15000 /* every refused connection is answered within this */
#define FLOOD_POLL_MS   200
#define SLOW_BYTE_MS    1000 /* the slow sender's pace */
#define SLOW_MAX_BYTES  8    /* it is closed long before a header is complete */
#define HALF_POLL_MS    500
#define HALF_WAIT_MS    10000
#define EXPIRE_WAIT_US  600000 /* past the 200 ms lease timeout and a few sweeps */
#define UNKNOWN_LEASE   999999 /* never granted in a test */
#define GONE_PINGS      4096   /* pipelined PINGs of a peer that leaves without reading */
#define GONE_ROUNDS     8
#define PING_FRAME_MAX  64

static struct peer_daemon dmn;

static void start(const char *const *extra)
{
    peer_daemon_start(&dmn, mcs_test_tmp_path("state"), extra);
}

/* A fresh connection past HELLO (worker role). */
static void fresh(struct peer *p)
{
    peer_open(p, peer_connect_tcp(dmn.port), MCS_ROLE_WORKER);
}

/* A PING frame with a valid checksum. */
static size_t ping_frame(uint8_t *buf, size_t cap)
{
    struct peer scratch;
    peer_attach(&scratch, -1);
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_PING;
    m.u.ping.nonce = 0x1234;
    peer_encode(&scratch, &m, &scratch.in);
    assert_true(scratch.in.len <= cap);
    size_t n = scratch.in.len;
    memcpy(buf, scratch.in.data, n);
    mcs_buf_fini(&scratch.in);
    return n;
}

/* Send raw bytes on a fresh HELLOed connection; expect ERROR code (0: none) and a close. */
static void expect_fatal(const uint8_t *bytes, size_t n, uint16_t code)
{
    struct peer p;
    fresh(&p);
    peer_send_all(p.fd, bytes, n);
    if (code)
        peer_expect_error(&p, code);
    assert_true(peer_closed_by_daemon(&p));
    peer_close(&p);
}

/* Send raw bytes on a fresh connection and close it mid-message. */
static void send_and_leave(const uint8_t *bytes, size_t n, struct peer *client,
                           uint64_t truncated_before)
{
    struct peer p;
    fresh(&p);
    peer_send_all(p.fd, bytes, n);
    peer_close(&p);
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; t < PEER_DAEMON_START_S; t += PEER_POLL_US / 1e6) {
        if (peer_counter(client, "truncated") > truncated_before)
            return;
        nanosleep(&nap, NULL);
    }
    fail_msg("a connection closed mid-message was not counted");
}

static void test_framing_errors(void **state)
{
    (void)state;
    start(NULL);
    struct peer client;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    uint8_t frame[MCS_PROTO_HEADER_SIZE + 64];
    size_t n = ping_frame(frame, sizeof frame);
    assert_int_equal(n, MCS_PROTO_HEADER_SIZE + PING_PAYLOAD);
    struct mcs_proto_header h;
    mcs_wire_header_load(frame, &h);

    uint8_t bad[sizeof frame];
    memcpy(bad, frame, n);
    struct mcs_proto_header bh = h;
    bh.version = MCS_PROTO_VERSION + 1;
    mcs_wire_header_store(bad, &bh);
    expect_fatal(bad, n, MCS_ERR_PROTO_VERSION);
    peer_health_ok(&client);

    memcpy(bad, frame, n);
    bad[MCS_PROTO_HEADER_SIZE] ^= 1; /* the payload no longer matches its checksum */
    expect_fatal(bad, n, MCS_ERR_PROTO_CHECKSUM);
    peer_health_ok(&client);

    bh = h;
    bh.payload_len = MCS_PROTO_MAX_PAYLOAD + 1;
    mcs_wire_header_store(bad, &bh);
    expect_fatal(bad, MCS_PROTO_HEADER_SIZE, MCS_ERR_PROTO_OVERSIZE);
    peer_health_ok(&client);

    uint64_t truncated = peer_counter(&client, "truncated");
    send_and_leave(frame, MCS_PROTO_HEADER_SIZE / 2, &client, truncated); /* header cut */
    send_and_leave(frame, n - 1, &client, truncated + 1);                 /* payload cut */
    assert_int_equal(peer_counter(&client, "truncated"), truncated + 2);
    assert_int_equal(peer_counter(&client, "bad_version"), 1);
    assert_int_equal(peer_counter(&client, "bad_checksum"), 1);
    assert_int_equal(peer_counter(&client, "oversize"), 1);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

/* Send a tampered result for lease l; expect ERROR code. */
static void send_tampered(struct peer *w, const struct mcs_msg_work_lease *l, uint16_t code,
                          void (*tamper)(struct mcs_msg_tile_result *))
{
    struct mcs_msg res;
    peer_build_result(l, &res, 0);
    tamper(&res.u.tile_result);
    peer_send(w, &res);
    mcs_msg_free(&res);
    peer_expect_error(w, code);
}

static void put_nan(struct mcs_msg_tile_result *r)
{
    r->stats.acc[r->stats.layout.plane[0][MCS_STAT_MEAN]] = NAN;
}

static void put_negative_m2(struct mcs_msg_tile_result *r)
{
    r->stats.acc[r->stats.layout.plane[0][MCS_STAT_M2]] = -1.0;
}

static void move_outside(struct mcs_msg_tile_result *r)
{
    r->tile.x = SIDE; /* past the right edge of the frame */
}

/* state: the decode_on_pool setting (tile results on the thread pool or on the loop). */
static void test_bad_results(void **state)
{
    const char *mode = *state;
    const char *const sets[] = {"tile_size=32", mode, NULL};
    peer_daemon_start(&dmn, mcs_test_tmp_path(mode), sets); /* no job of another test */
    struct peer client, a, b;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    fresh(&a);
    fresh(&b);
    peer_submit(&client, "mcl", SIDE, SPP);
    struct mcs_msg l1, l2;
    assert_int_equal(peer_lease(&a, &l1), 1);
    send_tampered(&a, &l1.u.work_lease, MCS_ERR_NONFINITE, put_nan);
    peer_health_ok(&client);
    send_tampered(&a, &l1.u.work_lease, MCS_ERR_INVALID_ARGUMENT, put_negative_m2);
    send_tampered(&a, &l1.u.work_lease, MCS_ERR_MISMATCH, move_outside);
    peer_health_ok(&client);
    assert_int_equal(peer_counter(&client, "invalid_results"), 3);

    /* duplicate: b holds a second lease of a's tile; a's result wins, b's is dropped */
    for (int i = 1; i < SIDE / 32 * (SIDE / 32); i++) {
        assert_int_equal(peer_lease(&a, &l2), 1); /* the rest of the queue */
        mcs_msg_free(&l2);
    }
    assert_int_equal(peer_lease(&b, &l2), 1);
    assert_int_equal(peer_counter(&client, "leases_duplicated"), 1);
    assert_memory_equal(&l2.u.work_lease.tile, &l1.u.work_lease.tile, sizeof l1.u.work_lease.tile);
    peer_return(&a, &l1.u.work_lease, MCS_ACK_MERGED);
    peer_return(&b, &l2.u.work_lease, MCS_ACK_DUPLICATE);
    assert_int_equal(peer_counter(&client, "duplicate_results"), 1);
    /* the same lease again: it ended with its result */
    peer_return(&a, &l1.u.work_lease, MCS_ACK_STALE);
    assert_int_equal(peer_counter(&client, "stale_leases"), 1);
    assert_int_equal(peer_counter(&client, "results_accepted"), 1);
    mcs_msg_free(&l1);
    mcs_msg_free(&l2);
    peer_close(&a);
    peer_close(&b);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

static void test_expired_lease(void **state)
{
    (void)state;
    const char *const sets[] = {"lease_timeout_ms=200", "sweep_interval_ms=20", NULL};
    start(sets);
    struct peer client, w;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    fresh(&w);
    peer_submit(&client, "mcl", SIDE, SPP);
    struct mcs_msg l;
    assert_int_equal(peer_lease(&w, &l), 1);
    usleep(EXPIRE_WAIT_US);
    peer_health_ok(&client);
    assert_true(peer_counter(&client, "leases_expired") >= 1);
    peer_return(&w, &l.u.work_lease, MCS_ACK_STALE);
    assert_int_equal(peer_counter(&client, "stale_leases"), 1);
    assert_int_equal(peer_counter(&client, "results_accepted"), 0);
    mcs_msg_free(&l);
    peer_close(&w);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

/* LEASE_RELEASE of (job, lease) from p; the reply's header status (0: LEASE_RELEASED). */
static uint16_t release(struct peer *p, uint64_t job, uint64_t lease)
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_LEASE_RELEASE;
    m.u.lease_release = (struct mcs_msg_lease_release){job, lease};
    peer_send(p, &m);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(p, &h, &r), 0);
    if (h.status == 0) {
        assert_int_equal(r.type, MCS_MSG_LEASE_RELEASED);
        assert_int_equal(r.u.lease_release.lease_id, lease);
    } else {
        assert_int_equal(r.type, MCS_MSG_ERROR);
    }
    mcs_msg_free(&r);
    return h.status;
}

static void test_lease_release(void **state)
{
    (void)state;
    const char *const sets[] = {"max_duplicates=0", NULL}; /* only a release frees the tile */
    peer_daemon_start(&dmn, mcs_test_tmp_path("state-release"), sets); /* no earlier job */
    struct peer client, a, b;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    fresh(&a);
    fresh(&b);
    uint64_t job = peer_submit(&client, "mcl", SIDE, SPP);
    struct mcs_msg held, again;
    assert_int_equal(peer_lease(&a, &held), 1); /* the whole 64² frame is one tile */
    uint64_t lease = held.u.work_lease.lease_id;
    assert_int_equal(release(&b, job, lease), MCS_ERR_PROTO_STATE); /* not b's */
    assert_int_equal(release(&a, job + 1, lease), MCS_ERR_PROTO_STATE); /* not that job's */
    assert_int_equal(release(&a, job, UNKNOWN_LEASE), MCS_ERR_NOT_FOUND);
    assert_int_equal(peer_lease(&b, &again), 0); /* nothing changed: still a's */
    assert_int_equal(peer_counter(&client, "leases_released"), 0);
    assert_int_equal(release(&a, job, lease), 0);
    assert_int_equal(peer_counter(&client, "leases_released"), 1);
    assert_int_equal(release(&a, job, lease), MCS_ERR_NOT_FOUND); /* it has ended */
    assert_int_equal(peer_lease(&b, &again), 1); /* at once, no lease timeout */
    assert_memory_equal(&again.u.work_lease.tile, &held.u.work_lease.tile,
                        sizeof held.u.work_lease.tile);
    peer_return(&b, &again.u.work_lease, MCS_ACK_MERGED);
    peer_return(&a, &held.u.work_lease, MCS_ACK_STALE);
    mcs_msg_free(&held);
    mcs_msg_free(&again);
    peer_close(&a);
    peer_close(&b);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

/* Peers that pipeline requests and close without reading the replies: the daemon's writes to
 * them fail (EPIPE), which must close those connections, not kill the daemon (SIGPIPE), as
 * several workers saying BYE at once could. */
static void test_peers_gone_mid_reply(void **state)
{
    (void)state;
    start(NULL);
    uint8_t one[PING_FRAME_MAX];
    size_t n = ping_frame(one, sizeof one);
    uint8_t *burst = malloc(n * GONE_PINGS);
    assert_non_null(burst);
    for (size_t i = 0; i < GONE_PINGS; i++)
        memcpy(burst + i * n, one, n);
    for (int r = 0; r < GONE_ROUNDS; r++) {
        struct peer p;
        fresh(&p);
        peer_send_all(p.fd, burst, n * GONE_PINGS);
        peer_close(&p);
    }
    free(burst);
    struct peer client;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_health_ok(&client);
    peer_close(&client);
    peer_daemon_stop(&dmn); /* exits 0: it was not killed */
}

/* Wait up to ms for fd to become readable; true when it did. */
static bool readable(int fd, int ms)
{
    struct pollfd pf = {.fd = fd, .events = POLLIN};
    return poll(&pf, 1, ms) > 0;
}

static void test_slow_and_half_open(void **state)
{
    (void)state;
    const char *const sets[] = {"handshake_timeout_ms=1500", "idle_timeout_ms=2500",
                                "sweep_interval_ms=50", NULL};
    start(sets);
    struct peer client, slow, half;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    fresh(&slow);
    fresh(&half);
    uint8_t frame[MCS_PROTO_HEADER_SIZE + 64];
    ping_frame(frame, sizeof frame);
    size_t sent = 0;
    while (sent < SLOW_MAX_BYTES && !readable(slow.fd, 0)) {
        peer_send_all(slow.fd, frame + sent++, 1);
        peer_health_ok(&client); /* served while the slow sender trickles */
        readable(slow.fd, SLOW_BYTE_MS);
    }
    assert_true(sent < SLOW_MAX_BYTES);
    peer_expect_error(&slow, MCS_ERR_PROTO_TRUNCATED);
    assert_true(peer_closed_by_daemon(&slow));
    peer_close(&slow);

    /* half-open: past HELLO, then silence (a vanished peer looks the same to the daemon) */
    int waited = 0;
    for (; waited < HALF_WAIT_MS && !readable(half.fd, HALF_POLL_MS); waited += HALF_POLL_MS)
        peer_health_ok(&client);
    assert_true(waited < HALF_WAIT_MS);
    assert_true(peer_closed_by_daemon(&half));
    peer_close(&half);
    assert_int_equal(peer_counter(&client, "truncated"), 1);
    assert_int_equal(peer_counter(&client, "idle_timeouts"), 1);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

/* Read an ERROR frame from fd (non-blocking); its status, or 0 when none is complete. */
static uint16_t read_error(int fd)
{
    uint8_t buf[MCS_PROTO_HEADER_SIZE]; /* the header carries the code */
    ssize_t k = recv(fd, buf, sizeof buf, MSG_DONTWAIT | MSG_PEEK);
    if (k < MCS_PROTO_HEADER_SIZE)
        return 0;
    struct mcs_proto_header h;
    mcs_wire_header_load(buf, &h);
    return h.type == MCS_MSG_ERROR ? h.status : 0;
}

static void test_connection_flood(void **state)
{
    (void)state;
    char max[64];
    snprintf(max, sizeof max, "max_connections=%d", FLOOD_MAX);
    const char *const sets[] = {max, NULL};
    start(sets);
    struct peer client;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    int *fds = calloc(FLOOD, sizeof *fds);
    bool *busy = calloc(FLOOD, sizeof *busy);
    assert_non_null(fds);
    assert_non_null(busy);
    for (int i = 0; i < FLOOD; i++)
        fds[i] = peer_connect_tcp(dmn.port);
    int nbusy = 0, want = FLOOD - (FLOOD_MAX - 1); /* the client holds one place */
    for (int t = 0; t < FLOOD_WAIT_MS && nbusy < want; t += FLOOD_POLL_MS) {
        for (int i = 0; i < FLOOD; i++)
            if (!busy[i] && read_error(fds[i]) == MCS_ERR_PROTO_BUSY) {
                busy[i] = true;
                nbusy++;
            }
        if (nbusy < want)
            usleep(FLOOD_POLL_MS * 1000);
    }
    assert_int_equal(nbusy, want);
    peer_health_ok(&client);
    assert_int_equal(peer_counter(&client, "connections_refused"), (uint64_t)want);
    /* the accepted ones still handshake */
    for (int i = 0; i < FLOOD; i++)
        if (!busy[i]) {
            struct peer p;
            peer_attach(&p, fds[i]);
            peer_hello(&p, MCS_ROLE_WORKER);
            mcs_buf_fini(&p.in);
            break;
        }
    for (int i = 0; i < FLOOD; i++)
        close(fds[i]);
    free(fds);
    free(busy);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

int main(void)
{
    struct rlimit rl;
    if (getrlimit(RLIMIT_NOFILE, &rl) != 0 || rl.rlim_max < FLOOD + FLOOD_FDS_SPARE) {
        printf("SKIPPED: test_daemon_malformed needs %d descriptors\n", FLOOD + FLOOD_FDS_SPARE);
        return 77;
    }
    if (rl.rlim_cur < FLOOD + FLOOD_FDS_SPARE) {
        rl.rlim_cur = FLOOD + FLOOD_FDS_SPARE;
        setrlimit(RLIMIT_NOFILE, &rl);
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_framing_errors),
        cmocka_unit_test_prestate(test_bad_results, (void *)"decode_on_pool=1"),
        cmocka_unit_test_prestate(test_bad_results, (void *)"decode_on_pool=0"),
        cmocka_unit_test(test_expired_lease),    cmocka_unit_test(test_slow_and_half_open),
        cmocka_unit_test(test_connection_flood), cmocka_unit_test(test_lease_release),
        cmocka_unit_test(test_peers_gone_mid_reply),
    };
    return mcs_test_run_in_tmpdir("daemon_malformed", tests, sizeof tests / sizeof tests[0]);
}
