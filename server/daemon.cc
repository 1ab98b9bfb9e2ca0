#include "server/daemon.h"

#include <algorithm>
#include <csignal>
#include <future>
#include <latch>
#include <variant>

#include <boost/asio/post.hpp>
#include <boost/asio/signal_set.hpp>
#include <spdlog/spdlog.h>

#include "proto/codec.h"
#include "server/clock.h"
#include "server/curve_key_file.h"
#include "server/serial_queue.h"
#include "server/thread_priority.h"

namespace mend::server {
namespace {


constexpr int kPublishLingerMs = 2000;
constexpr int kControlMaxMessageBytes = 64 * 1024;

// tcp://HOST:PORT with a HOST that is not loopback (issue: plain TCP is only
// safe on loopback; CURVE is the way to expose mendd further).
bool IsNonLoopbackTcp(const std::string& endpoint) {
  const std::string tcp = "tcp://";
  if (endpoint.compare(0, tcp.size(), tcp) != 0) return false;
  std::string host = endpoint.substr(tcp.size());
  const auto colon = host.rfind(':');
  if (colon != std::string::npos) host.resize(colon);
  return !(host == "127.0.0.1" || host == "localhost" || host == "[::1]" || host == "::1" ||
           host.compare(0, 4, "127.") == 0);
}

// A control endpoint only this host can reach: loopback TCP, ipc or inproc.
bool IsLocalOnly(const std::string& endpoint) {
  if (endpoint.rfind("ipc://", 0) == 0 || endpoint.rfind("inproc://", 0) == 0) return true;
  return endpoint.rfind("tcp://", 0) == 0 && !IsNonLoopbackTcp(endpoint);
}

Status Bind(zmq::socket_t& socket, const char* what, const std::string& endpoint,
            std::string* bound) {
  try {
    socket.bind(endpoint);
    *bound = socket.get(zmq::sockopt::last_endpoint);
  } catch (const zmq::error_t& e) {
    return Status::Unavailable(std::string(what) + ": cannot bind '" + endpoint + "': " + e.what());
  }
  return Status::Ok();
}

std::string StreamIdOf(const mend::v1::IngestMessage& m) {
  switch (m.body_case()) {
    case mend::v1::IngestMessage::kDescription: return m.description().stream_id();
    case mend::v1::IngestMessage::kFrame: return m.frame().stream_id();
    case mend::v1::IngestMessage::kEnd: return m.end().stream_id();
    default: return "";
  }
}

// The resolution of the ingest thread's wait (zmq::poll takes milliseconds):
// a warm is run up to this early (daemon.h, "Warming").
constexpr int64_t kWarmResolutionNs = 1'000'000;

// What a queued description holds (memory_budget.h).
uint64_t DescriptionBytes(const streaming::StreamInfo& info) {
  uint64_t bytes = kQueuedMessageBytes + info.stream_id.size() + info.source.size() +
                   sizeof(streaming::Bone) * info.skeleton.size();
  for (const std::string& label : info.labels) bytes += sizeof(std::string) + label.size() + 16;
  return bytes;
}

}  // namespace

struct Daemon::StreamEntry : StreamSink, std::enable_shared_from_this<StreamEntry> {
  StreamEntry(Daemon* d, std::string stream_id)
      : daemon(d),
        id(std::move(stream_id)),
        serial(SerialQueue::Create(d->workers_.get_executor())),
        metrics(std::make_shared<StreamMetrics>(id)) {}

  bool Publish(OutboundMessage message) override {
    return daemon->publisher_->Enqueue(std::move(message));
  }

  void SubmitSolve(std::shared_ptr<SolveTicket> ticket) override {
    auto self = shared_from_this();
    boost::asio::post(daemon->solvers_, [self, ticket = std::move(ticket)]() mutable {
      try {
        if (!ticket->Dropped()) ticket->job->Run();
      } catch (const std::exception& e) {
        spdlog::error("stream '{}': window solve threw ({}); solve discarded", self->id, e.what());
        ticket->failed = true;
      } catch (...) {
        spdlog::error("stream '{}': window solve threw; solve discarded", self->id);
        ticket->failed = true;
      }
      ticket->MarkDone();
      self->serial->Post([self, ticket = std::move(ticket)] { self->processor->OnSolveDone(ticket); });
    });
  }

  bool MoreQueued() const override { return queued.load(std::memory_order_relaxed) > 0; }

  void WarmDueAt(int64_t steady_ns) override { warm_due_ns.store(steady_ns, std::memory_order_relaxed); }

  void SetQueueShareBytes(uint64_t bytes) override {
    queue_share_bytes.store(bytes, std::memory_order_relaxed);
  }
  // The bytes the queue may hold: its share of the memory budget and the
  // floor every stream has (memory_budget.h).
  uint64_t QueueCapBytes() const {
    return queue_share_bytes.load(std::memory_order_relaxed) + kQueueFloorBytes;
  }
  // At most `messages` queued, holding at most `share` of QueueCapBytes.
  bool QueuedAtMost(int messages, double share) const {
    return queued.load(std::memory_order_relaxed) <= messages &&
           static_cast<double>(queued_bytes.load(std::memory_order_relaxed)) <= share * QueueCapBytes();
  }

