/*
 * wire_samples: one deterministic sample message of every MCSP type, for the proto tests and
 * the golden-frame generator (test_wire_golden --write). Header-only: each test is one source.
 *
 * The samples exercise every field kind: strings, options of all four types, a uniform and a
 * shuffle+zstd range block (WORK_LEASE), real accumulators of real samples (TILE_RESULT, a raw
 * or zstd block chosen by the encoder), borrowed byte ranges (RESULT_DATA, JSON replies).
 * Changing a sample changes its golden file: regenerate with
 *   build/bin/test_wire_golden --write tests/proto/golden
 */
#ifndef WIRE_SAMPLES_H
#define WIRE_SAMPLES_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_wire.h"

#define SAMPLE_TILE_W 16
#define SAMPLE_TILE_H 8
#define SAMPLE_PIXELS (SAMPLE_TILE_W * SAMPLE_TILE_H)
#define SAMPLE_RESULT_W 4
#define SAMPLE_RESULT_H 3
#define SAMPLE_RESULT_SPP 5
#define SAMPLE_FIRST 96       /* first sample index of the lease's iteration */
#define SAMPLE_MAX_PAYLOAD (1u << 20)
#define SAMPLE_BUF_MAX (64u << 20)
#define SAMPLE_JOBS 2
#define SAMPLE_RNG_SEED 0x9E3779B97F4A7C15ull
#define SAMPLE_HASH "xxh3:0123456789abcdef"

/* Storage the borrowed pointers of samples point into (one per process, tests are serial). */
static uint32_t sample_first[SAMPLE_PIXELS], sample_count[SAMPLE_PIXELS];
static struct mcs_msg_job_info sample_jobs[SAMPLE_JOBS];
static const char sample_json[] = "{\"ok\":true,\"jobs\":1,\"workers\":2}";
static const uint8_t sample_chunk[] = {0x76, 0x2f, 0x31, 0x01, 0x02, 0x00, 0x00, 0x00};
#define SAMPLE_CHUNK_OFFSET 4096
#define SAMPLE_CHUNK_TOTAL 8192

/** Every type this build knows, in numbering order. */
static const uint16_t sample_types[] = {
    MCS_MSG_HELLO, MCS_MSG_WELCOME, MCS_MSG_ERROR, MCS_MSG_PING, MCS_MSG_PONG, MCS_MSG_BYE,
    MCS_MSG_JOB_SUBMIT, MCS_MSG_JOB_ACCEPTED, MCS_MSG_JOB_STATUS, MCS_MSG_JOB_INFO,
    MCS_MSG_JOB_CANCEL, MCS_MSG_JOB_LIST, MCS_MSG_JOB_LIST_REPLY, MCS_MSG_WORK_REQUEST,
    MCS_MSG_WORK_LEASE, MCS_MSG_WORK_NONE, MCS_MSG_LEASE_RENEW, MCS_MSG_LEASE_RENEWED,
    MCS_MSG_TILE_RESULT, MCS_MSG_TILE_ACK, MCS_MSG_RESULT_FETCH, MCS_MSG_RESULT_DATA,
    MCS_MSG_HEALTH, MCS_MSG_HEALTH_REPLY, MCS_MSG_STATUS, MCS_MSG_STATUS_REPLY,
    MCS_MSG_LEASE_RELEASE, MCS_MSG_LEASE_RELEASED,
};
#define SAMPLE_NTYPES (sizeof(sample_types) / sizeof(sample_types[0]))

static inline void sample_job_info(struct mcs_msg_job_info *j, uint64_t id)
{
    j->job_id = id;
    j->state = MCS_JOB_RUNNING;
    snprintf(j->variant, sizeof(j->variant), "asm+mcl");
    j->width = 640;
    j->height = 480;
    j->iteration = 3;
    j->mean_spp = 128.0;
    j->elapsed_s = 12.5;
    j->relmse_estimate = 0.0125;
}

static inline void sample_job_submit(struct mcs_msg_job_submit *j)
{
    snprintf(j->scene_path, sizeof(j->scene_path), "tests/scenes/cornell-box/scene.pbrt");
    snprintf(j->scene_hash, sizeof(j->scene_hash), SAMPLE_HASH);
    j->width = 640;
    j->height = 480;
    j->maxdepth = 5;
    j->film_scale = 1.0;
    j->seed = 42;
    snprintf(j->variant, sizeof(j->variant), "asm+mcl");
    j->stop.kind = MCS_STOP_THRESHOLD;
    j->stop.value = 0.01;
    snprintf(j->reference_path, sizeof(j->reference_path), "ref.exr");
    j->noptions = 4;
    j->options[0] = (struct mcs_msg_option){.type = MCS_OPT_U64, .key = "eval-every", .u64 = 2};
    j->options[1] = (struct mcs_msg_option){.type = MCS_OPT_F64, .key = "guard", .f64 = 0.5};
    j->options[2] = (struct mcs_msg_option){.type = MCS_OPT_STRING, .key = "note", .str = "x"};
    j->options[3] = (struct mcs_msg_option){.type = MCS_OPT_BOOL, .key = "preview", .b = true};
}

