// SessionMemoryBytes against what a session was measured to hold: the peak
// resident memory a fresh process gains while one session takes an
// articulated body's frames with gaps, its window solves run inline (their
// working memory on top of the session's, as on the daemon's solver thread).
// The estimate must bound the measurement and stay within 2x of it.
#include <sys/prctl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include <gtest/gtest.h>

#include "streaming/session.h"
#include "tests/streaming/articulated_test_util.h"
#include "tests/under_sanitizer.h"

namespace mend::streaming {
namespace {

using mend::testing::kUnderSanitizer;

double PeakRssBytes() {
  struct rusage u {};
  getrusage(RUSAGE_SELF, &u);
  return 1024.0 * static_cast<double>(u.ru_maxrss);  // Linux: KiB
}

struct Case {
  int segments;
  int per_segment;
  int window;
  int lookahead;
  SessionMethod method;
  int frames;
};

SessionOptions OptionsOf(const Case& c) {
  SessionOptions o;
  o.window_frames = c.window;
  o.lookahead_frames = c.lookahead;
  o.method = c.method;
  return o;
}

// Runs the case in this process; returns the peak resident bytes it added.
double Run(const Case& c);

// Run(c), after a tiny session of the same method, so that the code's pages
// (and the allocator's first arena) are resident before the measurement
// starts: a fresh process has not touched them yet.
double Measure(const Case& c) {
  Run(Case{2, 4, 32, c.lookahead > 0 ? 8 : 0, c.method, 200});
  return Run(c);
}

double Run(const Case& c) {
  const int markers = c.segments * c.per_segment;
  const auto body = testing::ArticulatedBody(c.frames, c.segments, c.per_segment, 7);
  StreamInfo info;
  info.stream_id = "memory";
  info.rate_hz = 120;
  for (int m = 0; m < markers; ++m) info.labels.push_back("m" + std::to_string(m));
  const SessionOptions o = OptionsOf(c);
  // Everything above is the test's own; the session's memory is what follows.
  const double before = PeakRssBytes();
  auto made = Session::Create(info, o);
  if (!made.ok()) return -1;
  Session& session = *made.value();
  std::vector<RepairedFrame> ready;
  for (int n = 0; n < c.frames; ++n) {
    Frame f;
    f.sequence = static_cast<uint64_t>(n);
    f.capture_time_ns = static_cast<int64_t>(n) * 8'333'333;
    f.position_mm = body.x.row(n).transpose();
    f.observed.assign(static_cast<size_t>(markers), 1);
    // Gaps of 40 frames, a different marker set every 40 frames, about 8% of
    // the markers at a time: fits, carries and a full lookahead.
    for (int m = 0; m < markers; ++m)
      if ((m * 7 + n / 40) % 13 == 0) {
        f.observed[static_cast<size_t>(m)] = 0;
        f.position_mm.segment<3>(3 * m).setZero();
      }
    ready.clear();
    if (!session.Push(f, &ready).ok()) return -1;
    if (auto job = session.TakeWindowSolve()) {
      job->Run();
      session.AdoptWindowSolve(std::move(job));
    }
    session.Prepare();  // as mendd does between frames ...
    session.Warm();     // ... and before the next one
  }
  return PeakRssBytes() - before;
}

// The measurement runs in a fresh process (this test binary again, running
// only SessionMemoryChild.DISABLED_Measure): a fork of a process that has
// run other tests inherits their freed heap, which a session then reuses
// without its resident memory growing.
TEST(SessionMemoryChild, DISABLED_Measure) {
  const char* spec = std::getenv("MEND_SESSION_MEMORY_CASE");
  if (!spec) GTEST_SKIP() << "run by SessionMemoryTest";
  // Small pages only: on a machine whose transparent huge pages are always on,
  // the heap would grow by 2 MiB pages and the RSS measure the page size.
  prctl(PR_SET_THP_DISABLE, 1, 0, 0, 0);
  Case c{};
  int method = 0;
  ASSERT_EQ(std::sscanf(spec, "%d %d %d %d %d %d", &c.segments, &c.per_segment, &c.window, &c.lookahead, &method,
                        &c.frames),
            6);
  c.method = method ? SessionMethod::kGlobal : SessionMethod::kLocal;
  std::printf("MEASURED %.0f\n", Measure(c));
}

class SessionMemoryTest : public ::testing::TestWithParam<Case> {};

TEST_P(SessionMemoryTest, EstimateBoundsTheMeasuredPeakWithin2x) {
  if (kUnderSanitizer) GTEST_SKIP() << "the sanitizer's shadow memory and quarantine are in the RSS";
  const Case c = GetParam();
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  ASSERT_GT(n, 0);
  self[n] = 0;
  const std::string command = "MEND_SESSION_MEMORY_CASE='" + std::to_string(c.segments) + " " +
                              std::to_string(c.per_segment) + " " + std::to_string(c.window) + " " +
                              std::to_string(c.lookahead) + " " +
                              std::to_string(c.method == SessionMethod::kGlobal ? 1 : 0) + " " +
                              std::to_string(c.frames) + "' '" + self +
                              "' --gtest_filter=SessionMemoryChild.DISABLED_Measure --gtest_also_run_disabled_tests";
  FILE* child = popen(command.c_str(), "r");
  ASSERT_NE(child, nullptr);
  double measured = -1;
  char line[512];
  while (std::fgets(line, sizeof line, child)) std::sscanf(line, "MEASURED %lf", &measured);
  ASSERT_EQ(pclose(child), 0) << command;
  ASSERT_GT(measured, 0) << "the child measured nothing: " << command;

  const double estimate = static_cast<double>(SessionMemoryBytes(c.segments * c.per_segment, OptionsOf(c)));
  std::printf("MEMORY markers %d window %d lookahead %d %s: measured %.2f MB, estimate %.2f MB (%.2fx)\n",
              c.segments * c.per_segment, c.window, c.lookahead, SessionMethodName(c.method), measured / 1e6,
              estimate / 1e6, estimate / measured);
  EXPECT_GE(estimate, measured);
  EXPECT_LE(estimate, 2.0 * measured);
}

INSTANTIATE_TEST_SUITE_P(
    Sizes, SessionMemoryTest,
    ::testing::Values(Case{8, 5, 1200, 30, SessionMethod::kLocal, 2400},    // 40 markers, mendd's window
                      Case{8, 5, 240, 30, SessionMethod::kLocal, 1000},     // 40 markers, short window
                      Case{20, 10, 600, 0, SessionMethod::kLocal, 1200},    // 200: no chunk pair sums
                      Case{8, 5, 240, 30, SessionMethod::kGlobal, 600}),    // soft-impute's working memory
    [](const ::testing::TestParamInfo<Case>& info) {
      const Case& c = info.param;
      return std::string(SessionMethodName(c.method)) + "_" + std::to_string(c.segments * c.per_segment) +
             "_markers_window_" + std::to_string(c.window);
    });

// The estimate's growth: linear in the window, quadratic in the markers
// beyond where the pair statistics dominate.
TEST(SessionMemoryBytes, GrowsWithWindowAndMarkers) {
  SessionOptions o;
  const size_t base = SessionMemoryBytes(41, o);
  o.window_frames = 2400;
  const size_t longer = SessionMemoryBytes(41, o);
  EXPECT_GT(longer, base + base / 2);
  EXPECT_LT(longer, 3 * base);
  o.window_frames = 1200;
  // 4096 markers (the decoder's limit): the M^2 pair statistics alone are
  // hundreds of MB; the estimate must say so, not overflow.
  const size_t huge = SessionMemoryBytes(4096, o);
  EXPECT_GT(huge, size_t{500} << 20);
  EXPECT_LT(huge, size_t{8} << 30);
  o.method = SessionMethod::kGlobal;
  EXPECT_GT(SessionMemoryBytes(4096, o), huge);
}

// A running solve's part: its window's chunks, its model and its working
// memory; less than the whole session (no ring, scan copy or tracks), and a
// good part of it at many markers (the pair statistics).
TEST(WindowSolveMemoryBytes, IsThePartOfTheSessionASolveHolds) {
  SessionOptions o;
  for (int markers : {5, 41, 600, 4096}) {
    const size_t session = SessionMemoryBytes(markers, o), solve = WindowSolveMemoryBytes(markers, o);
    SCOPED_TRACE(markers);
    EXPECT_LT(solve, session);
    EXPECT_GT(solve, session / 5);
  }
  EXPECT_GT(WindowSolveMemoryBytes(4096, o), SessionMemoryBytes(4096, o) / 3);
  const size_t base = WindowSolveMemoryBytes(41, o);
  o.window_frames *= 2;
  EXPECT_GT(WindowSolveMemoryBytes(41, o), base + base / 2);
}

}  // namespace
}  // namespace mend::streaming
