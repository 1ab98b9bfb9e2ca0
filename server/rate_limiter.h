// RateLimiter: "log at most once per interval per key". A caller asks
// Allow(key, now) before logging; when it says yes, *suppressed holds how many
// calls for that key were refused since the last allowed one, so the log line
// can say "(and 341 more since the last report)".
//
// Thread safety: none; each thread or strand keeps its own.
#ifndef MEND_SERVER_RATE_LIMITER_H_
#define MEND_SERVER_RATE_LIMITER_H_

#include <cstdint>
#include <map>
#include <string>

namespace mend::server {

class RateLimiter {
 public:
  explicit RateLimiter(int64_t interval_ns) : interval_ns_(interval_ns) {}
  bool Allow(const std::string& key, int64_t now_ns, uint64_t* suppressed) {
    Entry& e = entries_[key];
    if (e.ever && now_ns - e.last_ns < interval_ns_) {
      ++e.suppressed;
      return false;
    }
    *suppressed = e.suppressed;
    e.suppressed = 0;
    e.last_ns = now_ns;
    e.ever = true;
    return true;
  }

 private:
  struct Entry {
    bool ever = false;
    int64_t last_ns = 0;
    uint64_t suppressed = 0;
  };
  int64_t interval_ns_;
  std::map<std::string, Entry> entries_;
};

}  // namespace mend::server

#endif  // MEND_SERVER_RATE_LIMITER_H_
