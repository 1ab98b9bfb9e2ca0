// MemoryBudget: the memory mendd lets its streams' sessions and queues hold, in bytes
// (--max-memory-mb). A session's share is streaming::SessionMemoryBytes, the
// most its window, models and window solve hold at once: it grows as markers
// x window and as markers^2 (a 4096-marker stream, the decoder's limit, needs
// about 630 MiB at the default window), so --max-streams alone does not bound
// the daemon's memory. A stream whose session would take the total past the
// limit is refused with the reject cause `memory_budget` instead of the
// daemon being killed for want of memory later.
//
// A stream's share (server::MemoryShareOf) also covers the frames mendd
// holds for it outside the session, and its queue (the messages waiting for
// its worker, --stream-queue frames of them): QueueMemoryBytes at its marker
// count, held with the session and bounding the bytes its queue may hold.
// A stream without a session may queue kQueueFloorBytes, outside the budget
// (its description waits there; at most --max-streams x 256 KiB in all). A
// window solve still running when its session is dropped keeps the solve's
// part (a lingering MemoryHold) until it finishes. A stream that does not fit
// only because of such parts waits for them (ReserveWaiting) instead of being
// refused: they come back by themselves, within a solve's time.
//
// Thread safety: every MemoryBudget method may be called from any thread; a
// MemoryHold is one owner's (it may be destroyed on any thread).
#ifndef MEND_SERVER_MEMORY_BUDGET_H_
#define MEND_SERVER_MEMORY_BUDGET_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <utility>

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
  void Release(uint64_t bytes) {
    reserved_.fetch_sub(bytes, std::memory_order_relaxed);
    WakeWaiters();
  }
  // Reserves `bytes` as TryReserve does. Where they do not fit now but would
  // once the lingering parts are given back (those of window solves whose
  // sessions were dropped: they come back when the solves finish), waits for
  // them, at most `max_wait`. False when the bytes do not fit by then, or
  // would not fit even with nothing lingering. Blocks its caller only.
  bool ReserveWaiting(uint64_t bytes, std::chrono::nanoseconds max_wait) {
    if (TryReserve(bytes)) return true;
    const auto deadline = std::chrono::steady_clock::now() + max_wait;
    std::unique_lock lock(mu_);
    waiters_.fetch_add(1, std::memory_order_relaxed);
    // Pairs with the fence in WakeWaiters: either this thread sees what a
    // release gave back, or that release sees this waiter and notifies it
    // (under mu_, so not before this thread waits).
    std::atomic_thread_fence(std::memory_order_seq_cst);
    bool ok = false;
    for (;;) {
      if (TryReserve(bytes)) {
        ok = true;
        break;
      }
      const uint64_t reserved = reserved_.load(std::memory_order_relaxed);
      const uint64_t lingering = lingering_.load(std::memory_order_relaxed);
      const uint64_t firm = reserved > lingering ? reserved - lingering : 0;
      if (lingering == 0 || bytes > limit_ || firm > limit_ - bytes) break;  // waiting cannot help
      if (cv_.wait_until(lock, deadline) == std::cv_status::timeout) {
        ok = TryReserve(bytes);
        break;
      }
    }
    waiters_.fetch_sub(1, std::memory_order_relaxed);
    return ok;
  }

  uint64_t reserved() const { return reserved_.load(std::memory_order_relaxed); }
  // Of reserved(), what lingering holds keep.
  uint64_t lingering() const { return lingering_.load(std::memory_order_relaxed); }
  uint64_t limit() const { return limit_; }

 private:
  friend class MemoryHold;
  void AddLingering(uint64_t bytes) { lingering_.fetch_add(bytes, std::memory_order_relaxed); }
  // Gives back a lingering part: released first, then no longer counted as
  // lingering, so a waiter never sees it gone from both before it fits.
  void ReleaseLingering(uint64_t bytes) {
    reserved_.fetch_sub(bytes, std::memory_order_relaxed);
    lingering_.fetch_sub(bytes, std::memory_order_relaxed);
    WakeWaiters();
  }
  void WakeWaiters() {
    std::atomic_thread_fence(std::memory_order_seq_cst);
    if (waiters_.load(std::memory_order_relaxed) == 0) return;
    std::lock_guard lock(mu_);
    cv_.notify_all();
  }

  const uint64_t limit_;
  std::atomic<uint64_t> reserved_{0};
  std::atomic<uint64_t> lingering_{0};
  std::atomic<int> waiters_{0};
  std::mutex mu_;
  std::condition_variable cv_;
};

// Holds `bytes` of a budget (already reserved) until destroyed (or Reset);
// movable. A lingering hold is one that comes back by itself soon (a dropped
// session's window solve, until the solve finishes): ReserveWaiting waits for
// those, never for the others.
class MemoryHold {
 public:
  enum class Kind { kHeld, kLingering };
  MemoryHold() = default;
  MemoryHold(std::shared_ptr<MemoryBudget> budget, uint64_t bytes, Kind kind = Kind::kHeld)
      : budget_(std::move(budget)), bytes_(budget_ ? bytes : 0), kind_(kind) {
    if (kind_ == Kind::kLingering && bytes_ > 0) budget_->AddLingering(bytes_);
  }
  MemoryHold(MemoryHold&& o) noexcept
      : budget_(std::move(o.budget_)), bytes_(std::exchange(o.bytes_, 0)), kind_(o.kind_) {}
  MemoryHold& operator=(MemoryHold&& o) noexcept {
    if (this != &o) {
      Reset();
      budget_ = std::move(o.budget_);
      bytes_ = std::exchange(o.bytes_, 0);
      kind_ = o.kind_;
    }
    return *this;
  }
  MemoryHold(const MemoryHold&) = delete;
  MemoryHold& operator=(const MemoryHold&) = delete;
  ~MemoryHold() { Reset(); }

  void Reset() {
    if (budget_ && bytes_ > 0) {
      if (kind_ == Kind::kLingering) {
        budget_->ReleaseLingering(bytes_);
      } else {
        budget_->Release(bytes_);
      }
    }
    bytes_ = 0;
    budget_.reset();
  }
  uint64_t bytes() const { return bytes_; }

 private:
  std::shared_ptr<MemoryBudget> budget_;
  uint64_t bytes_ = 0;
  Kind kind_ = Kind::kHeld;
};

// What a queued message holds besides its payload: the task carrying it,
// with the allocator's headers. A description or an end of stream is charged
// this (plus a description's labels); the daemon charges each queued message
// by what it holds.
inline constexpr uint64_t kQueuedMessageBytes = 512;
// What one queued frame of `markers` markers holds: its positions, observed
// flags and residuals, and its message.
constexpr uint64_t QueuedFrameBytes(int markers) {
  return 33 * static_cast<uint64_t>(markers < 1 ? 1 : markers) + kQueuedMessageBytes;
}
// The bytes a stream's queue of `frames` frames of `markers` markers needs.
constexpr uint64_t QueueMemoryBytes(int markers, int frames) {
  return static_cast<uint64_t>(frames < 0 ? 0 : frames) * QueuedFrameBytes(markers);
}
// What a stream may queue beyond its share: all it may queue while it has no
// session (its description, and the frames behind it until the description
// has started one). At least one frame of the most markers a frame may have.
inline constexpr uint64_t kQueueFloorBytes = 256 * 1024;

}  // namespace mend::server

#endif  // MEND_SERVER_MEMORY_BUDGET_H_
