/*
 * test_log: lib/mcs_log. Line format, level filtering and level names, and that no level
 * value, in range or not, indexes past the name table: out-of-range message levels are written
 * as "unknown", out-of-range settings are clamped, NULL and unknown names do not parse.
 */
#include "mcs_test.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mcs_log.h"

#define CAPTURE_MAX  4096 /* bytes read back from the log stream */
#define LONG_MESSAGE 3000 /* longer than one log line (mcs_log.c truncates at 1 KiB) */

static FILE *capture;

static int setup(void **state)
{
    (void)state;
    capture = tmpfile();
    if (!capture)
        return -1;
    mcs_log_set_stream(capture);
    mcs_log_set_prefix("test_log");
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    mcs_log_set_stream(NULL);
    mcs_log_set_prefix(NULL);
    mcs_log_set_level(MCS_LOG_INFO);
    fclose(capture);
    return 0;
}

/* Everything written since the last call, as one NUL-terminated string. */
static const char *captured(void)
{
    static char buf[CAPTURE_MAX];
    fflush(capture);
    rewind(capture);
    const size_t n = fread(buf, 1, sizeof buf - 1, capture);
    buf[n] = '\0';
    rewind(capture);
    if (ftruncate(fileno(capture), 0) != 0)
        fail_msg("cannot truncate the capture file");
    return buf;
}

static void test_format_and_filter(void **state)
{
    (void)state;
    captured();
    mcs_log_set_level(MCS_LOG_WARN);
    assert_int_equal(mcs_log_get_level(), MCS_LOG_WARN);
    mcs_log_error("disk %d", 3);
    mcs_log_warn("slow");
    mcs_log_info("dropped");
    mcs_log_debug("dropped too");
    assert_string_equal(captured(), "test_log: error: disk 3\ntest_log: warning: slow\n");
    mcs_log_set_level(MCS_LOG_DEBUG);
    mcs_log_debug("x");
    assert_string_equal(captured(), "test_log: debug: x\n");
    mcs_log_set_prefix(NULL); /* back to the default */
    mcs_log_info("y");
    assert_string_equal(captured(), "mcstat: info: y\n");
    mcs_log_set_prefix("test_log");
}

static void test_level_names(void **state)
{
    (void)state;
    assert_string_equal(mcs_log_level_name(MCS_LOG_ERROR), "error");
    assert_string_equal(mcs_log_level_name(MCS_LOG_WARN), "warning");
    assert_string_equal(mcs_log_level_name(MCS_LOG_INFO), "info");
    assert_string_equal(mcs_log_level_name(MCS_LOG_DEBUG), "debug");
    assert_string_equal(mcs_log_level_name((enum mcs_log_level)MCS_LOG_LEVEL_COUNT), "unknown");
    assert_string_equal(mcs_log_level_name((enum mcs_log_level) - 1), "unknown");
    assert_string_equal(mcs_log_level_name((enum mcs_log_level)1000000), "unknown");
}

/* A message level outside the enum is written, named "unknown", never read past the table. */
static void test_out_of_range_message_level(void **state)
{
    (void)state;
    captured();
    mcs_log_set_level(MCS_LOG_ERROR);
    mcs_log((enum mcs_log_level)MCS_LOG_LEVEL_COUNT, "a");
    mcs_log((enum mcs_log_level) - 1, "b");
    mcs_log((enum mcs_log_level)77, "c");
    assert_string_equal(captured(),
                        "test_log: unknown: a\ntest_log: unknown: b\ntest_log: unknown: c\n");
}

/* Settings outside the enum are clamped: above debug keeps everything, below error errors. */
static void test_out_of_range_setting(void **state)
{
    (void)state;
    captured();
    mcs_log_set_level((enum mcs_log_level)99);
    assert_int_equal(mcs_log_get_level(), MCS_LOG_DEBUG);
    mcs_log_debug("kept");
    assert_string_equal(captured(), "test_log: debug: kept\n");
    mcs_log_set_level((enum mcs_log_level) - 5);
    assert_int_equal(mcs_log_get_level(), MCS_LOG_ERROR);
    mcs_log_warn("dropped");
    mcs_log_error("kept");
    assert_string_equal(captured(), "test_log: error: kept\n");
}

static void test_parse(void **state)
{
    (void)state;
    assert_int_equal(mcs_log_level_parse("error"), MCS_LOG_ERROR);
    assert_int_equal(mcs_log_level_parse("warn"), MCS_LOG_WARN);
    assert_int_equal(mcs_log_level_parse("info"), MCS_LOG_INFO);
    assert_int_equal(mcs_log_level_parse("debug"), MCS_LOG_DEBUG);
    assert_int_equal(mcs_log_level_parse("trace"), -1);
    assert_int_equal(mcs_log_level_parse(""), -1);
    assert_int_equal(mcs_log_level_parse(NULL), -1);
}

/* A message longer than a line is cut, and the line still ends with its newline. */
static void test_long_message(void **state)
{
    (void)state;
    char *msg = malloc(LONG_MESSAGE + 1);
    assert_non_null(msg);
    memset(msg, 'x', LONG_MESSAGE);
    msg[LONG_MESSAGE] = '\0';
    captured();
    mcs_log_set_level(MCS_LOG_INFO);
    mcs_log_info("%s", msg);
    const char *out = captured();
    const size_t len = strlen(out);
    assert_true(len > 0 && len < LONG_MESSAGE);
    assert_int_equal(out[len - 1], '\n');
    assert_non_null(strstr(out, "test_log: info: xxx"));
    free(msg);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_format_and_filter),
        cmocka_unit_test(test_level_names),
        cmocka_unit_test(test_out_of_range_message_level),
        cmocka_unit_test(test_out_of_range_setting),
        cmocka_unit_test(test_parse),
        cmocka_unit_test(test_long_message),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
