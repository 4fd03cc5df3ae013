/*
 * worker_conn: connect, handshake, send and receive MCSP frames (worker_conn.h).
 */
#define _POSIX_C_SOURCE 200809L
#include "worker_conn.h"

#include <errno.h>
#include <netdb.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>

#include "mcs_clock.h"

#define WORKER_CONN_READ_CHUNK 65536u /* bytes asked of one recv */
#define WORKER_CONN_PORT_MAX   65535u
#define WORKER_CONN_UNIX       "unix:"

/* ---- addresses ---------------------------------------------------------------------------- */

static mcs_result parse_port(const char *s, char out[WORKER_CONN_HOST_MAX], char err[MCS_ERR_LEN])
{
    char *end = NULL;
    errno = 0;
    unsigned long v = *s >= '0' && *s <= '9' ? strtoul(s, &end, 10) : 0;
    if (errno != 0 || !end || *end != '\0' || v == 0 || v > WORKER_CONN_PORT_MAX)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "port '%s' is not in 1..%u", s,
                        WORKER_CONN_PORT_MAX);
    snprintf(out, WORKER_CONN_HOST_MAX, "%lu", v);
    return MCS_OK;
}

mcs_result worker_addr_parse(const char *spec, struct worker_addr *out, char err[MCS_ERR_LEN])
{
    memset(out, 0, sizeof *out);
    if (!spec || !*spec)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "empty address");
    size_t ulen = strlen(WORKER_CONN_UNIX);
    if (strncmp(spec, WORKER_CONN_UNIX, ulen) == 0) {
        const char *path = spec + ulen;
        if (!*path || strlen(path) >= sizeof out->path)
            return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                            "Unix socket path '%s' is empty or longer than %zu bytes", path,
                            sizeof out->path - 1);
        out->is_unix = true;
        snprintf(out->path, sizeof out->path, "%s", path);
        return MCS_OK;
    }
    const char *colon = strrchr(spec, ':');
    if (!colon)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "'%s' is neither HOST:PORT nor unix:PATH", spec);
    const char *host = spec;
    size_t hlen = (size_t)(colon - spec);
    if (hlen >= 2 && host[0] == '[' && host[hlen - 1] == ']') { /* [IPv6]:PORT */
        host++;
        hlen -= 2;
    }
    if (hlen == 0 || hlen >= sizeof out->host)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "host of '%s' is empty or too long", spec);
    memcpy(out->host, host, hlen);
    out->host[hlen] = '\0';
    return parse_port(colon + 1, out->port, err);
}

/* ---- connect ------------------------------------------------------------------------------ */

static int connect_unix(const struct worker_addr *a, char err[MCS_ERR_LEN])
{
    int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        mcs_fail(err, MCS_ERR_IO, "socket: %s", strerror(errno));
        return -1;
    }
    struct sockaddr_un sa;
    memset(&sa, 0, sizeof sa);
    sa.sun_family = AF_UNIX;
    snprintf(sa.sun_path, sizeof sa.sun_path, "%s", a->path);
    if (connect(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        mcs_fail(err, MCS_ERR_IO, "connect unix:%s: %s", a->path, strerror(errno));
        close(fd);
        return -1;
    }
    return fd;
}

static int connect_tcp(const struct worker_addr *a, char err[MCS_ERR_LEN])
{
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    int gai = getaddrinfo(a->host, a->port, &hints, &res);
    if (gai != 0) {
        mcs_fail(err, MCS_ERR_IO, "%s:%s: %s", a->host, a->port, gai_strerror(gai));
        return -1;
    }
    int fd = -1;
    for (struct addrinfo *ai = res; ai && fd < 0; ai = ai->ai_next) {
        fd = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol);
        if (fd >= 0 && connect(fd, ai->ai_addr, ai->ai_addrlen) != 0) {
            mcs_fail(err, MCS_ERR_IO, "connect %s:%s: %s", a->host, a->port, strerror(errno));
            close(fd);
            fd = -1;
        }
    }
    freeaddrinfo(res);
    return fd;
}

