#include "dea/session_filter.h"

#include <string.h>

bool dea_session_filter_init(dea_session_filter *filter, uint32_t confirmations, bool take_back)
{
    if (confirmations == 0U) {
        return false;
    }
    memset(filter, 0, sizeof *filter);
    filter->confirmations = confirmations;
    filter->take_back = take_back;
    return true;
}

static uint32_t ahead(uint32_t sequence, uint32_t last)
{
    return sequence - last; /* modulo 2^32 */
}

/* Count a candidate frame; adopt (session, sequence) at the last confirmation. In sequence
   means at most DEA_SEQUENCE_WINDOW after the candidate's last frame. */
static dea_drop_reason confirm(dea_session_filter *f, uint32_t session, uint32_t sequence,
                               dea_drop_reason pending)
{
    uint32_t count;
    if (f->has_candidate && f->candidate_session == session &&
        ahead(sequence, f->candidate_last) != 0U &&
        ahead(sequence, f->candidate_last) <= DEA_SEQUENCE_WINDOW) {
        count = f->candidate_count + 1U;
    } else if (f->has_candidate && f->candidate_idle < DEA_CANDIDATE_PATIENCE) {
        /* a run in progress keeps its place for a while: a stray frame cannot reset it */
        f->candidate_idle++;
        return pending;
    } else {
        count = 1U;
    }
    if (count < f->confirmations) {
        f->has_candidate = true;
        f->candidate_session = session;
        f->candidate_last = sequence;
        f->candidate_count = count;
        f->candidate_idle = 0U;
        return pending;
    }
    f->has_candidate = false;
    if (f->has_session && session == f->session) {
        f->last = sequence;
        f->quiet = 0U;
        return DEA_ACCEPTED;
    }
    f->has_replaced = f->has_session;
    f->replaced = f->session;
    f->has_session = true;
    f->session = session;
    f->last = sequence;
    f->adopted++;
    f->quiet = 0U;
    return DEA_ACCEPTED;
}

dea_drop_reason dea_session_filter_check(dea_session_filter *f, uint32_t session,
                                         uint32_t sequence)
{
    f->quiet++;
    if (session == DEA_NO_SESSION) {
        return DEA_DROP_WRONG_SESSION;
    }
    if (f->has_session && session == f->session) {
        if (!dea_is_newer(sequence, f->last)) {
            if (f->take_back && f->quiet > DEA_CANDIDATE_PATIENCE) {
                /* forged frames of this session moved its sequence on: the peer's own
                   frames, in sequence among themselves, take it back */
                return confirm(f, session, sequence, DEA_DROP_OUT_OF_ORDER);
            }
            return DEA_DROP_OUT_OF_ORDER;
        }
        if (ahead(sequence, f->last) <= DEA_SEQUENCE_WINDOW) {
            f->has_candidate = false;
            f->last = sequence;
            f->quiet = 0U;
            return DEA_ACCEPTED;
        }
        return confirm(f, session, sequence, DEA_DROP_SEQUENCE_JUMP);
    }
    if (f->has_session && !dea_is_newer(session, f->session)) {
        bool take_back = f->take_back && f->has_replaced && session == f->replaced &&
                         f->quiet > DEA_CANDIDATE_PATIENCE;
        if (!take_back) {
            return DEA_DROP_STALE_SESSION;
        }
        return confirm(f, session, sequence, DEA_DROP_STALE_SESSION);
    }
    return confirm(f, session, sequence, DEA_DROP_UNCONFIRMED_SESSION);
}
