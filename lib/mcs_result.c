/* mcs_result: messages and names generated from the one X-macro list of mcs_result.h. */
#include "mcs_result.h"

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
