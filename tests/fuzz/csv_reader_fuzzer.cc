// libFuzzer target: client/csv.h ReadCsvFromString on arbitrary text.
//
// Invariants beyond "no crash, no out-of-bounds read":
//   - a failure is a non-OK Status naming the file;
//   - a success is a consistent Motion (fuzz_check.h CheckMotionShape), with
//     rate 0 exactly when there are fewer than 2 frames;
//   - writing it and reading that back gives the same labels, mask and
//     positions bit for bit (the writer prints shortest exact numbers) and the
//     same rate (the reader rounds the recovered rate to 9 digits, which a
//     rate it produced survives), and writing again gives the same text. The
//     writer may refuse only a rate of 0 or a label it cannot write.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "client/csv.h"
#include "client/format_util.h"
#include "fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  constexpr char kName[] = "fuzz.csv";
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mend::Result<mend::streaming::Motion> read = mend::client::ReadCsvFromString(text, kName);
  if (!read.ok()) {
    mend::fuzz::CheckFailure(read.status(), kName);
    return 0;
  }
  const mend::streaming::Motion& m = *read;
  mend::fuzz::CheckMotionShape(m, "read");
  MEND_FUZZ_CHECK(m.skeleton.empty(), "CSV has no skeleton");
  MEND_FUZZ_CHECK((m.frame_count() < 2) == (m.rate_hz == 0.0),
                  std::to_string(m.frame_count()) + " frames with rate " +
                      std::to_string(m.rate_hz));

  bool writable = m.rate_hz > 0.0;
  for (const std::string& l : m.labels) {
    writable = writable && !l.empty() && mend::client::TrimWhitespace(l).size() == l.size() &&
               l.find_first_of(",\"\r\n") == std::string::npos;
  }
  mend::Result<std::string> written = mend::client::WriteCsvToString(m, kName);
  MEND_FUZZ_CHECK(written.ok() == writable,
                  "writer " + std::string(written.ok() ? "accepted" : "refused") +
                      " the motion: " + written.status().message());
  if (!written.ok()) return 0;
  mend::Result<mend::streaming::Motion> again = mend::client::ReadCsvFromString(*written, kName);
  MEND_FUZZ_CHECK(again.ok(), "written CSV does not read back: " + again.status().message() +
                                  "\n" + written->substr(0, 2000));
  mend::fuzz::CheckSameMotion(m, *again, "CSV write/read");
  mend::Result<std::string> rewritten = mend::client::WriteCsvToString(*again, kName);
  MEND_FUZZ_CHECK(rewritten.ok() && *rewritten == *written, "CSV writer is not canonical");
  return 0;
}
