/*
 * Which valid frames of a peer to accept, by their (session, sequence): the rule of
 * dea_hardware/wire.py's SessionFilter, which its docstring states in full. In short: a frame of
 * the adopted session is accepted if its sequence is newer by at most DEA_SEQUENCE_WINDOW; an
 * older session is stale; a newer session (or a jump further ahead) is adopted by the
 * `confirmations`-th consecutive in-sequence frame of it; session 0 is nobody's.
 */
#ifndef DEA_SESSION_FILTER_H
#define DEA_SESSION_FILTER_H

#include <stdbool.h>
#include <stdint.h>

#include "dea/wire.h"

#define DEA_CONFIRMATIONS 3U
#define DEA_SEQUENCE_WINDOW 1024U
#define DEA_CANDIDATE_PATIENCE 32U

typedef struct {
    uint32_t confirmations;
    bool take_back; /* the host's rule for samples; a device's commands never take back */
    bool has_session;
    uint32_t session; /* adopted */
    uint32_t adopted; /* sessions adopted so far */
    uint32_t last;    /* sequence of the last frame accepted */
    uint32_t quiet;   /* frames checked since the session last had one accepted */
    bool has_replaced;
    uint32_t replaced; /* the session the adopted one took over from */
    bool has_candidate;
    uint32_t candidate_session;
    uint32_t candidate_last;
    uint32_t candidate_count;
    uint32_t candidate_idle;
} dea_session_filter;

/* No session adopted yet; false (nothing set) if `confirmations` is 0. */
bool dea_session_filter_init(dea_session_filter *filter, uint32_t confirmations, bool take_back);

/* DEA_ACCEPTED (the frame becomes the last one), or why to drop it. */
dea_drop_reason dea_session_filter_check(dea_session_filter *filter, uint32_t session,
                                         uint32_t sequence);

#endif
