// The one worker pool of the suite: items [0, n) run on worker threads, their results come back
// to the calling thread in index order, and whatever an item throws (an avd::Error, a
// std::bad_alloc, a std::filesystem_error, anything) comes back as that item's failure instead
// of ending the process. The tools that batch clips (avd-synth, avd-build, avd-eval run) use it,
// each with its own policy for a failed item: stop the batch, or reject the item and go on.
//
// Bounded: a worker starts item i only while i < (items consumed) + ahead, so results waiting
// for a slow consumer (the dataset assembler) never pile up beyond `ahead` items.
#pragma once

#include <algorithm>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace avd {

struct ParallelOptions {
  int jobs = 0;      // worker threads; 0: one per hardware thread; never more than the items
  size_t ahead = 0;  // items started beyond the oldest not yet consumed; 0: 2 × workers
  int Workers(size_t items) const;
};

// The message of an exception: what() for std::exception (avd::Error included), else a note
// that it was not one.
std::string ExceptionMessage(const std::exception_ptr& error);

// One item's result, or the exception it threw.
template <class T>
class Outcome {
 public:
  Outcome() = default;
  explicit Outcome(T value) : value_(std::move(value)) {}
  explicit Outcome(std::exception_ptr error) : error_(std::move(error)) {}

  bool ok() const { return !error_; }
  const std::exception_ptr& error() const { return error_; }
  std::string message() const { return error_ ? ExceptionMessage(error_) : std::string(); }
  // The value; rethrows the item's exception when it failed.
  T& value() {
    if (error_) std::rethrow_exception(error_);
    return *value_;
  }

 private:
  std::optional<T> value_;
  std::exception_ptr error_;
};

// Runs `produce(i)` (returning T) for i in [0, n) on the pool and calls `consume(i, Outcome<T>&)`
// on this thread for i = 0, 1, ... in order, each as soon as it is done. `consume` returns false
// to stop: no further item starts, running ones finish, and ParallelOrdered returns. An
// exception thrown by `consume` stops the pool the same way and is rethrown here.
template <class T, class Produce, class Consume>
void ParallelOrdered(size_t n, const ParallelOptions& options, Produce produce, Consume consume) {
  if (n == 0) return;
  const int workers = options.Workers(n);
  const size_t ahead = options.ahead > 0 ? options.ahead : 2 * static_cast<size_t>(workers);
  std::mutex mu;
  std::condition_variable cv;
  std::vector<std::optional<Outcome<T>>> slots(n);
  size_t next = 0, consumed = 0;
  bool stop = false;
  auto work = [&] {
    while (true) {
      size_t i = 0;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return stop || next >= n || next < consumed + ahead; });
        if (stop || next >= n) return;
        i = next++;
      }
      Outcome<T> r;
      try {
        r = Outcome<T>(produce(i));
      } catch (...) {
        r = Outcome<T>(std::current_exception());
      }
      {
        std::lock_guard<std::mutex> lock(mu);
        slots[i] = std::move(r);
      }
      cv.notify_all();
    }
  };
  // Stops and joins the workers on every way out of this function.
  std::vector<std::thread> pool;
  struct Joiner {
    std::mutex& mu;
    std::condition_variable& cv;
    bool& stop;
    std::vector<std::thread>& pool;
    ~Joiner() {
      {
        std::lock_guard<std::mutex> lock(mu);
        stop = true;
      }
      cv.notify_all();
      for (std::thread& t : pool) t.join();
    }
  } joiner{mu, cv, stop, pool};
  for (int k = 0; k < workers; ++k) pool.emplace_back(work);
  for (size_t i = 0; i < n; ++i) {
    Outcome<T> r;
    {
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return slots[i].has_value(); });
      r = std::move(*slots[i]);
      slots[i].reset();
      consumed = i + 1;
    }
    cv.notify_all();
    if (!consume(i, r)) return;
  }
}

// Runs `fn(i)` for i in [0, n) on the pool; `on_done(i)` (optional) on this thread after each, in
// order. The first failure in index order stops the rest and is rethrown here, whatever its type.
template <class Fn, class OnDone>
void ParallelFor(size_t n, const ParallelOptions& options, Fn fn, OnDone on_done) {
  struct Done {};
  std::exception_ptr failure;
  ParallelOrdered<Done>(
      n, options,
      [&](size_t i) {
        fn(i);
        return Done{};
      },
      [&](size_t i, Outcome<Done>& r) {
        if (!r.ok()) {
          failure = r.error();
          return false;
        }
        on_done(i);
        return true;
      });
  if (failure) std::rethrow_exception(failure);
}
template <class Fn>
void ParallelFor(size_t n, const ParallelOptions& options, Fn fn) {
  ParallelFor(n, options, std::move(fn), [](size_t) {});
}

// Splits [0, n) into one contiguous chunk per worker (`threads` as ParallelOptions::jobs: 0, one
// per hardware thread) and runs `fn(begin, end)` for each on the pool; with one worker, or fewer
// than two items, on this thread. For work inside one item of a batch (one clip's frames): each
// chunk can keep its own scratch state, and the results, written to disjoint slots, are the same
// however it is split.
template <class Fn>
void ParallelChunks(size_t n, int threads, Fn fn) {
  ParallelOptions po;
  po.jobs = threads;
  const size_t chunks = n < 2 ? 1 : static_cast<size_t>(po.Workers(n));
  if (chunks == 1) {
    fn(size_t{0}, n);
    return;
  }
  ParallelFor(chunks, po, [&](size_t c) { fn(c * n / chunks, (c + 1) * n / chunks); });
}

}  // namespace avd
