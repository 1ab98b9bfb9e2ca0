// libFuzzer target: client/trc.h ReadTrcFromString on arbitrary text.
//
// Invariants beyond "no crash, no out-of-bounds read":
//   - a failure is a non-OK Status naming the file;
//   - a success is a consistent Motion (fuzz_check.h CheckMotionShape);
//   - writing it (WriteTrcToString writes numbers in their shortest exact
//     form) and reading that back gives the same recording bit for bit, and
//     writing again gives the same text. The writer may refuse only a rate of
//     0 or a label that is blank or holds a tab or line break.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "client/format_util.h"
#include "client/trc.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  constexpr char kName[] = "fuzz.trc";
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mend::Result<mend::streaming::Motion> read = mend::client::ReadTrcFromString(text, kName);
  if (!read.ok()) {
    mend::fuzz::CheckFailure(read.status(), kName);
    return 0;
  }
  const mend::streaming::Motion& m = *read;
  mend::fuzz::CheckMotionShape(m, "read");
  MEND_FUZZ_CHECK(m.skeleton.empty(), "TRC has no skeleton");

  bool writable = m.rate_hz > 0.0;
  for (const std::string& label : m.labels) {
    writable = writable && !mend::client::TrimWhitespace(label).empty() &&
               label.find_first_of("\t\r\n") == std::string::npos;
  }
  mend::Result<std::string> written = mend::client::WriteTrcToString(m, kName);
  MEND_FUZZ_CHECK(written.ok() == writable,
                  "writer " + std::string(written.ok() ? "accepted" : "refused") +
                      " the motion: " + written.status().message());
  if (!written.ok()) return 0;
  mend::Result<mend::streaming::Motion> again = mend::client::ReadTrcFromString(*written, kName);
  MEND_FUZZ_CHECK(again.ok(), "written TRC does not read back: " + again.status().message() +
                                  "\n" + written->substr(0, 2000));
  mend::fuzz::CheckSameMotion(m, *again, "TRC write/read");
  mend::Result<std::string> rewritten = mend::client::WriteTrcToString(*again, kName);
  MEND_FUZZ_CHECK(rewritten.ok() && *rewritten == *written, "TRC writer is not canonical");
  return 0;
}
