/*
 * mcs_opt: the wording of command-line option errors (mcs_opt.h).
 *
 * getopt_long leaves the offending word at argv[optind - 1] and, for a known option, its val
 * in optopt (0 for an unknown long option; the letter for an unknown short one).
 */
#include "mcs_opt.h"

#include <stdbool.h>
#include <string.h>

#include "mcs_log.h"

/* The long option whose val is `val` (NULL: none). */
static const struct option *long_option(const struct option *longopts, int val)
{
    for (const struct option *o = longopts; o->name; o++)
        if (o->val == val)
            return o;
    return NULL;
}

void mcs_opt_report_error(int ch, char **argv, const struct option *longopts, const char *hint)
{
    const char *word = argv[optind - 1];
    const bool long_word = strncmp(word, "--", 2) == 0;
    const struct option *known = optopt ? long_option(longopts, optopt) : NULL;
    if (ch == ':') /* the option is the last word: name it as written ("-o" or "--out") */
        mcs_log_error("missing value for '%s' (see %s)", word, hint);
    else if (known && long_word && strchr(word, '=')) /* "--json=1" */
        mcs_log_error("option '--%s' takes no value (see %s)", known->name, hint);
    else if (!long_word && optopt > 0)
        mcs_log_error("unknown option '-%c' (see %s)", optopt, hint);
    else /* an unknown long option; "--x=1" is named without its value */
        mcs_log_error("unknown option '%.*s' (see %s)", (int)strcspn(word, "="), word, hint);
}
