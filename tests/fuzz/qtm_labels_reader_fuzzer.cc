// libFuzzer target: client/qtm_labels.h ReadQtmLabelsFromString on arbitrary
// text (the XML scanner, entities, the index-base rule, bone checks).
//
// Invariants beyond "no crash, no out-of-bounds read, no deep recursion":
//   - a failure is a non-OK Status naming the file;
//   - a success has non-empty trimmed labels, an index base of 0 or 1, and
//     bones inside the labels joining two different markers, length 0;
//   - reading again with the base kAuto chose, set explicitly, gives the same
//     list;
//   - the list written back as a minimal label-list XML (names escaped, 0-based
//     indices) reads as the same list;
//   - attaching the skeleton to a motion with the list's labels sets every
//     bone, each joining two different markers of the motion.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "client/format_util.h"
#include "client/qtm_labels.h"
#include "fuzz_check.h"

namespace {

using mend::client::QtmBoneIndexBase;
using mend::client::QtmLabelList;

std::string Escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string ToXml(const QtmLabelList& list) {
  std::string xml = "<QTM_Label_List_Ver_1.00>\n<Trajectories>\n";
  for (const std::string& l : list.labels) {
    xml += "<Trajectory><Name>" + Escape(l) + "</Name></Trajectory>\n";
  }
  xml += "</Trajectories>\n<Bones>\n";
  for (const mend::streaming::Bone& b : list.bones) {
    xml += "<Bone><Index Low=\"" + std::to_string(b.a) + "\" High=\"" + std::to_string(b.b) +
           "\"/></Bone>\n";
  }
  xml += "</Bones>\n</QTM_Label_List_Ver_1.00>\n";
  return xml;
}

void CheckSameList(const QtmLabelList& a, const QtmLabelList& b, const std::string& what) {
  MEND_FUZZ_CHECK(a.labels == b.labels, what + ": labels differ");
  MEND_FUZZ_CHECK(a.bones.size() == b.bones.size(), what + ": bone counts differ");
  for (size_t i = 0; i < a.bones.size(); ++i) {
    MEND_FUZZ_CHECK(a.bones[i].a == b.bones[i].a && a.bones[i].b == b.bones[i].b,
                    what + ": bone " + std::to_string(i) + " differs");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  constexpr char kName[] = "fuzz.xml";
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mend::Result<QtmLabelList> read = mend::client::ReadQtmLabelsFromString(text, kName);
  if (!read.ok()) {
    mend::fuzz::CheckFailure(read.status(), kName);
    return 0;
  }
  const QtmLabelList& list = *read;
  const int n = static_cast<int>(list.labels.size());
  MEND_FUZZ_CHECK(list.index_base == 0 || list.index_base == 1,
                  "index base " + std::to_string(list.index_base));
  for (const std::string& l : list.labels) {
    MEND_FUZZ_CHECK(!l.empty() && mend::client::TrimWhitespace(l).size() == l.size(),
                    "label '" + l + "' is empty or untrimmed");
  }
  for (const mend::streaming::Bone& b : list.bones) {
    MEND_FUZZ_CHECK(b.a >= 0 && b.a < n && b.b >= 0 && b.b < n && b.a != b.b,
                    "bone (" + std::to_string(b.a) + ", " + std::to_string(b.b) + ") for " +
                        std::to_string(n) + " labels");
    MEND_FUZZ_CHECK(b.length_mm == 0.0, "bone length " + std::to_string(b.length_mm));
  }

  mend::client::QtmLabelsOptions explicit_base;
  explicit_base.bone_index_base = list.index_base == 0 ? QtmBoneIndexBase::kZero
                                                       : QtmBoneIndexBase::kOne;
  mend::Result<QtmLabelList> same = mend::client::ReadQtmLabelsFromString(text, kName,
                                                                          explicit_base);
  MEND_FUZZ_CHECK(same.ok(), "explicit base fails: " + same.status().message());
  CheckSameList(list, *same, "explicit base");

  mend::client::QtmLabelsOptions zero;
  zero.bone_index_base = QtmBoneIndexBase::kZero;
  const std::string xml = ToXml(list);
  mend::Result<QtmLabelList> again = mend::client::ReadQtmLabelsFromString(xml, kName, zero);
  MEND_FUZZ_CHECK(again.ok(), "rewritten list does not read: " + again.status().message());
  CheckSameList(list, *again, "write/read");

  mend::streaming::Motion motion;
  motion.labels = list.labels;
  motion.Resize(1, n);
  mend::Result<int> attached = mend::client::AttachSkeleton(list, &motion);
  MEND_FUZZ_CHECK(attached.ok(), "AttachSkeleton to the list's own labels fails: " +
                                     attached.status().message());
  MEND_FUZZ_CHECK(*attached == static_cast<int>(list.bones.size()),
                  std::to_string(*attached) + " of " + std::to_string(list.bones.size()) +
                      " bones attached");
  for (const mend::streaming::Bone& b : motion.skeleton) {
    MEND_FUZZ_CHECK(b.a >= 0 && b.a < n && b.b >= 0 && b.b < n && b.a != b.b,
                    "attached bone (" + std::to_string(b.a) + ", " + std::to_string(b.b) + ")");
  }
  return 0;
}