  // Queues `fn(processor)`, a message holding `bytes`, on the stream's
  // serial queue; false when the stream's queue is full: `limit` messages, or
  // QueueCapBytes (a message always fits in an empty queue).
  template <typename F>
  bool Post(int limit, uint64_t bytes, F&& fn) {
    const int before = queued.fetch_add(1, std::memory_order_relaxed);
    const uint64_t before_bytes = queued_bytes.fetch_add(bytes, std::memory_order_relaxed);
    if (before >= limit || (before > 0 && before_bytes + bytes > QueueCapBytes())) {
      queued_bytes.fetch_sub(bytes, std::memory_order_relaxed);
      queued.fetch_sub(1, std::memory_order_relaxed);
      return false;
    }
    auto self = shared_from_this();
    serial->Post([self, bytes, fn = std::forward<F>(fn)]() mutable {
      self->queued.fetch_sub(1, std::memory_order_relaxed);
      self->queued_bytes.fetch_sub(bytes, std::memory_order_relaxed);
      self->Run(fn);
    });
    return true;
  }
  // Runs `fn(processor)` on the calling thread, after a serial->TryClaim()
  // that returned true; then hands the queue back.
  template <typename F>
  void RunClaimed(F& fn) {
    ReleaseAfter([&] { Run(fn); });
  }
  // processor->OnWarm on the calling thread, after a serial->TryClaim() that
  // returned true; then hands the queue back. Not a message: `taken` stays.
  void WarmClaimed() {
    ReleaseAfter([&] { Busy([&] { processor->OnWarm(SteadyNowNs()); }); });
  }
  template <typename F>
  void Run(F& fn) {
    Busy([&] { fn(*processor); });
    taken.fetch_add(1, std::memory_order_relaxed);
  }
  // Runs `g()`, then hands the claimed queue back however g ends.
  template <typename G>
  void ReleaseAfter(G&& g) {
    struct Release {
      SerialQueue* q;
      ~Release() { q->Release(); }
    } release{serial.get()};
    g();
  }
  // Runs `g()` with busy_since_ns telling the watch since when.
  template <typename G>
  void Busy(G&& g) {
    busy_since_ns.store(SteadyNowNs(), std::memory_order_relaxed);
    g();
    busy_since_ns.store(0, std::memory_order_relaxed);
  }

