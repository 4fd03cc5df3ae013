/*
 * cli_conn: the thin CLI's MCSP client connection (proto/PROTOCOL.md).
 *
 * One blocking stream to mcstatd over TCP (HOST:PORT, loopback until the protocol has
 * authentication) or a Unix-domain socket (unix:PATH): HELLO with role client, then strictly
 * one request and its reply at a time (the daemon answers a client's requests in order, each
 * with its reply type or ERROR carrying the same request id). Frames are encoded and checked
 * by lib/mcs_wire; the receive buffer has a hard cap (one maximal frame). Every wait has a
 * timeout, and a signal that interrupts a wait ends it with MCS_ERR_IO ("interrupted"), so a
 * caller polling a job can react to SIGTERM at once.
 *
 * Errors: an mcs_result with a one-line reason in the caller's err[MCS_ERR_LEN] that names the
 * address. Not thread-safe: one connection per thread.
 */
#ifndef CLI_CONN_H
#define CLI_CONN_H

#include <stdint.h>

#include "mcs_wire.h"

#define CLI_CONN_DEFAULT_ADDR "127.0.0.1:7461" /* mcstatd's default listen (config/mcstatd.conf)   \
                                                */
#define CLI_CONN_ENV       "MCSTAT_CONNECT"    /* overrides the default address */
#define CLI_CONN_ADDR_MAX  4096                /* bytes of an address, NUL included */
#define CLI_CONN_TIMEOUT_S 30                  /* a reply arrives within this */

/** An open, greeted connection. Zero it before cli_conn_open. */
struct cli_conn {
    int fd;                       /* -1 when closed */
    uint32_t next_id;             /* request id of the next request */
    struct mcs_buf in;            /* bytes received, capped at one maximal frame */
    size_t pending;               /* bytes of the last reply still in `in` (consumed next) */
    char addr[CLI_CONN_ADDR_MAX]; /* as given, for messages */
};

/**
 * The address to use: `given` when not NULL, else $MCSTAT_CONNECT when set and nonempty, else
 * CLI_CONN_DEFAULT_ADDR. The string is borrowed (static or from the environment).
 */
const char *cli_conn_default(const char *given);

/**
 * Connect to addr ("HOST:PORT", "[V6]:PORT" or "unix:PATH"), send HELLO (role client, node
 * `node`) and read WELCOME. MCS_ERR_INVALID_ARGUMENT for an address that does not parse,
 * MCS_ERR_IO when nothing answers there, the daemon's code when it refuses the handshake.
 * On failure c->fd is -1 and nothing is left to free; on success cli_conn_close is mandatory.
 */
mcs_result cli_conn_open(struct cli_conn *c, const char *addr, const char *node,
                         char err[MCS_ERR_LEN]);

/** Send BYE (best effort), close the socket, free the buffer. Safe on a closed connection. */
void cli_conn_close(struct cli_conn *c);

/**
 * Send req and read its reply into *reply (decoded; the caller calls mcs_msg_free). When the
 * reply is ERROR, returns its code with its text in err and *reply holds nothing. A BYE from
 * the daemon, a closed stream, a timeout or a reply of a type other than `want` are errors
 * too. JSON and RESULT_DATA replies point into the connection's buffer: valid until the next
 * call on c.
 */
mcs_result cli_conn_request(struct cli_conn *c, const struct mcs_msg *req, uint16_t want,
                            struct mcs_msg *reply, char err[MCS_ERR_LEN]);

#endif
