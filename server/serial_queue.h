// SerialQueue: one stream's tasks, run one at a time in the order they were
// given, on a thread pool, or by a caller that finds the queue idle and claims
// it (mendd's ingest thread runs a frame itself that way, without waking a
// worker: daemon.h, "Who runs a frame").
//
//   Post(task)   queues the task; the pool runs it after everything queued or
//                running before it.
//   TryClaim()   true when nothing is queued or running: the caller holds the
//                queue, runs its own task and then calls Release(); tasks
//                posted meanwhile wait for it and then go to the pool.
//
// The pool runs the tasks that were queued when its turn began, then, if more
// came, queues its next turn behind the other streams' (as an Asio strand does),
// so one busy stream does not hold a worker for ever.
//
// Thread safety: every method from any thread. Tasks run one at a time, each
// ordered after the one before (the queue's mutex orders them).
#ifndef MEND_SERVER_SERIAL_QUEUE_H_
#define MEND_SERVER_SERIAL_QUEUE_H_

#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <utility>

#include <boost/asio/post.hpp>
#include <boost/asio/thread_pool.hpp>

namespace mend::server {

class SerialQueue : public std::enable_shared_from_this<SerialQueue> {
 public:
  using Task = std::move_only_function<void()>;

  static std::shared_ptr<SerialQueue> Create(boost::asio::thread_pool::executor_type pool) {
    return std::shared_ptr<SerialQueue>(new SerialQueue(pool));
  }

  void Post(Task task) {
    {
      std::lock_guard lock(mu_);
      tasks_.push_back(std::move(task));
      if (active_) return;  // the holder hands them on
      active_ = true;
    }
    Schedule();
  }

  bool TryClaim() {
    std::lock_guard lock(mu_);
    if (active_ || !tasks_.empty()) return false;
    active_ = true;
    return true;
  }

  // After a TryClaim that returned true.
  void Release() {
    {
      std::lock_guard lock(mu_);
      if (tasks_.empty()) {
        active_ = false;
        return;
      }
    }
    Schedule();  // still active: the pool takes what came meanwhile
  }

  // Tasks waiting (not the one running).
  size_t queued() const {
    std::lock_guard lock(mu_);
    return tasks_.size();
  }

 private:
  explicit SerialQueue(boost::asio::thread_pool::executor_type pool) : pool_(pool) {}

  void Schedule() {
    boost::asio::post(pool_, [self = shared_from_this()] { self->Turn(); });
  }

  void Turn() {
    size_t n;
    {
      std::lock_guard lock(mu_);
      n = tasks_.size();
    }
    for (size_t i = 0; i < n; ++i) {
      Task task;
      {
        std::lock_guard lock(mu_);
        task = std::move(tasks_.front());
        tasks_.pop_front();
      }
      task();
    }
    {
      std::lock_guard lock(mu_);
      if (tasks_.empty()) {
        active_ = false;
        return;
      }
    }
    Schedule();
  }

  boost::asio::thread_pool::executor_type pool_;
  mutable std::mutex mu_;
  std::deque<Task> tasks_;
  bool active_ = false;  // a turn is queued or running, or a caller holds the queue
};

}  // namespace mend::server

#endif  // MEND_SERVER_SERIAL_QUEUE_H_