/* ---- frames ------------------------------------------------------------------------------- */

static mcs_result send_all(int fd, const uint8_t *p, size_t n, char err[MCS_ERR_LEN])
{
    while (n > 0) {
        ssize_t k = send(fd, p, n, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return mcs_fail(err, MCS_ERR_IO, "send: %s", k < 0 ? strerror(errno) : "closed");
        p += k;
        n -= (size_t)k;
    }
    return MCS_OK;
}

mcs_result worker_conn_send(struct worker_conn *c, const struct mcs_msg *m, uint32_t *request_id,
                            char err[MCS_ERR_LEN])
{
    if (c->fd < 0)
        return mcs_fail(err, MCS_ERR_IO, "not connected");
    c->out.len = 0;
    uint32_t id = ++c->next_id;
    mcs_result rc = mcs_wire_encode(&c->out, id, 0, m, err);
    if (rc == MCS_OK)
        rc = send_all(c->fd, c->out.data, c->out.len, err);
    if (rc == MCS_OK && request_id)
        *request_id = id;
    return rc;
}

static void drain(int fd)
{
    char sink[64];
    while (read(fd, sink, sizeof sink) > 0) {
    }
}

mcs_result worker_conn_wait(struct worker_conn *c, int wake_fd, int timeout_ms, bool *woken,
                            char err[MCS_ERR_LEN])
{
    struct pollfd p[2] = {{.fd = c->fd, .events = POLLIN}, {.fd = wake_fd, .events = POLLIN}};
    *woken = false;
    int n = poll(p, wake_fd >= 0 ? 2 : 1, timeout_ms);
    if (n < 0)
        return errno == EINTR ? MCS_OK : mcs_fail(err, MCS_ERR_IO, "poll: %s", strerror(errno));
    if (wake_fd >= 0 && (p[1].revents & POLLIN)) {
        drain(wake_fd);
        *woken = true;
    }
    if (!(p[0].revents & (POLLIN | POLLHUP | POLLERR)))
        return MCS_OK;
    mcs_result rc = mcs_buf_reserve(&c->in, WORKER_CONN_READ_CHUNK);
    if (rc == MCS_ERR_TOO_BIG) /* a whole frame fits by construction; more is a broken peer */
        return mcs_fail(err, MCS_ERR_PROTO_OVERSIZE, "receive buffer full");
    if (rc != MCS_OK)
        return mcs_fail(err, rc, "receive buffer");
    ssize_t k = recv(c->fd, c->in.data + c->in.len, WORKER_CONN_READ_CHUNK, MSG_DONTWAIT);
    if (k < 0 && (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK))
        return MCS_OK;
    if (k <= 0)
        return mcs_fail(err, MCS_ERR_IO, "the daemon closed the connection%s%s",
                        k < 0 ? ": " : "", k < 0 ? strerror(errno) : "");
    c->in.len += (size_t)k;
    return MCS_OK;
}

mcs_result worker_conn_next(struct worker_conn *c, struct mcs_proto_header *h, struct mcs_msg *m,
                            bool *got, char err[MCS_ERR_LEN])
{
    size_t flen = 0;
    *got = false;
    memset(m, 0, sizeof *m);
    if (c->in.len == 0)
        return MCS_OK;
    mcs_result rc = mcs_wire_frame_scan(c->in.data, c->in.len, MCS_PROTO_MAX_PAYLOAD, h, &flen, err);
    if (rc != MCS_OK || flen == 0)
        return rc;
    if (h->type == MCS_MSG_HEALTH_REPLY || h->type == MCS_MSG_STATUS_REPLY ||
        h->type == MCS_MSG_RESULT_DATA)
        return mcs_fail(err, MCS_ERR_PROTO_STATE, "unexpected %s", mcs_wire_type_name(h->type));
    rc = mcs_wire_decode(h->type, c->in.data + MCS_PROTO_HEADER_SIZE, h->payload_len, m, err);
    mcs_buf_consume(&c->in, flen);
    *got = rc == MCS_OK;
    return rc;
}

/* ---- handshake ---------------------------------------------------------------------------- */

/* The next frame within timeout_ms; MCS_ERR_IO on timeout or close. */
static mcs_result recv_one(struct worker_conn *c, int timeout_ms, struct mcs_proto_header *h,
                           struct mcs_msg *m, char err[MCS_ERR_LEN])
{
    double deadline = mcs_clock_now_ms() + timeout_ms;
    for (;;) {
        bool got = false, woken = false;
        mcs_result rc = worker_conn_next(c, h, m, &got, err);
        if (rc != MCS_OK || got)
            return rc;
        double left = deadline - mcs_clock_now_ms();
        if (left <= 0)
            return mcs_fail(err, MCS_ERR_IO, "no reply within %d ms", timeout_ms);
        rc = worker_conn_wait(c, -1, (int)left + 1, &woken, err);
        if (rc != MCS_OK)
            return rc;
    }
}

static mcs_result handshake(struct worker_conn *c, uint32_t threads, const char *node,
                            int timeout_ms, char err[MCS_ERR_LEN])
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_HELLO;
    m.u.hello.version_min = m.u.hello.version_max = MCS_PROTO_VERSION;
    m.u.hello.role = MCS_ROLE_WORKER;
    m.u.hello.auth_method = MCS_AUTH_NONE;
    m.u.hello.capabilities = MCS_CAP_ZSTD | MCS_CAP_PREFETCH;
    m.u.hello.max_payload = MCS_PROTO_MAX_PAYLOAD;
    m.u.hello.threads = threads;
    snprintf(m.u.hello.node, sizeof m.u.hello.node, "%s", node);
    mcs_result rc = worker_conn_send(c, &m, NULL, err);
    struct mcs_proto_header h;
    if (rc == MCS_OK)
        rc = recv_one(c, timeout_ms, &h, &r, err);
    if (rc != MCS_OK)
        return rc;
    if (r.type == MCS_MSG_WELCOME) {
        c->heartbeat_ms = r.u.welcome.heartbeat_ms;
        c->max_payload = r.u.welcome.max_payload;
        c->session_id = r.u.welcome.session_id;
        c->capabilities = r.u.welcome.capabilities;
    } else if (r.type == MCS_MSG_ERROR || r.type == MCS_MSG_BYE) {
        rc = mcs_fail(err, r.u.error.code ? (mcs_result)r.u.error.code : MCS_ERR_PROTO_STATE,
                      "the daemon refused the handshake: %s", r.u.error.text);
    } else {
        rc = mcs_fail(err, MCS_ERR_PROTO_STATE, "%s instead of WELCOME",
                      mcs_wire_type_name(r.type));
    }
    mcs_msg_free(&r);
    return rc;
}

mcs_result worker_conn_open(struct worker_conn *c, const struct worker_addr *a, uint32_t threads,
                            const char *node, int timeout_ms, char err[MCS_ERR_LEN])
{
    memset(c, 0, sizeof *c);
    c->fd = a->is_unix ? connect_unix(a, err) : connect_tcp(a, err);
    if (c->fd < 0)
        return MCS_ERR_IO;
    mcs_buf_init(&c->in, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD + WORKER_CONN_READ_CHUNK);
    mcs_buf_init(&c->out, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MIN_PAYLOAD_LIMIT);
    mcs_result rc = handshake(c, threads, node, timeout_ms, err);
    if (rc != MCS_OK) {
        worker_conn_close(c);
        return rc;
    }
    uint32_t limit = c->max_payload < MCS_PROTO_MAX_PAYLOAD ? c->max_payload : MCS_PROTO_MAX_PAYLOAD;
    c->out.max = MCS_PROTO_HEADER_SIZE + (size_t)limit; /* never send what the daemon refuses */
    return MCS_OK;
}

void worker_conn_close(struct worker_conn *c)
{
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
    mcs_buf_fini(&c->in);
    mcs_buf_fini(&c->out);
}