/* A lease whose first is uniform and whose counts vary smoothly (a shuffle+zstd block). */
static inline void sample_work_lease(struct mcs_msg_work_lease *l)
{
    l->job_id = 7;
    l->lease_id = 1001;
    snprintf(l->scene_path, sizeof(l->scene_path), "tests/scenes/cornell-box/scene.pbrt");
    snprintf(l->scene_hash, sizeof(l->scene_hash), SAMPLE_HASH);
    l->width = 640;
    l->height = 480;
    l->seed = 42;
    l->maxdepth = 5;
    l->film_scale = 1.0;
    mcs_layout_from_name("asm+mcl", &l->layout);
    l->iteration = 2;
    l->tile = (struct mcs_msg_rect){.x = 64, .y = 128, .w = SAMPLE_TILE_W, .h = SAMPLE_TILE_H};
    l->deadline_ms = 30000;
    for (uint32_t i = 0; i < SAMPLE_PIXELS; i++) {
        sample_first[i] = SAMPLE_FIRST;
        sample_count[i] = 16 + (i % SAMPLE_TILE_W) / 4;
    }
    l->first = sample_first;
    l->count = sample_count;
}

/* Real accumulators: SAMPLE_RESULT_SPP samples per pixel from a fixed generator, one of them
 * negative (a rejected-sample counter that is not zero). Caller frees with mcs_stats_fini. */
static inline void sample_tile_result(struct mcs_msg_tile_result *t)
{
    struct mcs_layout layout;
    mcs_layout_from_name("asm+mcl", &layout);
    t->job_id = 7;
    t->lease_id = 1001;
    t->iteration = 2;
    t->tile = (struct mcs_msg_rect){.x = 8, .y = 4, .w = SAMPLE_RESULT_W, .h = SAMPLE_RESULT_H};
    if (mcs_stats_init(&t->stats, &layout, SAMPLE_RESULT_W, SAMPLE_RESULT_H) != MCS_OK)
        abort();
    uint64_t s = SAMPLE_RNG_SEED;
    for (uint32_t y = 0; y < SAMPLE_RESULT_H; y++)
        for (uint32_t x = 0; x < SAMPLE_RESULT_W; x++)
            for (int k = 0; k < SAMPLE_RESULT_SPP; k++) {
                struct mcs_sample smp = {0};
                for (int c = 0; c < MCS_CHANNELS; c++) {
                    s = s * 6364136223846793005ull + 1442695040888963407ull; /* PCG LCG step */
                    smp.rgb[c] = (double)(s >> 11) / 9007199254740992.0;
                }
                smp.u = smp.rgb[0];
                smp.v = smp.rgb[1];
                smp.albedo[0] = smp.albedo[1] = smp.albedo[2] = 0.5f;
                smp.normal[2] = 1.0f;
                if (x == 0 && y == 0 && k == 0)
                    smp.rgb[1] = -1.0;
                mcs_stats_add(&t->stats, x, y, &smp);
            }
}

/**
 * Fill *m with the sample of `type` (zeroed first). A TILE_RESULT sample owns accumulators:
 * release them with sample_free.
 */
