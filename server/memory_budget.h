// MemoryBudget: the memory mendd lets its streams' sessions hold, in bytes
// (--max-memory-mb). A session's share is streaming::SessionMemoryBytes, the
// most its window, models and window solve hold at once: it grows as markers
// x window and as markers^2 (a 4096-marker stream, the decoder's limit, needs
// about 630 MiB at the default window), so --max-streams alone does not bound
// the daemon's memory. A stream whose session would take the total past the
// limit is refused with the reject cause `memory_budget` instead of the
// daemon being killed for want of memory later.
//
// Thread safety: every method may be called from any thread.
#ifndef MEND_SERVER_MEMORY_BUDGET_H_
#define MEND_SERVER_MEMORY_BUDGET_H_

#include <atomic>
#include <cstdint>

namespace mend::server {

class MemoryBudget {
 public:
  explicit MemoryBudget(uint64_t limit_bytes) : limit_(limit_bytes) {}

  // Reserves `bytes` if the total stays within the limit; otherwise reserves
  // nothing and returns false.
  bool TryReserve(uint64_t bytes) {
    uint64_t now = reserved_.load(std::memory_order_relaxed);
    do {
      if (bytes > limit_ || now > limit_ - bytes) return false;
    } while (!reserved_.compare_exchange_weak(now, now + bytes, std::memory_order_relaxed));
    return true;
  }
  // Gives back what a TryReserve that returned true took.
  void Release(uint64_t bytes) { reserved_.fetch_sub(bytes, std::memory_order_relaxed); }

  uint64_t reserved() const { return reserved_.load(std::memory_order_relaxed); }
  uint64_t limit() const { return limit_; }

 private:
  const uint64_t limit_;
  std::atomic<uint64_t> reserved_{0};
};

}  // namespace mend::server

#endif  // MEND_SERVER_MEMORY_BUDGET_H_
