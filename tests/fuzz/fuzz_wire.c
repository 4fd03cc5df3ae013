/*
 * fuzz_wire: libFuzzer target for the MCSP framer and every message decoder (lib/mcs_wire.h).
 *
 * The input is a byte stream as a socket would deliver it. The framer takes frames from its
 * front; each whole frame is decoded by its type's decoder, and a decoded message must
 * re-encode (what the daemon does with what it receives: answer, forward, store). Then, so that
 * inputs need not carry valid checksums to reach the decoders, the bytes after the first two
 * are decoded directly as the payload of the type the first two name (mod the type count).
 * Anything but a typed mcs_result (a crash, a leak, an ASan/UBSan report, a re-encode failure)
 * is a bug. Seeds: the .bin files of tests/proto/golden.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mcs_wire.h"

#define FUZZ_REENCODE_MAX (MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD)
#define FUZZ_TYPE_BYTES 2

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void decode_and_reencode(uint16_t type, const uint8_t *payload, size_t len)
{
    static struct mcs_msg m;
    char err[MCS_ERR_LEN];
    if (mcs_wire_decode(type, payload, len, &m, err) != MCS_OK)
        return;
    struct mcs_buf out;
    mcs_buf_init(&out, FUZZ_REENCODE_MAX);
    mcs_result rc = mcs_wire_encode(&out, 0, 0, &m, err);
    mcs_buf_fini(&out);
    mcs_msg_free(&m);
    if (rc != MCS_OK)
        abort(); /* a decoded message is one this build must be able to send */
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* Stream mode. */
    size_t pos = 0;
    for (;;) {
        struct mcs_proto_header h;
        size_t n;
        char err[MCS_ERR_LEN];
        if (mcs_wire_frame_scan(data + pos, size - pos, MCS_PROTO_MAX_PAYLOAD, &h, &n, err)
                != MCS_OK
            || n == 0)
            break;
        decode_and_reencode(h.type, data + pos + MCS_PROTO_HEADER_SIZE, h.payload_len);
        pos += n;
    }
    /* Direct mode: any decoder, no checksum in the way. */
    if (size >= FUZZ_TYPE_BYTES) {
        uint16_t type = (uint16_t)(mcs_load_le16(data) % MCS_MSG_TYPE_END);
        decode_and_reencode(type, data + FUZZ_TYPE_BYTES, size - FUZZ_TYPE_BYTES);
    }
    return 0;
}