  Daemon* daemon;
  std::string id;
  std::shared_ptr<SerialQueue> serial;
  std::shared_ptr<StreamMetrics> metrics;
  std::unique_ptr<StreamProcessor> processor;  // used by `serial`'s tasks only
  std::atomic<int> queued{0};
  std::atomic<uint64_t> queued_bytes{0};       // what the queued messages hold
  std::atomic<uint64_t> queue_share_bytes{0};  // set by the processor (SetQueueShareBytes)
  std::atomic<uint64_t> taken{0};         // messages its worker has finished (progress)
  std::atomic<int64_t> busy_since_ns{0};  // start of the message its worker runs now; 0 = none
  std::atomic<int64_t> warm_due_ns{0};    // WarmDueAt: when to warm its session; 0 = not
  bool stalled = false;  // the ingest_token_ holder only: its last wait for room timed out
};

template <typename F>
bool Daemon::PostOrWait(StreamEntry& entry, uint64_t bytes, F&& task) {
  const int limit = config_.stream_queue_frames;
  if (entry.stalled && entry.QueuedAtMost(limit / 2 - 1, 0.5)) {
    entry.stalled = false;
    spdlog::info("stream '{}': worker caught up, accepting again", entry.id);
  }
  // Post() moves the task only when it succeeds, so it can be retried.
  if (entry.Post(limit, bytes, std::move(task))) return true;
  if (entry.stalled || config_.overload_wait_ms == 0) return false;
  // Stalled means stuck, not merely full: the stream's worker has been inside
  // one message for overload_wait_ms, or no worker finished anything for that
  // long. A stream whose queue is full while the workers run other streams
  // (a serial queue runs its whole queue per turn, so with more streams than
  // workers a turn can take longer than the wait) is only waiting for its
  // turn, and must lose nothing: the producers are held back meanwhile.
  const int64_t wait_ns = config_.overload_wait_ms * 1'000'000;
  auto all_progress = [this] {
    uint64_t sum = 0;
    std::lock_guard lock(streams_mu_);
    for (const auto& [id, e] : streams_) sum += e->taken.load(std::memory_order_relaxed);
    return sum;
  };
  uint64_t progress = all_progress();
  int64_t progress_ns = SteadyNowNs();
  // A full queue is let drain by a share (1/16 of its messages and bytes)
  // before this thread posts again, sleeping 250 us between looks: a producer
  // faster than the worker then wakes this thread once per burst of frames,
  // not once per frame (every wake-up costs the worker a share of the same 2
  // cores).
  const int resume_at = limit - std::max(1, limit / 16);
  for (int spin = 1; !stop_ingest_.load(std::memory_order_relaxed); ++spin) {
    std::this_thread::sleep_for(std::chrono::microseconds(spin == 1 ? 50 : 250));
    if (entry.QueuedAtMost(resume_at, 15.0 / 16) && entry.Post(limit, bytes, std::move(task))) return true;
    const int64_t now = SteadyNowNs();
    const int64_t busy_since = entry.busy_since_ns.load(std::memory_order_relaxed);
    if (busy_since != 0 && now - busy_since >= wait_ns) break;  // its worker is stuck in it
    if (spin % 4 == 0) {  // about every millisecond
      if (const uint64_t p = all_progress(); p != progress) {
        progress = p;
        progress_ns = now;
      }
    }
    if (now - progress_ns >= wait_ns) break;  // every worker is stuck
  }
  entry.stalled = true;
  spdlog::warn("stream '{}': worker stalled ({} messages queued for {} ms); rejecting its messages "
               "until it catches up",
               entry.id, limit, config_.overload_wait_ms);
  return false;
}

Daemon::Daemon(DaemonConfig config, SessionFactory factory)
    : config_(std::move(config)),
      factory_(std::move(factory)),
      context_(1),
      sweep_timer_(io_),
      ingest_watch_timer_(io_),
      workers_(static_cast<size_t>(std::max(1, config_.worker_threads))),
      solvers_(static_cast<size_t>(std::max(1, config_.solve_threads))),
      global_log_limiter_(config_.log_interval_ms * 1'000'000),
      ingest_watch_limiter_(config_.log_interval_ms * 1'000'000) {
  control_log_limiter_ = RateLimiter(config_.log_interval_ms * 1'000'000);
  processor_options_.reorder_frames = config_.reorder_frames;
  processor_options_.idle_timeout_ns = config_.idle_timeout_ms * 1'000'000;
  processor_options_.log_interval_ns = config_.log_interval_ms * 1'000'000;
  processor_options_.wait_for_late_solves = config_.late_solves == "wait";
  processor_options_.prepare_fits = config_.prepare_fits != 0;
  processor_options_.warm_lead_ns = int64_t{config_.warm_lead_us} * 1000;
  processor_options_.memory_budget = std::make_shared<MemoryBudget>(config_.MemoryBudgetBytes());
  processor_options_.queue_frames = config_.stream_queue_frames;
  processor_options_.memory_wait_ns = config_.memory_wait_ms * 1'000'000;
  const DaemonConfig copy = config_;
  processor_options_.session_options = [copy](double rate_hz) {
    return copy.SessionOptionsForRate(rate_hz);
  };
  // Background solves must never compete with the per-frame path: lower the
  // priority of every solve thread; raise the workers' if asked. One blocking
  // task per thread, so each thread of a pool takes exactly one.
  auto on_each_thread = [](boost::asio::thread_pool& pool, int threads, std::function<void()> fn) {
    auto latch = std::make_shared<std::latch>(threads);
    for (int i = 0; i < threads; ++i) {
      boost::asio::post(pool, [latch, fn] {
        fn();
        latch->arrive_and_wait();
      });
    }
  };
  on_each_thread(solvers_, std::max(1, config_.solve_threads), [] { (void)SetCurrentThreadNice(10); });
  if (config_.frame_threads_nice != 0) {
    on_each_thread(workers_, std::max(1, config_.worker_threads), [this] { RaiseFrameThread("worker"); });
  }
}

void Daemon::RaiseFrameThread(const char* which) {
  if (config_.frame_threads_nice == 0) return;
  if (Status s = SetCurrentThreadNice(config_.frame_threads_nice); !s.ok()) {
    if (!priority_warned_.exchange(true))
      spdlog::warn("{} thread: {} (frame-threads-nice needs CAP_SYS_NICE); going on at the default "
                   "priority",
                   which, s.message());
  }
}

Daemon::~Daemon() {
  if (started_ && !drained_) Drain();
}

Status Daemon::Start() {
  if (Status s = config_.Validate(); !s.ok()) return s;
  start_steady_ns_ = SteadyNowNs();
  zmq::socket_t publish;
  zmq::socket_t control;
  try {
    ingest_ = zmq::socket_t(context_, zmq::socket_type::pull);
    ingest_.set(zmq::sockopt::maxmsgsize, config_.max_message_bytes);
    ingest_.set(zmq::sockopt::rcvhwm, config_.ingest_hwm);
    ingest_.set(zmq::sockopt::linger, 0);
    publish = zmq::socket_t(context_, zmq::socket_type::pub);
    publish.set(zmq::sockopt::sndhwm, config_.publish_hwm);
    publish.set(zmq::sockopt::linger, kPublishLingerMs);
    control = zmq::socket_t(context_, zmq::socket_type::rep);
    control.set(zmq::sockopt::maxmsgsize, int64_t{kControlMaxMessageBytes});
    control.set(zmq::sockopt::linger, 0);
  } catch (const zmq::error_t& e) {
    return Status::Unavailable(std::string("cannot create sockets: ") + e.what());
  }
  if (Status s = SetUpSecurity(publish, control); !s.ok()) return s;
  if (Status s = Bind(ingest_, "ingest", config_.ingest_endpoint, &bound_ingest_); !s.ok()) return s;
  if (Status s = Bind(publish, "publish", config_.publish_endpoint, &bound_publish_); !s.ok()) return s;
  if (Status s = Bind(control, "control", config_.control_endpoint, &bound_control_); !s.ok()) return s;
  for (const std::string* e : {&config_.ingest_endpoint, &config_.publish_endpoint,
                               &config_.control_endpoint}) {
    if (!config_.curve_enabled() && IsNonLoopbackTcp(*e))
      spdlog::warn("'{}' is not a loopback address and the socket has no CURVE security: anyone "
                   "who can reach it can send or read frames",
                   *e);
  }

  publisher_ = std::make_unique<Publisher>(std::move(publish), config_.publish_queue_messages,
                                           [this] { RaiseFrameThread("publisher"); });
  publisher_->Start();
  ControlServer::Handlers handlers;
  handlers.status = [this](const std::string& id, mend::v1::StatusReply* reply) {
    return BuildStatus(id, reply);
  };
  handlers.reset = [this](const std::string& id) { return ResetStream(id); };
  handlers.authorize = [this](const mend::v1::ControlRequest& request, const std::string& user_id) {
    return AuthorizeControl(request, user_id);
  };
  control_ = std::make_unique<ControlServer>(std::move(control), std::move(handlers));
  control_->Start();
  StartIngestThread();
  started_ = true;
  spdlog::info("mendd {} listening: ingest {}, publish {}, control {}", kDaemonVersion, bound_ingest_,
               bound_publish_, bound_control_);
  spdlog::info("config: lookahead {} ms, window {} ms, method {}, late solves {}, idle timeout {} ms, "
               "reorder {} frames, max message {} bytes, {} workers, {} solve threads, frame "
               "threads nice {}",
               config_.lookahead_ms, config_.window_ms, config_.method, config_.late_solves,
               config_.idle_timeout_ms,
               config_.reorder_frames, config_.max_message_bytes, config_.worker_threads,
               config_.solve_threads, config_.frame_threads_nice);
  spdlog::info("memory: the streams' sessions and queues may hold {} MiB together{} (a 41-marker "
               "stream at this window and 120 Hz: about {} MiB)",
               processor_options_.memory_budget->limit() >> 20,
               config_.max_memory_mb > 0 ? "" : " (half the physical memory; --max-memory-mb)",
               [&]() -> uint64_t {
                 auto o = config_.SessionOptionsForRate(120.0);
                 if (!o.ok()) return 0;
                 return (MemoryShareOf(41, *o, processor_options_).total + (1u << 20) - 1) >> 20;
               }());
  if (config_.curve_enabled()) {
    spdlog::info("security: CURVE on every socket (server public key {}), {} client keys, {} admin "
                 "keys; resets: {}",
                 curve_public_key_, curve_clients_, curve_admins_,
                 reset_access_ == ResetAccess::kEveryone ? "any allowed client"
                 : reset_access_ == ResetAccess::kAdmins ? "admin keys only"
                                                          : "refused");
  } else {
    spdlog::info("security: plain sockets (no CURVE); resets: {}",
                 reset_access_ == ResetAccess::kEveryone ? "allowed" : "refused");
  }
  return Status::Ok();
}

Status Daemon::SetUpSecurity(zmq::socket_t& publish, zmq::socket_t& control) {
  const std::string& allow = config_.control_allow_reset;
  if (!config_.curve_enabled()) {
    reset_access_ = allow == "yes" || (allow == "auto" && IsLocalOnly(config_.control_endpoint))
                        ? ResetAccess::kEveryone
                        : ResetAccess::kNobody;
    return Status::Ok();
  }
  auto keys = LoadCurveSecurity(config_);
  if (!keys.ok()) return keys.status();
  admin_keys_ = keys->admins;
  curve_public_key_ = keys->server.public_key;
  curve_clients_ = keys->clients.size();
  curve_admins_ = keys->admins.size();
  reset_access_ = allow == "yes"    ? ResetAccess::kEveryone
                  : allow == "auto" ? ResetAccess::kAdmins
                                    : ResetAccess::kNobody;
  ZapHandler::Options zap;
  zap.log_interval_ns = config_.log_interval_ms * 1'000'000;
  zap.allowed["ingest"] = keys->clients;
  zap.allowed["publish"] = keys->clients;
  zap.allowed["control"] = keys->clients;
  zap.allowed["control"].insert(keys->admins.begin(), keys->admins.end());
  zap_ = std::make_unique<ZapHandler>(context_, std::move(zap));
  std::pair<zmq::socket_t*, const char*> sockets[] = {
      {&ingest_, "ingest"}, {&publish, "publish"}, {&control, "control"}};
  try {
    for (auto& [socket, domain] : sockets) {
      socket->set(zmq::sockopt::curve_server, true);
      socket->set(zmq::sockopt::curve_secretkey, keys->server.secret_key);
      socket->set(zmq::sockopt::zap_domain, domain);
    }
  } catch (const zmq::error_t& e) {
    return Status::Unavailable(std::string("cannot make the sockets CURVE servers: ") + e.what());
  }
  for (auto& [socket, domain] : sockets)
    if (Status s = zap_->Monitor(*socket, domain); !s.ok()) return s;
  // Before any bind: libzmq lets every CURVE client in while no handler is bound.
  return zap_->Start();
}

Status Daemon::AuthorizeControl(const mend::v1::ControlRequest& request, const std::string& user_id) {
  if (request.body_case() != mend::v1::ControlRequest::kReset) return Status::Ok();  // read-only
  bool allowed = false;
  std::string why;
  switch (reset_access_) {
    case ResetAccess::kEveryone: allowed = true; break;
    case ResetAccess::kAdmins:
      allowed = admin_keys_.count(user_id) > 0;
      why = admin_keys_.empty() ? "no admin key is configured (control-admin-keys)"
                                : "this client's key is not an admin key (control-admin-keys)";
      break;
    case ResetAccess::kNobody:
      why = config_.control_allow_reset == "no"
                ? "control-allow-reset is no"
                : "the control endpoint is not loopback and has no CURVE (control-allow-reset)";
      break;
  }
  if (allowed) return Status::Ok();
  {
    std::lock_guard lock(global_mu_);
    ++global_rejects_["reset_refused"];
  }
  uint64_t suppressed = 0;
  if (control_log_limiter_.Allow("reset_refused", SteadyNowNs(), &suppressed))
    spdlog::warn("control: refused a reset of stream '{}'{}: {}{}", request.reset().stream_id(),
                 user_id.empty() ? std::string() : " from client key " + user_id, why,
                 suppressed ? fmt::format(" ({} more since the last report)", suppressed) : "");
  return Status::FailedPrecondition("permission denied: resetting a stream is refused: " + why);
}

Status Daemon::Run(bool handle_signals, const std::function<void()>& on_ready) {
  if (!started_) return Status::FailedPrecondition("Daemon::Run before a successful Start");
  boost::asio::signal_set signals(io_);
  if (handle_signals) {
    signals.add(SIGINT);
    signals.add(SIGTERM);
    signals.async_wait([this](const boost::system::error_code& ec, int signal_number) {
      if (ec) return;
      spdlog::info("signal {} ({}): draining every stream", signal_number,
                   signal_number == SIGINT ? "SIGINT" : "SIGTERM");
      io_.stop();
    });
  }
  ScheduleSweep();
  if (config_.inline_frames) ScheduleIngestWatch();
  if (on_ready) on_ready();
  io_.run();
  signals.cancel();
  sweep_timer_.cancel();
  ingest_watch_timer_.cancel();
  Drain();
  if (drain_timed_out_)
    return Status::Unavailable("shutdown did not finish within drain-timeout-ms; a thread is stuck");
  return Status::Ok();
}

void Daemon::RequestStop() { io_.stop(); }

void Daemon::ScheduleSweep() {
  const int64_t period_ms = std::clamp<int64_t>(config_.idle_timeout_ms / 4, 10, 1000);
  sweep_timer_.expires_after(std::chrono::milliseconds(period_ms));
  sweep_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec) return;
    std::vector<std::shared_ptr<StreamEntry>> entries;
    {
      std::lock_guard lock(streams_mu_);
      for (auto& [id, e] : streams_) entries.push_back(e);
    }
    for (auto& e : entries) {
      // Not bounded by the stream queue: an idle check must reach a stream
      // whose queue is full too (it is cheap and at most one per period).
      auto self = e;
      e->serial->Post([self] { self->processor->OnIdleCheck(SteadyNowNs()); });
    }
    ScheduleSweep();
  });
}

