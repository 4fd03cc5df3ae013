/*
 * cli_conn: connecting to mcstatd, the handshake, and one request/reply at a time.
 *
 * The socket is blocking with receive and send timeouts (SO_RCVTIMEO/SO_SNDTIMEO), so no
 * wait is unbounded. Replies are framed by mcs_wire_frame_scan straight from the receive
 * buffer; a JSON or RESULT_DATA reply stays in the buffer (the decoded message points into
 * it) until the next request consumes it.
 */
#include "cli_conn.h"

#include <errno.h>
#include <netdb.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#define CONN_UNIX_PREFIX "unix:"
#define CONN_READ_CHUNK  65536 /* bytes asked of one recv */
#define CONN_PORT_MAX    16    /* bytes of a port string, NUL included */
/* One maximal frame plus the bytes of one read beyond it. */
#define CONN_IN_CAP (MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD + CONN_READ_CHUNK)

const char *cli_conn_default(const char *given)
{
    if (given)
        return given;
    const char *env = getenv(CLI_CONN_ENV);
    return env && env[0] ? env : CLI_CONN_DEFAULT_ADDR;
}

static void set_timeouts(int fd)
{
    const struct timeval tv = {CLI_CONN_TIMEOUT_S, 0};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
}

static mcs_result connect_unix(struct cli_conn *c, const char *path, char err[MCS_ERR_LEN])
{
    struct sockaddr_un a;
    memset(&a, 0, sizeof a);
    a.sun_family = AF_UNIX;
    const size_t n = strlen(path);
    if (n == 0 || n >= sizeof a.sun_path)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "bad Unix socket path in '%s' (1 to %zu "
                        "bytes)",
                        c->addr, sizeof a.sun_path - 1);
    memcpy(a.sun_path, path, n + 1);
    c->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (c->fd < 0 || connect(c->fd, (struct sockaddr *)&a, sizeof a) != 0)
        return mcs_fail(err, MCS_ERR_IO, "cannot connect to %s: %s", c->addr, strerror(errno));
    return MCS_OK;
}

/* Split "HOST:PORT" or "[V6]:PORT" into host and port (both NUL-terminated copies). */
static mcs_result split_host_port(const char *addr, char *host, size_t host_size, char *port,
                                  char err[MCS_ERR_LEN])
{
    const char *colon = strrchr(addr, ':');
    const char *h = addr;
    size_t hlen = colon ? (size_t)(colon - addr) : 0;
    if (hlen >= 2 && h[0] == '[' && h[hlen - 1] == ']') {
        h++;
        hlen -= 2;
    }
    const size_t plen = colon ? strlen(colon + 1) : 0;
    if (!colon || hlen == 0 || hlen >= host_size || plen == 0 || plen >= CONN_PORT_MAX ||
        strspn(colon + 1, "0123456789") != plen)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "bad address '%s' (want HOST:PORT or unix:PATH)", addr);
    memcpy(host, h, hlen);
    host[hlen] = '\0';
    memcpy(port, colon + 1, plen + 1);
    return MCS_OK;
}

static mcs_result connect_tcp(struct cli_conn *c, char err[MCS_ERR_LEN])
{
    char host[CLI_CONN_ADDR_MAX], port[CONN_PORT_MAX];
    mcs_result rc = split_host_port(c->addr, host, sizeof host, port, err);
    if (rc != MCS_OK)
        return rc;
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    const int gai = getaddrinfo(host, port, &hints, &res);
    if (gai != 0)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "cannot resolve '%s': %s", c->addr,
                        gai_strerror(gai));
    int saved = 0;
    for (const struct addrinfo *ai = res; ai && c->fd < 0; ai = ai->ai_next) {
        c->fd = socket(ai->ai_family, ai->ai_socktype | SOCK_CLOEXEC, ai->ai_protocol);
        if (c->fd >= 0 && connect(c->fd, ai->ai_addr, ai->ai_addrlen) != 0) {
            saved = errno;
            close(c->fd);
            c->fd = -1;
        }
    }
    freeaddrinfo(res);
    if (c->fd < 0)
        return mcs_fail(err, MCS_ERR_IO, "cannot connect to %s: %s", c->addr,
                        strerror(saved ? saved : errno));
    return MCS_OK;
}

static mcs_result send_msg(struct cli_conn *c, const struct mcs_msg *m, uint32_t id,
                           char err[MCS_ERR_LEN])
{
    struct mcs_buf out;
    mcs_buf_init(&out, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD);
    mcs_result rc = mcs_wire_encode(&out, id, 0, m, err);
    for (size_t done = 0; rc == MCS_OK && done < out.len;) {
        const ssize_t k = send(c->fd, out.data + done, out.len - done, MSG_NOSIGNAL);
        if (k <= 0)
            rc = mcs_fail(err, MCS_ERR_IO, "cannot send to %s: %s", c->addr,
                          errno == EINTR ? "interrupted" : strerror(errno));
        else
            done += (size_t)k;
    }
    mcs_buf_fini(&out);
    return rc;
}

/* The next whole frame: its header in *h, its length in *flen (still in c->in). */
static mcs_result recv_frame(struct cli_conn *c, struct mcs_proto_header *h, size_t *flen,
                             char err[MCS_ERR_LEN])
{
    for (;;) {
        mcs_result rc =
            mcs_wire_frame_scan(c->in.data, c->in.len, MCS_PROTO_MAX_PAYLOAD, h, flen, err);
        if (rc != MCS_OK || *flen > 0)
            return rc;
        rc = mcs_buf_reserve(&c->in, CONN_READ_CHUNK);
        if (rc != MCS_OK)
            return mcs_fail(err, rc, "reply from %s too large", c->addr);
        const ssize_t k = recv(c->fd, c->in.data + c->in.len, CONN_READ_CHUNK, 0);
        if (k == 0)
            return mcs_fail(err, MCS_ERR_IO, "%s closed the connection", c->addr);
        if (k < 0)
            return mcs_fail(err, MCS_ERR_IO, "no reply from %s: %s", c->addr,
                            errno == EINTR                            ? "interrupted"
                            : errno == EAGAIN || errno == EWOULDBLOCK ? "timed out"
                                                                      : strerror(errno));
        c->in.len += (size_t)k;
    }
}

