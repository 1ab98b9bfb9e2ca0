// QTM label lists (Qualisys Track Manager's "label list" XML): marker names
// and the skeleton of rigid segments between them.
//
//   <QTM_Label_List_Ver_1.00>
//     <Trajectories>
//       <Trajectory><Name>LRFHD</Name><Color R="0" G="255" B="0"/></Trajectory> ...
//     </Trajectories>
//     <Bones>
//       <Bone><Index Low="1" High="2"/></Bone> ...
//     </Bones>
//   </QTM_Label_List_Ver_1.00>
//
// The labels are the <Name>s in document order. Each <Bone> is a pair of
// indices into that list. Which base the indices use is not written in the
// file: the shared 03_rolling_labels.xml uses 1..68 for its 68 names (its
// first bones, 1-2 1-4 2-3 3-4, are the square of the four head markers, and
// index 68 would not exist 0-based). kAuto therefore reads the indices as
// 0-based when some index is 0, and as 1-based otherwise; set the base
// explicitly when a file is known to differ. Bones come out 0-based with
// length_mm = 0 (unknown).
//
// The XML is read by a small scanner (elements, attributes, text, comments,
// <?...?> and <!...> declarations, CDATA, the five predefined entities and
// numeric character references), enough for QTM's files; it does not
// validate against a DTD. Malformed XML (unclosed or mismatched tags, bad
// attributes, unknown entities), a document that is not a label list, a
// trajectory name given twice, or bones outside the list or joining a marker
// to itself, are Corrupt with the file name and line. Linear in
// the text, no recursion (a fuzzing target).
#ifndef MEND_CLIENT_QTM_LABELS_H_
#define MEND_CLIENT_QTM_LABELS_H_

#include <string>
#include <string_view>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

enum class QtmBoneIndexBase {
  kAuto,  // 0-based if any index is 0, else 1-based (see above)
  kZero,
  kOne,
};

struct QtmLabelsOptions {
  QtmBoneIndexBase bone_index_base = QtmBoneIndexBase::kAuto;
  Status Validate() const;
};

struct QtmLabelList {
  std::vector<std::string> labels;
  std::vector<streaming::Bone> bones;  // 0-based indices into labels
  int index_base = 0;                  // the base the file's indices were read in (0 or 1)
};

Result<QtmLabelList> ReadQtmLabelsFromString(std::string_view text, std::string_view name,
                                             const QtmLabelsOptions& options = {});
Result<QtmLabelList> ReadQtmLabelsFile(const std::string& path,
                                       const QtmLabelsOptions& options = {});

// Sets motion->skeleton to the list's bones, matched by label name (the
// motion's marker order may differ from the list's). Returns the number of
// bones set. NotFound, naming the labels, if a bone's marker is not in the
// motion; InvalidArgument if both ends of a bone are the same motion marker
// (a list that names a marker twice); the motion is then unchanged.
Result<int> AttachSkeleton(const QtmLabelList& list, streaming::Motion* motion);

}  // namespace mend::client

#endif  // MEND_CLIENT_QTM_LABELS_H_
