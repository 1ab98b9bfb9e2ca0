// Invariant checks shared by the libFuzzer targets in tests/fuzz/.
//
// A fuzzer that only waits for a crash finds memory errors; these checks turn
// a wrong answer (a motion whose mask disagrees with its positions, a decoded
// frame that re-encodes to something else) into a crash libFuzzer records,
// with a message saying which invariant broke. They are active in every build
// (not assert()), because the fuzz build is the only place they run.
#ifndef MEND_TESTS_FUZZ_FUZZ_CHECK_H_
#define MEND_TESTS_FUZZ_FUZZ_CHECK_H_

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::fuzz {

[[noreturn]] inline void Fail(const char* file, int line, const char* what,
                              const std::string& detail) {
  std::fprintf(stderr, "%s:%d: fuzz invariant failed: %s\n  %s\n", file, line, what,
               detail.c_str());
  std::abort();
}

#define MEND_FUZZ_CHECK(cond, detail)                                    \
  do {                                                                   \
    if (!(cond)) ::mend::fuzz::Fail(__FILE__, __LINE__, #cond, (detail)); \
  } while (0)

// Bit-for-bit equality of two doubles (so NaN == NaN and -0 != +0).
inline bool SameBits(double a, double b) {
  return std::memcmp(&a, &b, sizeof(double)) == 0;
}

// What every reader promises about a Motion it returns (streaming/motion.h):
// frames x 3*markers positions, frames x markers mask, one label per marker,
// finite positions, 0 under every missing marker, a finite rate >= 0, bones
// inside the labels.
inline void CheckMotionShape(const streaming::Motion& m, const std::string& who) {
  const long frames = m.position_mm.rows();
  const long markers = static_cast<long>(m.labels.size());
  MEND_FUZZ_CHECK(m.position_mm.cols() == 3 * markers,
                  who + ": " + std::to_string(m.position_mm.cols()) + " position columns for " +
                      std::to_string(markers) + " labels");
  MEND_FUZZ_CHECK(m.observed.rows() == frames && m.observed.cols() == markers,
                  who + ": mask " + std::to_string(m.observed.rows()) + "x" +
                      std::to_string(m.observed.cols()) + " for " + std::to_string(frames) +
                      " frames x " + std::to_string(markers) + " markers");
  MEND_FUZZ_CHECK(std::isfinite(m.rate_hz) && m.rate_hz >= 0.0,
                  who + ": rate " + std::to_string(m.rate_hz));
  for (long f = 0; f < frames; ++f) {
    for (long k = 0; k < markers; ++k) {
      for (int c = 0; c < 3; ++c) {
        const double v = m.position_mm(f, 3 * k + c);
        MEND_FUZZ_CHECK(std::isfinite(v), who + ": non-finite position at frame " +
                                              std::to_string(f) + " marker " + std::to_string(k));
        MEND_FUZZ_CHECK(m.observed(f, k) || v == 0.0,
                        who + ": missing marker " + std::to_string(k) + " at frame " +
                            std::to_string(f) + " holds " + std::to_string(v) + ", not 0");
      }
    }
  }
  for (const streaming::Bone& b : m.skeleton) {
    MEND_FUZZ_CHECK(b.a >= 0 && b.a < markers && b.b >= 0 && b.b < markers,
                    who + ": bone (" + std::to_string(b.a) + ", " + std::to_string(b.b) +
                        ") outside " + std::to_string(markers) + " markers");
  }
}

// A failed read must say why, and never as OK.
inline void CheckFailure(const Status& s, const std::string& name) {
  MEND_FUZZ_CHECK(!s.ok(), "failed Result holds an OK status");
  MEND_FUZZ_CHECK(!s.message().empty(), "error without a message");
  MEND_FUZZ_CHECK(s.message().rfind(name, 0) == 0,
                  "error does not name the file '" + name + "': " + s.message());
}

// Two motions are the same recording: labels, rate, mask, and the positions
// under the mask bit for bit.
inline void CheckSameMotion(const streaming::Motion& a, const streaming::Motion& b,
                            const std::string& what) {
  MEND_FUZZ_CHECK(a.labels == b.labels, what + ": labels differ");
  MEND_FUZZ_CHECK(SameBits(a.rate_hz, b.rate_hz),
                  what + ": rate " + std::to_string(a.rate_hz) + " vs " + std::to_string(b.rate_hz));
  MEND_FUZZ_CHECK(a.position_mm.rows() == b.position_mm.rows(),
                  what + ": " + std::to_string(a.position_mm.rows()) + " vs " +
                      std::to_string(b.position_mm.rows()) + " frames");
  MEND_FUZZ_CHECK((a.observed == b.observed).all(), what + ": masks differ");
  for (long f = 0; f < a.position_mm.rows(); ++f) {
    for (long k = 0; k < a.observed.cols(); ++k) {
      if (!a.observed(f, k)) continue;
      for (int c = 0; c < 3; ++c) {
        MEND_FUZZ_CHECK(SameBits(a.position_mm(f, 3 * k + c), b.position_mm(f, 3 * k + c)),
                        what + ": position differs at frame " + std::to_string(f) + " marker " +
                            std::to_string(k));
      }
    }
  }
}

}  // namespace mend::fuzz

#endif  // MEND_TESTS_FUZZ_FUZZ_CHECK_H_
