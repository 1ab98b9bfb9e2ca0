// StreamCollector: a real Subscriber on its own thread that keeps everything
// mendd publishes, per stream and epoch, for the integration tests to check.
#ifndef MEND_TESTS_INTEGRATION_STREAM_COLLECTOR_H_
#define MEND_TESTS_INTEGRATION_STREAM_COLLECTOR_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "client/subscriber.h"

namespace mend::integration {

struct CollectedFrame {
  uint64_t epoch = 0;
  uint64_t sequence = 0;
  std::vector<float> position_mm;  // as on the wire
  std::vector<streaming::MarkerState> state;
  int64_t added_ns = 0;
};

struct CollectedEnd {
  uint64_t epoch = 0;
  uint64_t frames_published = 0;
  std::string reason;
};

struct CollectedStream {
  std::vector<CollectedFrame> frames;
  std::vector<CollectedEnd> ends;
  int descriptions = 0;
};

class StreamCollector {
 public:
  // Subscribes to every stream ("") or one; with `curve` keys if set.
  explicit StreamCollector(const std::string& endpoint, const std::string& stream_id = "",
                           const client::CurveKeys& curve = {}) {
    client::SubscriberOptions options;
    options.receive_high_water_mark = 1'000'000;
    options.curve = curve;
    auto sub = client::Subscriber::Connect(endpoint, stream_id, options);
    ok_ = sub.ok();
    if (!ok_) return;
    thread_ = std::thread([this, sub = std::move(*sub)]() mutable { Loop(sub); });
  }
  ~StreamCollector() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  bool ok() const { return ok_; }

  // Waits until `pred(streams)` holds (true) or the timeout passes (false).
  template <typename Pred>
  bool WaitFor(Pred pred, std::chrono::milliseconds timeout) {
    std::unique_lock lock(mu_);
    return cv_.wait_for(lock, timeout, [&] { return pred(streams_); });
  }
  // Waits until `stream` has published an end whose reason is not "new epoch".
  bool WaitForEnd(const std::string& stream, std::chrono::milliseconds timeout,
                  const std::string& reason = "") {
    return WaitFor(
        [&](const std::map<std::string, CollectedStream>& s) {
          auto it = s.find(stream);
          if (it == s.end()) return false;
          for (const auto& e : it->second.ends)
            if (reason.empty() ? e.reason != "new epoch" : e.reason == reason) return true;
          return false;
        },
        timeout);
  }
  std::map<std::string, CollectedStream> Snapshot() {
    std::lock_guard lock(mu_);
    return streams_;
  }
  uint64_t errors() const { return errors_; }

 private:
  void Loop(client::Subscriber& sub) {
    client::PublishEvent event;
    while (!stop_) {
      auto got = sub.ReceiveInto(std::chrono::milliseconds(50), &event);
      if (!got.ok()) {
        ++errors_;
        continue;
      }
      if (!*got) continue;
      std::lock_guard lock(mu_);
      CollectedStream& s = streams_[event.topic];
      if (const auto* f = event.frame()) {
        CollectedFrame c;
        c.epoch = f->epoch;
        c.sequence = f->frame.input.sequence;
        c.position_mm.resize(static_cast<size_t>(f->frame.position_mm.size()));
        for (Eigen::Index i = 0; i < f->frame.position_mm.size(); ++i)
          c.position_mm[size_t(i)] = static_cast<float>(f->frame.position_mm[i]);
        c.state = f->frame.state;
        c.added_ns = f->timing.publish_time_ns - f->timing.receive_time_ns;
        s.frames.push_back(std::move(c));
      } else if (const auto* e = event.ended()) {
        s.ends.push_back(CollectedEnd{e->epoch, e->frames_published, e->reason});
      } else if (event.description()) {
        ++s.descriptions;
      }
      cv_.notify_all();
    }
  }

  bool ok_ = false;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> errors_{0};
  std::thread thread_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, CollectedStream> streams_;
};

}  // namespace mend::integration

#endif  // MEND_TESTS_INTEGRATION_STREAM_COLLECTOR_H_