void Daemon::StartIngestThread() {
  std::lock_guard lock(ingest_threads_mu_);
  std::erase_if(ingest_threads_, [](const std::unique_ptr<IngestThread>& t) {
    if (!t->done) return false;
    t->thread.join();  // it returned: only its last few instructions are left
    return true;
  });
  ++ingest_live_;
  auto* self = ingest_threads_.emplace_back(std::make_unique<IngestThread>()).get();
  self->thread = std::thread([this, self] {
    IngestLoop();
    std::lock_guard done(ingest_threads_mu_);
    self->done = true;
    --ingest_live_;
    ingest_threads_cv_.notify_all();
  });
}

void Daemon::ScheduleIngestWatch() {
  ingest_watch_timer_.expires_after(std::chrono::milliseconds(20));
  ingest_watch_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec) return;
    // The socket has been given up for a frame longer than a stream may keep
    // the others waiting (overload_wait_ms): a new ingest thread takes it.
    int64_t since = ingest_free_since_ns_.load(std::memory_order_relaxed);
    const int64_t limit_ns = std::max<int64_t>(config_.overload_wait_ms, 20) * 1'000'000;
    const int64_t now = SteadyNowNs();
    // The next takeover no sooner than limit_ns from now; and none if the
    // socket was taken back meanwhile (since changed to 0).
    if (since != 0 && now - since >= limit_ns && !stop_ingest_.load(std::memory_order_relaxed) &&
        ingest_free_since_ns_.compare_exchange_strong(since, now, std::memory_order_relaxed)) {
      ingest_takeovers_.fetch_add(1, std::memory_order_relaxed);
      uint64_t suppressed = 0;
      if (ingest_watch_limiter_.Allow("takeover", now, &suppressed))
        spdlog::warn("ingest: a frame has run on the ingest thread for over {} ms (a session is "
                     "slow or stuck); a new ingest thread reads the socket{}",
                     limit_ns / 1'000'000,
                     suppressed ? fmt::format(" ({} more since the last report)", suppressed) : "");
      StartIngestThread();
    }
    ScheduleIngestWatch();
  });
}

