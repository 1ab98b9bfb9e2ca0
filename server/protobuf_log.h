// Routes libprotobuf's own log lines into mendd's log, rate limited.
//
// libprotobuf writes an ERROR line to stderr for some inputs it parses, e.g.
// one "String field ... contains invalid UTF-8 data" per message whose
// string field is not UTF-8. A hostile producer could then make mendd write
// one line per message. After RouteProtobufLogs(interval) every such line
// goes through spdlog (logger "mendd"), at most once per interval per source
// location, with the number suppressed since the last report. The message is
// still rejected and counted by the codec (proto/codec.h); this is about the
// log only.
//
// Call once at start-up, before any socket is open (libprotobuf's
// SetLogHandler is not thread-safe); the handler itself is.
#ifndef MEND_SERVER_PROTOBUF_LOG_H_
#define MEND_SERVER_PROTOBUF_LOG_H_

#include <cstdint>

namespace mend::server {

void RouteProtobufLogs(int64_t interval_ns);

// Lines libprotobuf logged since start (suppressed ones included).
uint64_t ProtobufLogLines();

}  // namespace mend::server

#endif  // MEND_SERVER_PROTOBUF_LOG_H_
