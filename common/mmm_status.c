#include "mmm_status.h"

const char *mmm_status_str(mmm_status_t s)
{
    switch (s) {
    case MMM_OK: return "ok";
    case MMM_E_INVAL: return "invalid argument";
    case MMM_E_NOMEM: return "out of memory";
    case MMM_E_FULL: return "container full";
    case MMM_E_IO: return "i/o error";
    case MMM_E_EOF: return "end of stream";
    case MMM_E_DECODE: return "decode error";
    case MMM_E_BACKEND: return "backend failure";
    }
    return "unknown status";
}