static inline void sample_msg(uint16_t type, struct mcs_msg *m)
{
    memset(m, 0, sizeof(*m));
    m->type = type;
    switch (type) {
    case MCS_MSG_HELLO:
        m->u.hello = (struct mcs_msg_hello){.version_min = 1, .version_max = 1,
                                            .role = MCS_ROLE_WORKER, .auth_method = MCS_AUTH_NONE,
                                            .capabilities = MCS_CAPS_KNOWN,
                                            .max_payload = SAMPLE_MAX_PAYLOAD, .threads = 16,
                                            .node = "render-07"};
        break;
    case MCS_MSG_WELCOME:
        m->u.welcome = (struct mcs_msg_welcome){.version = 1, .auth_len = 3, .auth = {1, 2, 3},
                                                .capabilities = MCS_CAP_ZSTD,
                                                .max_payload = SAMPLE_MAX_PAYLOAD,
                                                .heartbeat_ms = 5000, .idle_timeout_ms = 30000,
                                                .session_id = 0x1122334455667788ull,
                                                .node = "mcstatd"};
        break;
    case MCS_MSG_ERROR:
    case MCS_MSG_BYE:
        m->u.error.code = MCS_ERR_PROTO_STATE;
        snprintf(m->u.error.text, sizeof(m->u.error.text), "TILE_RESULT before HELLO");
        break;
    case MCS_MSG_PING:
    case MCS_MSG_PONG:
        m->u.ping.nonce = 0xDEADBEEFCAFEull;
        break;
    case MCS_MSG_JOB_SUBMIT:
        sample_job_submit(&m->u.job_submit);
        break;
    case MCS_MSG_JOB_ACCEPTED:
    case MCS_MSG_JOB_STATUS:
    case MCS_MSG_JOB_CANCEL:
        m->u.job_ref.job_id = 7;
        break;
    case MCS_MSG_JOB_INFO:
        sample_job_info(&m->u.job_info, 7);
        break;
    case MCS_MSG_JOB_LIST:
        m->u.job_list.max_jobs = 100;
        break;
    case MCS_MSG_JOB_LIST_REPLY:
        for (uint32_t i = 0; i < SAMPLE_JOBS; i++)
            sample_job_info(&sample_jobs[i], 7 + i);
        m->u.job_list_reply = (struct mcs_msg_job_list_reply){SAMPLE_JOBS, sample_jobs};
        break;
    case MCS_MSG_WORK_REQUEST:
        m->u.work_request.want = 2;
        break;
    case MCS_MSG_WORK_LEASE:
        sample_work_lease(&m->u.work_lease);
        break;
    case MCS_MSG_WORK_NONE:
        m->u.work_none.retry_after_ms = 250;
        break;
    case MCS_MSG_LEASE_RENEW:
        m->u.lease_renew = (struct mcs_msg_lease_renew){7, 1001};
        break;
    case MCS_MSG_LEASE_RENEWED:
        m->u.lease_renewed = (struct mcs_msg_lease_renewed){7, 1001, 30000};
        break;
    case MCS_MSG_LEASE_RELEASE:
    case MCS_MSG_LEASE_RELEASED:
        m->u.lease_release = (struct mcs_msg_lease_release){7, 1002};
        break;
    case MCS_MSG_TILE_RESULT:
        sample_tile_result(&m->u.tile_result);
        break;
    case MCS_MSG_TILE_ACK:
        m->u.tile_ack = (struct mcs_msg_tile_ack){7, 1001, 2, MCS_ACK_DUPLICATE};
        break;
    case MCS_MSG_RESULT_FETCH:
        m->u.result_fetch = (struct mcs_msg_result_fetch){7, MCS_FILE_RESULT_EXR,
                                                          SAMPLE_CHUNK_OFFSET, 65536};
        break;
    case MCS_MSG_RESULT_DATA:
        m->u.result_data = (struct mcs_msg_result_data){7, MCS_FILE_RESULT_EXR,
                                                        SAMPLE_CHUNK_OFFSET, SAMPLE_CHUNK_TOTAL,
                                                        sizeof(sample_chunk), sample_chunk};
        break;
    case MCS_MSG_STATUS:
        m->u.status.job_id = 0;
        break;
    case MCS_MSG_HEALTH_REPLY:
    case MCS_MSG_STATUS_REPLY:
        m->u.json = (struct mcs_msg_json){(uint32_t)strlen(sample_json), sample_json};
        break;
    default: /* HEALTH: no payload */
        break;
    }
}

/** Release what sample_msg allocated (only TILE_RESULT owns memory). */
static inline void sample_free(struct mcs_msg *m)
{
    if (m->type == MCS_MSG_TILE_RESULT)
        mcs_stats_fini(&m->u.tile_result.stats);
}

/** The golden file name of a type: "<lowercase type name>.bin" into out[size]. */
static inline void sample_golden_name(uint16_t type, char *out, size_t size)
{
    const char *name = mcs_wire_type_name(type);
    size_t i = 0;
    for (; name[i] && i + 1 < size; i++)
        out[i] = (char)(name[i] >= 'A' && name[i] <= 'Z' ? name[i] - 'A' + 'a' : name[i]);
    out[i] = '\0';
    strncat(out, ".bin", size - strlen(out) - 1);
}

/** The sample frame of `type` (request id = type, status 0, or the code for ERROR). */
static inline mcs_result sample_frame(uint16_t type, struct mcs_buf *out, char err[MCS_ERR_LEN])
{
    struct mcs_msg m;
    sample_msg(type, &m);
    uint16_t status = type == MCS_MSG_ERROR ? (uint16_t)m.u.error.code : 0;
    mcs_result rc = mcs_wire_encode(out, type, status, &m, err);
    sample_free(&m);
    return rc;
}

#endif
