/*
 * server: listeners, connection I/O and timeouts on the daemon's libuv loop.
 */
#include "server.h"

#include <arpa/inet.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "ingest.h"
#include "mcs_log.h"
#include "scheduler.h"

#define SERVER_BACKLOG     1024  /* pending connections the kernel holds */
#define SERVER_READ_CHUNK  65536 /* bytes offered to one read */
#define SERVER_UNIX_MODE   0600  /* the Unix socket: the daemon's user only */
#define SERVER_HOST_MAX    64    /* bytes of the host part of HOST:PORT */
#define SERVER_PORT_MAX    65535
#define IPV4_NET_SHIFT     24  /* an IPv4 address's first octet */
#define IPV4_LOOPBACK_NET  127 /* 127.0.0.0/8 */

struct write_req {
    uv_write_t req;
    struct conn *c;
    struct mcs_buf buf; /* the frame being written (owned) */
};

void server_free(struct conn *c)
{
    mcs_buf_fini(&c->in);
    free(c);
}

static void on_close(uv_handle_t *h)
{
    struct conn *c = h->data;
    if (c->ingest_head)
        c->free_when_drained = true; /* its ingests still point at it */
    else
        server_free(c);
}

void server_close(struct conn *c)
{
    if (c->closed)
        return;
    struct mcstatd *d = c->d;
    c->closed = true;
    c->state = CONN_CLOSING;
    sched_release_conn(d, c);
    if (c->prev)
        c->prev->next = c->next;
    else
        d->conns = c->next;
    if (c->next)
        c->next->prev = c->prev;
    d->nconns--;
    uv_close(&c->h.handle, on_close);
}

void server_close_after_flush(struct conn *c)
{
    if (c->closed)
        return;
    c->state = CONN_CLOSING;
    if (c->reading) {
        uv_read_stop(&c->h.stream);
        c->reading = false;
    }
    if (c->queued == 0)
        server_close(c);
}

static void start_reading(struct conn *c);

static void on_write(uv_write_t *req, int status)
{
    struct write_req *w = (struct write_req *)req;
    struct conn *c = w->c;
    size_t cap = (size_t)c->d->cfg.write_queue_cap;
    c->queued -= w->buf.len;
    mcs_buf_fini(&w->buf);
    free(w);
    if (c->closed)
        return;
    if (status < 0) {
        server_close(c);
        return;
    }
    if (c->state == CONN_CLOSING) {
        if (c->queued == 0)
            server_close(c);
    } else if (!c->reading && !c->ingest_paused && c->queued < cap / 2) {
        start_reading(c); /* backpressure released */
    }
}

