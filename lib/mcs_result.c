/* mcs_result: messages and names generated from the one X-macro list of mcs_result.h. */
#include "mcs_result.h"

#include <stdarg.h>
#include <stdio.h>

const char *mcs_strerror(mcs_result r)
{
    switch (r) {
#define MCS_RESULT_MSG(name, num, msg)                                                             \
    case num:                                                                                      \
        return msg;
        MCS_RESULT_LIST(MCS_RESULT_MSG)
#undef MCS_RESULT_MSG
    }
    return "unknown error";
}

const char *mcs_errname(mcs_result r)
{
    switch (r) {
#define MCS_RESULT_NAME(name, num, msg)                                                            \
    case num:                                                                                      \
        return #name;
        MCS_RESULT_LIST(MCS_RESULT_NAME)
#undef MCS_RESULT_NAME
    }
    return "MCS_ERR_UNKNOWN";
}

mcs_result mcs_fail(char *err, mcs_result code, const char *fmt, ...)
{
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, MCS_ERR_LEN, fmt, ap);
        va_end(ap);
    }
    return code;
}
