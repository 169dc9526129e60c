#include "svo_common.h"

#include <stdarg.h>
#include <stdio.h>

svo_status svo_error_set(svo_error *err, svo_status status, const char *fmt, ...)
{
    if (err) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->message, sizeof err->message, fmt, ap);
        va_end(ap);
        err->status = status;
    }
    return status;
}

const char *svo_status_name(svo_status status)
{
    switch (status) {
    case SVO_OK: return "ok";
    case SVO_ERR_ARG: return "invalid argument";
    case SVO_ERR_IO: return "i/o error";
    case SVO_ERR_FORMAT: return "format error";
    case SVO_ERR_VERSION: return "unsupported version";
    case SVO_ERR_CHECKSUM: return "checksum mismatch";
    case SVO_ERR_NOMEM: return "out of memory";
    case SVO_ERR_LIMIT: return "limit exceeded";
    }
    return "unknown status";
}
