#include "libavd/core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <new>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "libavd/core/error.h"

namespace avd {
namespace {

TEST(ParallelOrdered, ResultsComeInIndexOrder) {
  std::vector<size_t> seen;
  ParallelOrdered<size_t>(
      50, {.jobs = 4},
      [](size_t i) {
        // Later items finish first: order must come from the pool, not from timing.
        std::this_thread::sleep_for(std::chrono::microseconds(50 * (50 - i)));
        return i * i;
      },
      [&](size_t i, Outcome<size_t>& r) {
        EXPECT_EQ(r.value(), i * i);
        seen.push_back(i);
        return true;
      });
  ASSERT_EQ(seen.size(), 50u);
  for (size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], i);
}

// Whatever a worker throws comes back as that item's failure; the other items still run.
TEST(ParallelOrdered, EveryExceptionIsAnItemFailure) {
  std::vector<std::string> messages(6);
  std::vector<bool> ok(6);
  ParallelOrdered<int>(
      6, {.jobs = 3},
      [](size_t i) -> int {
        if (i == 1) throw std::bad_alloc();
        if (i == 2) throw std::out_of_range("index 9 of 3");
        if (i == 3) throw Error("dataset.build", "clip.MOV: truncated");
        if (i == 4) throw 42;  // not even a std::exception
        return static_cast<int>(i);
      },
      [&](size_t i, Outcome<int>& r) {
        ok[i] = r.ok();
        messages[i] = r.message();
        return true;
      });
  EXPECT_TRUE(ok[0]);
  EXPECT_TRUE(ok[5]);
  EXPECT_FALSE(ok[1]);
  EXPECT_NE(messages[1].find("bad_alloc"), std::string::npos) << messages[1];
  EXPECT_EQ(messages[2], "index 9 of 3");
  EXPECT_EQ(messages[3], "dataset.build: clip.MOV: truncated");
  EXPECT_FALSE(ok[4]);
  EXPECT_NE(messages[4], "");
}

TEST(ParallelOrdered, StoppingStartsNoMoreItems) {
  std::atomic<int> started{0};
  size_t last = 0;
  ParallelOrdered<int>(
      1000, {.jobs = 2, .ahead = 4},
      [&](size_t) {
        ++started;
        return 0;
      },
      [&](size_t i, Outcome<int>&) {
        last = i;
        return i < 10;
      });
  EXPECT_EQ(last, 10u);
  // Items 0..10 were consumed; at most `ahead` more can have started.
  EXPECT_LE(started.load(), 11 + 4);
}

// The bound: a worker never runs more than `ahead` items past the consumer.
TEST(ParallelOrdered, WorkersStayWithinAheadOfTheConsumer) {
  std::atomic<size_t> consumed{0};
  std::atomic<size_t> worst{0};
  ParallelOrdered<int>(
      200, {.jobs = 4, .ahead = 3},
      [&](size_t i) {
        const size_t lead = i - std::min(i, consumed.load());
        size_t w = worst.load();
        while (lead > w && !worst.compare_exchange_weak(w, lead)) {
        }
        return 0;
      },
      [&](size_t i, Outcome<int>&) {
        consumed = i + 1;
        return true;
      });
  EXPECT_LT(worst.load(), 3u + 1);
}

TEST(ParallelOrdered, ConsumerExceptionStopsAndIsRethrown) {
  EXPECT_THROW(ParallelOrdered<int>(
                   100, {.jobs = 2}, [](size_t) { return 1; },
                   [](size_t i, Outcome<int>&) -> bool {
                     if (i == 5) throw std::runtime_error("disk full");
                     return true;
                   }),
               std::runtime_error);
}

TEST(ParallelFor, FirstFailureInOrderIsRethrownWhateverItsType) {
  std::vector<int> done(20, 0);
  try {
    ParallelFor(
        20, {.jobs = 4},
        [&](size_t i) {
          if (i == 7) throw std::out_of_range("seven");
          if (i == 12) throw std::bad_alloc();
          done[i] = 1;
        },
        [](size_t) {});
    FAIL() << "no exception";
  } catch (const std::out_of_range& e) {
    EXPECT_STREQ(e.what(), "seven");
  }
  for (int i = 0; i < 7; ++i) EXPECT_EQ(done[static_cast<size_t>(i)], 1) << i;
}

TEST(ParallelFor, ZeroItemsAndOneJob) {
  int calls = 0;
  ParallelFor(0, {}, [&](size_t) { ++calls; });
  EXPECT_EQ(calls, 0);
  std::vector<size_t> order;
  ParallelFor(
      5, {.jobs = 1}, [](size_t) {}, [&](size_t i) { order.push_back(i); });
  EXPECT_EQ(order, (std::vector<size_t>{0, 1, 2, 3, 4}));
}

// ParallelChunks: the chunks cover [0, n) exactly once, contiguous, one per worker at most;
// one worker (or fewer than two items) runs the whole range on the calling thread.
TEST(ParallelChunks, CoverEveryItemOnceInContiguousRanges) {
  for (const int threads : {1, 2, 3, 0}) {
    for (const size_t n : {size_t{0}, size_t{1}, size_t{2}, size_t{7}, size_t{100}}) {
      std::vector<std::atomic<int>> hits(n);
      std::atomic<int> calls{0};
      std::atomic<bool> other_thread{false};
      const std::thread::id me = std::this_thread::get_id();
      ParallelChunks(n, threads, [&](size_t begin, size_t end) {
        ASSERT_LE(begin, end);
        ++calls;
        if (std::this_thread::get_id() != me) other_thread = true;
        for (size_t i = begin; i < end; ++i) ++hits[i];
      });
      for (size_t i = 0; i < n; ++i) EXPECT_EQ(hits[i], 1) << threads << " threads, item " << i;
      EXPECT_GE(calls, 1);
      EXPECT_LE(calls, static_cast<int>(std::max<size_t>(n, 1)));
      if (threads == 1 || n < 2) {
        EXPECT_EQ(calls, 1);
        EXPECT_FALSE(other_thread) << threads << " threads, " << n << " items";
      }
      if (threads == 3 && n >= 3) {
        EXPECT_EQ(calls, 3);
      }
    }
  }
}

}  // namespace
}  // namespace avd