/* Answer a PING of the daemon (between our requests) with its PONG. */
static mcs_result answer_ping(struct cli_conn *c, const struct mcs_msg *ping, uint32_t rid,
                              char err[MCS_ERR_LEN])
{
    struct mcs_msg pong;
    memset(&pong, 0, sizeof pong);
    pong.type = MCS_MSG_PONG;
    pong.u.ping.nonce = ping->u.ping.nonce;
    return send_msg(c, &pong, rid, err);
}

/* What a reply that is not the one wanted means. */
static mcs_result unexpected(struct cli_conn *c, const struct mcs_proto_header *h,
                             const struct mcs_msg *m, char err[MCS_ERR_LEN])
{
    if (m->type == MCS_MSG_ERROR)
        return mcs_fail(err, h->status ? (mcs_result)h->status : MCS_ERR_INTERNAL, "%s",
                        m->u.error.text[0] ? m->u.error.text : mcs_strerror(h->status));
    if (m->type == MCS_MSG_BYE)
        return mcs_fail(err, MCS_ERR_IO, "%s said goodbye: %s", c->addr, m->u.error.text);
    return mcs_fail(err, MCS_ERR_PROTO_MALFORMED, "unexpected %s from %s",
                    mcs_wire_type_name(m->type), c->addr);
}

mcs_result cli_conn_request(struct cli_conn *c, const struct mcs_msg *req, uint16_t want,
                            struct mcs_msg *reply, char err[MCS_ERR_LEN])
{
    memset(reply, 0, sizeof *reply);
    mcs_buf_consume(&c->in, c->pending);
    c->pending = 0;
    const uint32_t id = c->next_id++;
    mcs_result rc = send_msg(c, req, id, err);
    while (rc == MCS_OK) {
        struct mcs_proto_header h;
        size_t flen = 0;
        rc = recv_frame(c, &h, &flen, err);
        if (rc == MCS_OK)
            rc = mcs_wire_decode(h.type, c->in.data + MCS_PROTO_HEADER_SIZE, h.payload_len, reply,
                                 err);
        if (rc != MCS_OK)
            break;
        if (reply->type == MCS_MSG_PING || (reply->type != MCS_MSG_BYE && h.request_id != id)) {
            if (reply->type == MCS_MSG_PING)
                rc = answer_ping(c, reply, h.request_id, err);
            mcs_msg_free(reply);
            mcs_buf_consume(&c->in, flen);
            continue; /* a stray frame between requests: not our reply */
        }
        if (reply->type == want) {
            c->pending = flen; /* JSON and RESULT_DATA point into it */
            return MCS_OK;
        }
        rc = unexpected(c, &h, reply, err);
        mcs_msg_free(reply);
        mcs_buf_consume(&c->in, flen);
    }
    memset(reply, 0, sizeof *reply);
    return rc;
}

static mcs_result hello(struct cli_conn *c, const char *node, char err[MCS_ERR_LEN])
{
    struct mcs_msg m, r;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_HELLO;
    m.u.hello.version_min = m.u.hello.version_max = MCS_PROTO_VERSION;
    m.u.hello.role = MCS_ROLE_CLIENT;
    m.u.hello.auth_method = MCS_AUTH_NONE;
    m.u.hello.max_payload = MCS_PROTO_MAX_PAYLOAD;
    snprintf(m.u.hello.node, sizeof m.u.hello.node, "%s", node);
    mcs_result rc = cli_conn_request(c, &m, MCS_MSG_WELCOME, &r, err);
    if (rc == MCS_OK)
        mcs_msg_free(&r);
    return rc;
}

mcs_result cli_conn_open(struct cli_conn *c, const char *addr, const char *node,
                         char err[MCS_ERR_LEN])
{
    memset(c, 0, sizeof *c);
    c->fd = -1;
    c->next_id = 1;
    if (snprintf(c->addr, sizeof c->addr, "%s", addr) >= (int)sizeof c->addr)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "address too long");
    mcs_buf_init(&c->in, CONN_IN_CAP);
    const size_t ulen = strlen(CONN_UNIX_PREFIX);
    mcs_result rc = strncmp(addr, CONN_UNIX_PREFIX, ulen) == 0 ? connect_unix(c, addr + ulen, err)
                                                               : connect_tcp(c, err);
    if (rc == MCS_OK) {
        set_timeouts(c->fd);
        rc = hello(c, node, err);
    }
    if (rc != MCS_OK) {
        if (c->fd >= 0)
            close(c->fd);
        c->fd = -1;
        mcs_buf_fini(&c->in);
    }
    return rc;
}

void cli_conn_close(struct cli_conn *c)
{
    if (c->fd >= 0) {
        struct mcs_msg bye;
        memset(&bye, 0, sizeof bye);
        bye.type = MCS_MSG_BYE;
        snprintf(bye.u.error.text, sizeof bye.u.error.text, "done");
        char err[MCS_ERR_LEN];
        send_msg(c, &bye, c->next_id++, err);
        close(c->fd);
    }
    c->fd = -1;
    mcs_buf_fini(&c->in);
    c->pending = 0;
}