void Daemon::IngestLoop() {
  RaiseFrameThread("ingest");
  proto::IngestLimits limits;
  limits.max_message_bytes = static_cast<size_t>(config_.max_message_bytes);
  proto::IngestDecoder decoder(limits);
  proto::Ingest ingest;
  zmq::message_t message;
  std::unique_lock token(ingest_token_);
  ingest_free_since_ns_.store(0, std::memory_order_relaxed);
  bool leading = true;
  auto drain_ready = [&](size_t budget) {
    size_t n = 0;
    while (n < budget && leading) {
      zmq::recv_result_t got;
      try {
        got = ingest_.recv(message, zmq::recv_flags::dontwait);
      } catch (const zmq::error_t& e) {
        if (e.num() == ETERM) return false;
        spdlog::error("ingest socket: receive failed: {}", e.what());
        return false;
      }
      if (!got) return false;
      HandleIngest(message, &decoder, ingest, &token, &leading);
      ++n;
    }
    return leading;  // more may be waiting
  };
  while (leading && !stop_ingest_.load(std::memory_order_relaxed)) {
    // Wait for a message, or until the next warm is due (RunDueWarms runs it
    // up to the 1 ms resolution of the wait early: rounded up here).
    const int64_t next_warm_ns = RunDueWarms(&token, &leading);
    if (!leading) return;  // taken over while a warm ran
    int64_t wait_ms = 50;
    if (next_warm_ns > 0)
      wait_ms = std::clamp<int64_t>((next_warm_ns - kWarmResolutionNs - SteadyNowNs() + 999'999) / 1'000'000, 0, 50);
    try {
      zmq::pollitem_t items[] = {{ingest_.handle(), 0, ZMQ_POLLIN, 0}};
      zmq::poll(items, 1, std::chrono::milliseconds(wait_ms));
      if (!(items[0].revents & ZMQ_POLLIN)) continue;
    } catch (const zmq::error_t& e) {
      if (e.num() == ETERM) return;
      spdlog::error("ingest socket: poll failed: {}", e.what());
      continue;
    }
    drain_ready(1024);
  }
  if (!leading) return;  // another ingest thread reads the socket now
  // Shutdown: take what the producers already delivered, then stop.
  while (drain_ready(1 << 16)) {
  }
}

template <typename G>
bool Daemon::RunOffSocket(std::unique_lock<std::mutex>* token, bool* leading, G&& run) {
  ingest_free_since_ns_.store(SteadyNowNs(), std::memory_order_relaxed);
  token->unlock();
  run();
  if (!token->try_lock()) {
    *leading = false;  // taken over meanwhile
    return false;
  }
  ingest_free_since_ns_.store(0, std::memory_order_relaxed);
  return true;
}

int64_t Daemon::RunDueWarms(std::unique_lock<std::mutex>* token, bool* leading) {
  if (config_.warm_lead_us <= 0) return 0;
  int64_t next = 0;
  std::vector<std::shared_ptr<StreamEntry>> due;
  const int64_t now = SteadyNowNs();
  {
    std::lock_guard lock(streams_mu_);
    for (const auto& [id, e] : streams_) {
      const int64_t at = e->warm_due_ns.load(std::memory_order_relaxed);
      if (at == 0) continue;
      if (at - kWarmResolutionNs <= now) {
        due.push_back(e);
      } else if (next == 0 || at < next) {
        next = at;
      }
    }
  }
  for (const auto& e : due) {
    // Messages first: a warm would hold them up (another stream's frame
    // among them). The warms left stay due, and run once the messages are
    // handled, unless their own frames were among them.
    bool readable = false;
    try {
      readable = (ingest_.get(zmq::sockopt::events) & ZMQ_POLLIN) != 0;
    } catch (const zmq::error_t&) {
      return 0;  // the socket is closing: the loop sees it
    }
    if (readable) return now;
    // Not if a frame came meanwhile (it cleared or moved the time).
    int64_t at = e->warm_due_ns.load(std::memory_order_relaxed);
    if (at == 0 || at - kWarmResolutionNs > now ||
        !e->warm_due_ns.compare_exchange_strong(at, 0, std::memory_order_relaxed))
      continue;
    if (!e->serial->TryClaim()) continue;  // something of it queued or running
    // As for a frame run here: the socket given up meanwhile.
    if (!RunOffSocket(token, leading, [&] { e->WarmClaimed(); })) return 0;
  }
  return next;
}

void Daemon::HandleIngest(zmq::message_t& message, proto::IngestDecoder* decoder, proto::Ingest& ingest,
                          std::unique_lock<std::mutex>* token, bool* leading) {
  const int64_t receive_time_ns = RealtimeNowNs();
  const int64_t t0 = SteadyNowNs();
  messages_in_.fetch_add(1, std::memory_order_relaxed);
  if (message.more()) {
    // Ingest messages are single-part: swallow the rest and count it once.
    zmq::message_t part;
    while (message.more()) {
      if (!ingest_.recv(part, zmq::recv_flags::dontwait)) break;
      message.swap(part);
    }
    RejectGlobal("multipart", "a multi-part message on ingest (every message is one part)", "");
    return;
  }
  std::string_view cause;
  Status status = decoder->DecodeInto(message.data(), message.size(), &ingest, &cause);
  const int64_t decode_ns = SteadyNowNs() - t0;
  if (!status.ok()) {
    std::string id;
    if (cause != proto::reject::kMalformed && cause != proto::reject::kOversized) {
      mend::v1::IngestMessage parsed;
      if (parsed.ParseFromArray(message.data(), static_cast<int>(message.size())))
        id = StreamIdOf(parsed);
    }
    const std::string cause_name = cause.empty() ? std::string("malformed") : std::string(cause);
    RejectGlobal(cause_name, status.message(), id);
    return;
  }
  if (auto* frame = std::get_if<proto::IngestFrame>(&ingest)) {
    auto entry = FindStream(frame->stream_id);
    if (!entry) {
      RejectGlobal("unknown_stream",
                   "frame " + std::to_string(frame->frame.sequence) + " of stream '" +
                       frame->stream_id + "' before its description",
                   "");
      return;
    }
    IngestedFrame in;
    in.frame = std::move(frame->frame);
    in.epoch = frame->epoch;
    in.send_time_ns = frame->send_time_ns;
    in.receive_time_ns = receive_time_ns;
    in.decode_ns = decode_ns;
    in.invalid_values = frame->invalid_values;
    const uint64_t bytes = QueuedFrameBytes(in.frame.marker_count());
    auto task = [in = std::move(in)](StreamProcessor& p) mutable {
      p.OnFrame(std::move(in), SteadyNowNs());
    };
    if (config_.inline_frames && entry->serial->TryClaim()) {
      // Nothing of the stream queued or running: run it here (see daemon.h,
      // "Who runs a frame"), the socket given up meanwhile.
      RunOffSocket(token, leading, [&] {
        entry->RunClaimed(task);
        frames_run_by_ingest_.fetch_add(1, std::memory_order_relaxed);
      });
      return;
    }
    if (!PostOrWait(*entry, bytes, std::move(task))) {
      entry->metrics->AddReject("overloaded");
      uint64_t suppressed = 0;
      if (global_log_limiter_.Allow(entry->id + "/overloaded", SteadyNowNs(), &suppressed))
        spdlog::warn("stream '{}': rejected (overloaded): {} messages ({:.1f} of {:.1f} MiB) queued for its "
                     "worker{}",
                     entry->id, entry->queued.load(), entry->queued_bytes.load() / 1048576.0,
                     entry->QueueCapBytes() / 1048576.0,
                     suppressed ? fmt::format(" ({} more since the last report)", suppressed) : "");
    }
  } else if (auto* d = std::get_if<proto::Description>(&ingest)) {
    auto entry = FindStream(d->info.stream_id);
    if (!entry) entry = CreateStream(d->info.stream_id);
    if (!entry) return;
    const uint64_t bytes = DescriptionBytes(d->info);
    IngestedDescription desc{d->info, d->epoch};
    if (!PostOrWait(*entry, bytes, [desc = std::move(desc)](StreamProcessor& p) {
          p.OnDescription(desc, SteadyNowNs());
        }))
      entry->metrics->AddReject("overloaded");
  } else if (auto* end = std::get_if<proto::EndOfStream>(&ingest)) {
    auto entry = FindStream(end->stream_id);
    if (!entry) {
      RejectGlobal("unknown_stream", "end of stream '" + end->stream_id + "' before its description",
                   "");
      return;
    }
    const uint64_t epoch = end->epoch;
    const uint64_t last = end->last_sequence;
    if (!PostOrWait(*entry, kQueuedMessageBytes, [epoch, last](StreamProcessor& p) {
          p.OnEnd(epoch, last, SteadyNowNs());
        }))
      entry->metrics->AddReject("overloaded");
  }
}

void Daemon::RejectGlobal(const std::string& cause, const std::string& detail,
                          const std::string& stream_id) {
  std::shared_ptr<StreamEntry> entry = stream_id.empty() ? nullptr : FindStream(stream_id);
  if (entry) {
    entry->metrics->AddReject(cause);
  } else {
    std::lock_guard lock(global_mu_);
    ++global_rejects_[cause];
  }
  uint64_t suppressed = 0;
  const std::string key = (entry ? stream_id : std::string()) + "/" + cause;
  if (!global_log_limiter_.Allow(key, SteadyNowNs(), &suppressed)) return;
  const std::string more =
      suppressed ? fmt::format(" ({} more since the last report)", suppressed) : std::string();
  if (entry) {
    spdlog::warn("stream '{}': rejected ({}): {}{}", stream_id, cause, detail, more);
  } else {
    spdlog::warn("ingest: rejected ({}): {}{}", cause, detail, more);
  }
}

std::shared_ptr<Daemon::StreamEntry> Daemon::FindStream(const std::string& id) {
  std::lock_guard lock(streams_mu_);
  auto it = streams_.find(id);
  return it == streams_.end() ? nullptr : it->second;
}

std::shared_ptr<Daemon::StreamEntry> Daemon::CreateStream(const std::string& id) {
  std::lock_guard lock(streams_mu_);
  if (static_cast<int>(streams_.size()) >= config_.max_streams) {
    // Make room by forgetting a stream that ended (or else went idle) and has
    // nothing queued; its subscribers already got its StreamEnded.
    for (StreamState evictable : {StreamState::kEnded, StreamState::kIdle}) {
      auto it = std::find_if(streams_.begin(), streams_.end(), [&](const auto& e) {
        return e.second->queued.load() == 0 && e.second->metrics->Snapshot().state == evictable;
      });
      if (it == streams_.end()) continue;
      spdlog::info("stream '{}': forgotten to make room for '{}' (max-streams {})", it->first, id,
                   config_.max_streams);
      streams_.erase(it);
      break;
    }
  }
  if (static_cast<int>(streams_.size()) >= config_.max_streams) {
    std::lock_guard glock(global_mu_);
    ++global_rejects_["too_many_streams"];
    uint64_t suppressed = 0;
    if (global_log_limiter_.Allow("/too_many_streams", SteadyNowNs(), &suppressed))
      spdlog::warn("ingest: rejected (too_many_streams): description of '{}' with {} streams live", id,
                   streams_.size());
    return nullptr;
  }
  auto entry = std::make_shared<StreamEntry>(this, id);
  entry->processor =
      std::make_unique<StreamProcessor>(id, processor_options_, factory_, entry.get(), entry->metrics);
  streams_.emplace(id, entry);
  return entry;
}

namespace {
// Joins `pool` unless that takes past `deadline_ns` (a session or solve that
// never returns): then the joiner is left behind and false returned.
bool JoinBefore(boost::asio::thread_pool& pool, int64_t deadline_ns) {
  auto done = std::make_shared<std::promise<void>>();
  auto joined = done->get_future();
  std::thread joiner([&pool, done] {
    pool.join();
    done->set_value();
  });
  const auto wait = std::chrono::nanoseconds(std::max<int64_t>(0, deadline_ns - SteadyNowNs()));
  if (joined.wait_for(wait) != std::future_status::ready) {
    joiner.detach();
    return false;
  }
  joiner.join();
  return true;
}
}  // namespace

void Daemon::Drain() {
  if (drained_) return;
  drained_ = true;
  const int64_t deadline_ns = SteadyNowNs() + config_.drain_timeout_ms * 1'000'000;
  stop_ingest_.store(true);
  {
    // Every ingest thread returns within a poll (50 ms), or once the frame it
    // runs returns; one stuck in a session past the deadline is left behind.
    std::unique_lock lock(ingest_threads_mu_);
    const auto wait = std::chrono::nanoseconds(std::max<int64_t>(0, deadline_ns - SteadyNowNs()));
    if (!ingest_threads_cv_.wait_for(lock, wait, [&] { return ingest_live_ == 0; })) {
      drain_timed_out_ = true;
      spdlog::critical("an ingest thread did not stop within drain-timeout-ms {} (a session is stuck)",
                       config_.drain_timeout_ms);
      // Left behind as the pools' joiners are (JoinBefore); mendd exits 1.
      for (auto& t : ingest_threads_) {
        t->thread.detach();
        (void)t.release();  // still written by its thread when (if) it returns
      }
    } else {
      for (auto& t : ingest_threads_) t->thread.join();
    }
    ingest_threads_.clear();
  }
  if (control_) control_->Stop();
  // Let queued window solves finish (at most one per stream) rather than
  // abandon them: a stream waiting for a late solve (wait_for_late_solves)
  // must get it.
  if (!JoinBefore(solvers_, deadline_ns)) {
    drain_timed_out_ = true;
    spdlog::critical("a window solve did not finish within drain-timeout-ms {}", config_.drain_timeout_ms);
    solvers_.stop();
  }
  std::vector<std::shared_ptr<StreamEntry>> entries;
  {
    std::lock_guard lock(streams_mu_);
    for (auto& [id, e] : streams_) entries.push_back(e);
  }
  for (auto& e : entries) {
    auto self = e;
    e->serial->Post([self] { self->processor->OnShutdown(SteadyNowNs()); });
  }
  if (!JoinBefore(workers_, deadline_ns)) {
    // A session that never returns: publish what the others drained and give up.
    drain_timed_out_ = true;
    spdlog::critical("streams did not drain within drain-timeout-ms {} (a session is stuck); "
                     "publishing what the others drained",
                     config_.drain_timeout_ms);
  }
  if (publisher_) publisher_->Stop();
  uint64_t in = 0, out = 0;
  for (auto& e : entries) {
    const auto s = e->metrics->Snapshot();
    in += s.frames_in;
    out += s.frames_out;
  }
  spdlog::info("mendd stopped: {} streams, {} frames in, {} frames out, {} messages sent",
               entries.size(), in, out, publisher_ ? publisher_->messages_sent() : 0);
  try {
    ingest_.close();
  } catch (const zmq::error_t&) {
  }
  control_.reset();
  publisher_.reset();  // closes PUB; lingers so subscribers get the tail
  // Only now: a CURVE socket without a ZAP handler would let every client in.
  if (zap_) zap_->Stop();
}

Status Daemon::BuildStatus(const std::string& stream_id, mend::v1::StatusReply* reply) {
  std::vector<std::shared_ptr<StreamEntry>> entries;
  {
    std::lock_guard lock(streams_mu_);
    if (stream_id.empty()) {
      for (auto& [id, e] : streams_) entries.push_back(e);
    } else {
      auto it = streams_.find(stream_id);
      if (it == streams_.end()) return Status::NotFound("no stream '" + stream_id + "'");
      entries.push_back(it->second);
    }
  }
  reply->set_version(kDaemonVersion);
  reply->set_uptime_ns(SteadyNowNs() - start_steady_ns_);
  reply->set_messages_in(messages_in_.load());
  reply->set_frames_dropped_slow_subscribers(0);  // ZeroMQ PUB drops without telling (publisher.h)
  reply->set_memory_budget_bytes(processor_options_.memory_budget->limit());
  reply->set_memory_reserved_bytes(processor_options_.memory_budget->reserved());
  reply->set_memory_lingering_bytes(processor_options_.memory_budget->lingering());
  reply->set_frames_run_by_ingest(frames_run_by_ingest_.load(std::memory_order_relaxed));
  reply->set_ingest_takeovers(ingest_takeovers_.load(std::memory_order_relaxed));
  for (auto& e : entries) {
    StreamStatsSnapshot snapshot = e->metrics->Snapshot();
    snapshot.queue_bytes = e->queued_bytes.load(std::memory_order_relaxed);
    ToWire(snapshot, reply->add_streams());
  }
  std::map<std::string, uint64_t> rejects;
  {
    std::lock_guard lock(global_mu_);
    rejects = global_rejects_;
  }
  if (zap_) {
    for (const std::string& domain : zap_->domains()) {
      const ZapHandler::Counts c = zap_->counts(domain);
      if (c.refused) rejects["handshake_refused_" + domain] = c.refused;
      if (c.failed) rejects["handshake_failed_" + domain] = c.failed;
    }
  }
  for (const auto& [cause, count] : rejects) {
    auto* r = reply->add_rejects();
    r->set_cause(cause);
    r->set_count(count);
  }
  return Status::Ok();
}

Result<uint64_t> Daemon::ResetStream(const std::string& stream_id) {
  auto entry = FindStream(stream_id);
  if (!entry) return Status::NotFound("no stream '" + stream_id + "'");
  auto promise = std::make_shared<std::promise<uint64_t>>();
  auto future = promise->get_future();
  auto self = entry;
  self->serial->Post([self, promise] { promise->set_value(self->processor->OnReset(SteadyNowNs())); });
  if (future.wait_for(std::chrono::seconds(5)) != std::future_status::ready)
    return Status::Unavailable("stream '" + stream_id + "' did not answer the reset within 5 s");
  return future.get();
}

}  // namespace mend::server