mcs_result server_send(struct conn *c, uint32_t request_id, uint16_t status,
                       const struct mcs_msg *m)
{
    if (c->closed)
        return MCS_ERR_IO;
    struct write_req *w = calloc(1, sizeof *w);
    if (!w) {
        server_close(c);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    char err[MCS_ERR_LEN];
    mcs_buf_init(&w->buf, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    mcs_result rc = mcs_wire_encode(&w->buf, request_id, status, m, err);
    if (rc != MCS_OK) {
        mcs_log_error("connection %llu: cannot encode %s: %s", (unsigned long long)c->id,
                      mcs_wire_type_name(m->type), err);
        mcs_buf_fini(&w->buf);
        free(w);
        server_close(c);
        return rc;
    }
    w->c = c;
    uv_buf_t b = uv_buf_init((char *)w->buf.data, (unsigned)w->buf.len);
    if (uv_write(&w->req, &c->h.stream, &b, 1, on_write) != 0) {
        mcs_buf_fini(&w->buf);
        free(w);
        server_close(c);
        return MCS_ERR_IO;
    }
    c->queued += w->buf.len;
    if (c->reading && c->queued > (size_t)c->d->cfg.write_queue_cap) {
        uv_read_stop(&c->h.stream); /* backpressure: the peer is not reading its replies */
        c->reading = false;
    }
    return MCS_OK;
}

void server_send_error(struct conn *c, uint32_t request_id, mcs_result code, const char *fmt, ...)
{
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_ERROR;
    m.u.error.code = (uint32_t)code;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m.u.error.text, sizeof m.u.error.text, fmt, ap);
    va_end(ap);
    server_send(c, request_id, (uint16_t)code, &m);
}

static void count_framing_error(struct mcstatd *d, mcs_result rc)
{
    switch (rc) {
    case MCS_ERR_PROTO_MAGIC: d->count.bad_magic++; break;
    case MCS_ERR_PROTO_VERSION: d->count.bad_version++; break;
    case MCS_ERR_PROTO_CHECKSUM: d->count.bad_checksum++; break;
    case MCS_ERR_PROTO_OVERSIZE: d->count.oversize++; break;
    default: d->count.bad_payload++; break;
    }
}

static void process_input(struct conn *c)
{
    struct mcstatd *d = c->d;
    while (!c->closed && c->state != CONN_CLOSING && c->in.len > 0) {
        struct mcs_proto_header h;
        size_t flen = 0;
        char err[MCS_ERR_LEN] = "";
        mcs_result rc = mcs_wire_frame_scan(c->in.data, c->in.len, (uint32_t)d->cfg.max_payload,
                                            &h, &flen, err);
        if (rc != MCS_OK) {
            count_framing_error(d, rc);
            mcs_log_warn("connection %llu: %s; closing", (unsigned long long)c->id, err);
            if (rc != MCS_ERR_PROTO_MAGIC) /* a peer that is not MCSP gets no MCSP reply */
                server_send_error(c, h.request_id, rc, "%s", err);
            server_close_after_flush(c);
            return;
        }
        if (flen == 0)
            return;
        if (ingest_must_wait(c, &h)) { /* replies keep request order: after the ingests */
            if (c->reading)
                uv_read_stop(&c->h.stream);
            c->reading = false;
            c->ingest_paused = true;
            return;
        }
        conn_dispatch(c, &h, c->in.data + MCS_PROTO_HEADER_SIZE);
        if (c->closed)
            return;
        mcs_buf_consume(&c->in, flen);
        c->partial_since_ms = mcstatd_now_ms(d);
    }
}

static void on_alloc(uv_handle_t *h, size_t suggested, uv_buf_t *buf)
{
    (void)suggested;
    struct conn *c = h->data;
    size_t room = c->in.max - c->in.len;
    size_t want = room < SERVER_READ_CHUNK ? room : SERVER_READ_CHUNK;
    if (want == 0 || mcs_buf_reserve(&c->in, want) != MCS_OK) {
        *buf = uv_buf_init(NULL, 0); /* libuv reports UV_ENOBUFS; the read closes */
        return;
    }
    *buf = uv_buf_init((char *)c->in.data + c->in.len, (unsigned)want);
}

static void on_read(uv_stream_t *s, ssize_t nread, const uv_buf_t *buf)
{
    (void)buf;
    struct conn *c = s->data;
    if (nread < 0) {
        if (c->in.len > 0)
            c->d->count.truncated++; /* the peer left mid-message */
        server_close(c);
        return;
    }
    if (nread == 0)
        return;
    double now = mcstatd_now_ms(c->d);
    if (c->in.len == 0)
        c->partial_since_ms = now;
    c->in.len += (size_t)nread;
    c->last_rx_ms = now;
    process_input(c);
}

static void start_reading(struct conn *c)
{
    if (uv_read_start(&c->h.stream, on_alloc, on_read) == 0)
        c->reading = true;
    else
        server_close(c);
}

void server_resume(struct conn *c)
{
    if (c->closed || !c->ingest_paused)
        return;
    c->ingest_paused = false;
    c->partial_since_ms = mcstatd_now_ms(c->d); /* the wait was ours, not a slow sender's */
    process_input(c);
    if (!c->closed && !c->ingest_paused && !c->reading && c->state != CONN_CLOSING &&
        c->queued < (size_t)c->d->cfg.write_queue_cap / 2)
        start_reading(c);
}

/* The TCP peer's address is a loopback one (the listener accepts only loopback today; a later
 * authenticated listener may not). */
static bool peer_is_loopback(const uv_tcp_t *t)
{
    struct sockaddr_storage ss;
    int len = sizeof ss;
    if (uv_tcp_getpeername(t, (struct sockaddr *)&ss, &len) != 0)
        return false;
    if (ss.ss_family == AF_INET) {
        const struct sockaddr_in *a = (const struct sockaddr_in *)&ss;
        return (ntohl(a->sin_addr.s_addr) >> IPV4_NET_SHIFT) == IPV4_LOOPBACK_NET;
    }
    if (ss.ss_family == AF_INET6)
        return IN6_IS_ADDR_LOOPBACK(&((const struct sockaddr_in6 *)&ss)->sin6_addr);
    return false;
}

static void on_connection(uv_stream_t *listener, int status)
{
    struct mcstatd *d = listener->data;
    if (status < 0)
        return;
    struct conn *c = calloc(1, sizeof *c);
    if (!c)
        return;
    int rc = listener == (uv_stream_t *)&d->tcp ? uv_tcp_init(d->loop, &c->h.tcp)
                                                : uv_pipe_init(d->loop, &c->h.pipe, 0);
    if (rc != 0) {
        free(c);
        return;
    }
    c->h.handle.data = c;
    c->d = d;
    c->id = ++d->count.connections_accepted;
    c->opened_ms = c->last_rx_ms = c->partial_since_ms = mcstatd_now_ms(d);
    mcs_buf_init(&c->in, MCS_PROTO_HEADER_SIZE + (size_t)d->cfg.max_payload);
    c->next = d->conns;
    if (d->conns)
        d->conns->prev = c;
    d->conns = c;
    d->nconns++;
    if (uv_accept(listener, &c->h.stream) != 0) {
        server_close(c);
        return;
    }
    c->local = listener != (uv_stream_t *)&d->tcp || peer_is_loopback(&c->h.tcp);
    if (d->nconns > (uint32_t)d->cfg.max_connections || d->stopping) {
        d->count.connections_refused++;
        d->count.connections_accepted--;
        server_send_error(c, 0, MCS_ERR_PROTO_BUSY, "at the limit of %lld connections",
                          (long long)d->cfg.max_connections);
        server_close_after_flush(c);
        return;
    }
    start_reading(c);
}

/* HOST:PORT with a loopback host (127.0.0.0/8, ::1, localhost); anything else is refused
 * until the protocol has authentication (DESIGN.md "Security by default"). */
static mcs_result parse_listen(const char *spec, struct sockaddr_storage *ss, char err[MCS_ERR_LEN])
{
    char host[SERVER_HOST_MAX];
    const char *colon = strrchr(spec, ':');
    if (!colon || colon == spec || (size_t)(colon - spec) >= sizeof host)
        return mcs_fail(err, MCS_ERR_CONFIG, "listen '%s': expected HOST:PORT", spec);
    memcpy(host, spec, (size_t)(colon - spec));
    host[colon - spec] = '\0';
    char *end = NULL;
    long port = strtol(colon + 1, &end, 10);
    if (!*(colon + 1) || *end || port < 0 || port > SERVER_PORT_MAX)
        return mcs_fail(err, MCS_ERR_CONFIG, "listen '%s': bad port", spec);
    if (strcmp(host, "localhost") == 0)
        memcpy(host, "127.0.0.1", sizeof "127.0.0.1");
    if (host[0] == '[') { /* [::1] */
        size_t n = strlen(host);
        if (n < 2 || host[n - 1] != ']')
            return mcs_fail(err, MCS_ERR_CONFIG, "listen '%s': bad IPv6 address", spec);
        memmove(host, host + 1, n - 2);
        host[n - 2] = '\0';
    }
    struct sockaddr_in *in4 = (struct sockaddr_in *)ss;
    struct sockaddr_in6 *in6 = (struct sockaddr_in6 *)ss;
    if (uv_ip4_addr(host, (int)port, in4) == 0) {
        if ((ntohl(in4->sin_addr.s_addr) >> IPV4_NET_SHIFT) != IPV4_LOOPBACK_NET)
            return mcs_fail(err, MCS_ERR_CONFIG,
                            "listen '%s': only loopback addresses are allowed until "
                            "authentication exists", spec);
        return MCS_OK;
    }
    if (uv_ip6_addr(host, (int)port, in6) == 0) {
        if (!IN6_IS_ADDR_LOOPBACK(&in6->sin6_addr))
            return mcs_fail(err, MCS_ERR_CONFIG,
                            "listen '%s': only loopback addresses are allowed until "
                            "authentication exists", spec);
        return MCS_OK;
    }
    return mcs_fail(err, MCS_ERR_CONFIG, "listen '%s': '%s' is not an IP address", spec, host);
}

static mcs_result listen_tcp(struct mcstatd *d, char err[MCS_ERR_LEN])
{
    struct sockaddr_storage ss;
    memset(&ss, 0, sizeof ss);
    mcs_result rc = parse_listen(d->cfg.listen, &ss, err);
    if (rc != MCS_OK)
        return rc;
    uv_tcp_init(d->loop, &d->tcp);
    d->tcp.data = d;
    d->tcp_open = true;
    int uvrc = uv_tcp_bind(&d->tcp, (const struct sockaddr *)&ss, 0);
    if (uvrc == 0)
        uvrc = uv_listen((uv_stream_t *)&d->tcp, SERVER_BACKLOG, on_connection);
    if (uvrc != 0)
        return mcs_fail(err, MCS_ERR_IO, "listen %s: %s", d->cfg.listen, uv_strerror(uvrc));
    struct sockaddr_storage bound;
    int len = sizeof bound;
    uv_tcp_getsockname(&d->tcp, (struct sockaddr *)&bound, &len);
    d->bound_port = ntohs(bound.ss_family == AF_INET6 ? ((struct sockaddr_in6 *)&bound)->sin6_port
                                                      : ((struct sockaddr_in *)&bound)->sin_port);
    return MCS_OK;
}

static mcs_result listen_unix(struct mcstatd *d, char err[MCS_ERR_LEN])
{
    const char *path = d->cfg.unix_socket;
    uv_pipe_init(d->loop, &d->unix_listener, 0);
    d->unix_listener.data = d;
    d->unix_open = true;
    unlink(path); /* a stale socket of an earlier run */
    mode_t old = umask(0177); /* created 0600: no window where others could connect */
    int uvrc = uv_pipe_bind(&d->unix_listener, path);
    umask(old);
    if (uvrc == 0)
        uvrc = chmod(path, SERVER_UNIX_MODE) == 0 ? 0 : UV_EPERM;
    if (uvrc == 0)
        uvrc = uv_listen((uv_stream_t *)&d->unix_listener, SERVER_BACKLOG, on_connection);
    if (uvrc != 0)
        return mcs_fail(err, MCS_ERR_IO, "unix socket %s: %s", path, uv_strerror(uvrc));
    return MCS_OK;
}

mcs_result server_listen(struct mcstatd *d, char err[MCS_ERR_LEN])
{
    mcs_result rc = MCS_OK;
    if (d->cfg.listen[0])
        rc = listen_tcp(d, err);
    if (rc == MCS_OK && d->cfg.unix_socket[0])
        rc = listen_unix(d, err);
    if (rc == MCS_OK && !d->cfg.listen[0] && !d->cfg.unix_socket[0])
        rc = mcs_fail(err, MCS_ERR_CONFIG, "neither listen nor unix_socket is set");
    return rc;
}

void server_stop_listening(struct mcstatd *d)
{
    if (d->tcp_open && !uv_is_closing((uv_handle_t *)&d->tcp))
        uv_close((uv_handle_t *)&d->tcp, NULL);
    if (d->unix_open && !uv_is_closing((uv_handle_t *)&d->unix_listener)) {
        uv_close((uv_handle_t *)&d->unix_listener, NULL);
        unlink(d->cfg.unix_socket);
    }
}

void server_sweep(struct mcstatd *d, double now_ms)
{
    struct conn *c = d->conns;
    while (c) {
        struct conn *next = c->next;
        if (c->state == CONN_HANDSHAKE &&
            now_ms - c->opened_ms > (double)d->cfg.handshake_timeout_ms) {
            d->count.handshake_timeouts++;
            server_send_error(c, 0, MCS_ERR_PROTO_STATE, "no HELLO within %lld ms",
                              (long long)d->cfg.handshake_timeout_ms);
            server_close_after_flush(c);
        } else if (c->in.len > 0 && !c->ingest_paused && /* paused: whole frames wait */
                   now_ms - c->partial_since_ms > (double)d->cfg.handshake_timeout_ms) {
            d->count.truncated++; /* a slow sender holds a buffer: a message must arrive whole */
            server_send_error(c, 0, MCS_ERR_PROTO_TRUNCATED, "message incomplete after %lld ms",
                              (long long)d->cfg.handshake_timeout_ms);
            server_close_after_flush(c);
        } else if (now_ms - c->last_rx_ms > (double)d->cfg.idle_timeout_ms) {
            d->count.idle_timeouts++; /* half-open or silent */
            server_close(c);
        }
        c = next;
    }
}
