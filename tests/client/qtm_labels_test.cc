#include "client/qtm_labels.h"

#include <gtest/gtest.h>

#include "client/c3d.h"
#include "tests/client/format_test_util.h"

namespace mend::client {
namespace {

using testing::ReadAll;
using testing::SharedData;

QtmLabelList MustRead(const QtmLabelsOptions& options = {}) {
  auto list = ReadQtmLabelsFile(SharedData("03_rolling_labels.xml"), options);
  EXPECT_TRUE(list.ok()) << list.status().ToString();
  return list.ok() ? std::move(*list) : QtmLabelList{};
}

TEST(QtmLabels, Reads68NamesAndTheirBones) {
  const QtmLabelList list = MustRead();
  ASSERT_EQ(list.labels.size(), 68u);
  EXPECT_EQ(list.labels.front(), "LRFHD");
  EXPECT_EQ(list.labels[50], "LR-SK1");
  EXPECT_EQ(list.labels.back(), "LL_HME");
  ASSERT_EQ(list.bones.size(), 68u);
  EXPECT_EQ(list.index_base, 1);
  // The first four bones are the square of the head markers.
  EXPECT_EQ(list.bones[0].a, 0);
  EXPECT_EQ(list.bones[0].b, 1);
  EXPECT_EQ(list.labels[size_t(list.bones[1].b)], "LRBHD");
  // "17-68": the left elbow's lateral and medial epicondyles.
  const auto& elbow = list.bones[21];
  EXPECT_EQ(list.labels[size_t(elbow.a)], "LL_HLE");
  EXPECT_EQ(list.labels[size_t(elbow.b)], "LL_HME");
  for (const auto& b : list.bones) {
    EXPECT_GE(b.a, 0);
    EXPECT_LT(b.b, 68);
    EXPECT_NE(b.a, b.b);
    EXPECT_EQ(b.length_mm, 0.0);
  }
}

TEST(QtmLabels, ZeroBasedReadingOfTheSharedListIsOutOfRange) {
  auto list = ReadQtmLabelsFile(SharedData("03_rolling_labels.xml"),
                                QtmLabelsOptions{QtmBoneIndexBase::kZero});
  ASSERT_FALSE(list.ok());
  EXPECT_NE(list.status().message().find("17-68 is outside the 68 trajectories"),
            std::string::npos)
      << list.status().message();
}

TEST(QtmLabels, NamesMatchTheRecordingAndTheSkeletonAttaches) {
  auto motion = ReadC3dFile(SharedData("03_rolling.c3d"));
  ASSERT_TRUE(motion.ok());
  const QtmLabelList list = MustRead();
  EXPECT_EQ(list.labels, motion->labels);
  auto bones = AttachSkeleton(list, &*motion);
  ASSERT_TRUE(bones.ok()) << bones.status().ToString();
  EXPECT_EQ(*bones, 68);
  EXPECT_EQ(motion->skeleton.size(), 68u);
}

TEST(QtmLabels, AttachSkeletonNamesMarkersTheMotionLacks) {
  const QtmLabelList list = MustRead();
  streaming::Motion m;
  m.Resize(1, 2);
  m.labels = {"LRFHD", "LLFHD"};
  auto bones = AttachSkeleton(list, &m);
  ASSERT_FALSE(bones.ok());
  EXPECT_EQ(bones.status().code(), StatusCode::kNotFound);
  EXPECT_NE(bones.status().message().find("LRBHD"), std::string::npos);
  EXPECT_TRUE(m.skeleton.empty());
}

TEST(QtmLabels, ZeroBasedFileIsDetected) {
  auto list = ReadQtmLabelsFromString(
      "<?xml version=\"1.0\"?>\n<!-- exported -->\n"
      "<QTM_Label_List_Ver_1.00><Trajectories>"
      "<Trajectory><Name> A&amp;B </Name></Trajectory>"
      "<Trajectory><Name><![CDATA[C<D]]></Name></Trajectory>"
      "<Trajectory><Name>&#69;&#x46;</Name></Trajectory>"
      "</Trajectories><Bones><Bone><Index Low='0' High=\"2\"/></Bone></Bones>"
      "</QTM_Label_List_Ver_1.00>\n",
      "zero.xml");
  ASSERT_TRUE(list.ok()) << list.status().ToString();
  EXPECT_EQ(list->labels, (std::vector<std::string>{"A&B", "C<D", "EF"}));
  EXPECT_EQ(list->index_base, 0);
  ASSERT_EQ(list->bones.size(), 1u);
  EXPECT_EQ(list->bones[0].b, 2);
}

void ExpectXmlError(const std::string& text, const std::string& needle) {
  auto list = ReadQtmLabelsFromString(text, "bad.xml");
  ASSERT_FALSE(list.ok()) << "expected '" << needle << "'";
  EXPECT_EQ(list.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(list.status().message().find("bad.xml"), std::string::npos) << list.status().message();
  EXPECT_NE(list.status().message().find(needle), std::string::npos) << list.status().message();
}

TEST(QtmLabels, MalformedXmlIsAClearError) {
  const std::string open = "<QTM_Label_List_Ver_1.00><Trajectories>";
  const std::string close = "</Trajectories></QTM_Label_List_Ver_1.00>";
  const std::string one = "<Trajectory><Name>A</Name></Trajectory>";
  const std::string two = "<Trajectory><Name>B</Name></Trajectory>";
  ExpectXmlError("", "empty file");
  ExpectXmlError(open + one, "is never closed");
  ExpectXmlError(open + "<Trajectory><Name>A</Trajectory>" + close, "does not match <Name>");
  ExpectXmlError(open + "<Trajectory x=1>" + close, "not quoted");
  ExpectXmlError(open + "<Trajectory><Name>A&nbsp;</Name></Trajectory>" + close, "unknown entity");
  ExpectXmlError(open + "<Trajectory><Name>A & B</Name></Trajectory>" + close, "'&'");
  ExpectXmlError("<Other/>", "not a QTM label list");
  ExpectXmlError("<QTM_Label_List_Ver_1.00/>", "no <Trajectories>");
  ExpectXmlError(open + "<Trajectory></Trajectory>" + close, "without a <Name>");
  ExpectXmlError("junk" + open + close, "text outside the root");
  ExpectXmlError(open + close + "<second/>", "second root");
  ExpectXmlError(open + "<!-- never" + close, "comment is never closed");
  ExpectXmlError(open + "</x>", "does not match");
  ExpectXmlError("<QTM_Label_List_Ver_1.00><Trajectories>" + one + two +
                     "</Trajectories><Bones><Bone><Index Low=\"1\" High=\"3\"/></Bone></Bones>"
                     "</QTM_Label_List_Ver_1.00>",
                 "outside the 2 trajectories");
  ExpectXmlError("<QTM_Label_List_Ver_1.00><Trajectories>" + one + two +
                     "</Trajectories><Bones><Bone><Index Low=\"1\"/></Bone></Bones>"
                     "</QTM_Label_List_Ver_1.00>",
                 "integer Low and High");
  ExpectXmlError("<QTM_Label_List_Ver_1.00><Trajectories>" + one + two +
                     "</Trajectories><Bones><Bone><Index Low=\"1\" High=\"1\"/></Bone></Bones>"
                     "</QTM_Label_List_Ver_1.00>",
                 "to itself");
}

// Found by tests/fuzz/qtm_labels_reader_fuzzer: a list naming a marker twice
// was read, and AttachSkeleton then mapped a bone between the two onto one
// marker, a bone joining a marker to itself (which mendd rejects as
// bad_skeleton). Input: tests/fuzz/regressions/qtm_labels_reader/.
TEST(QtmLabels, TrajectoryNamedTwiceIsAnErrorNotASelfBone) {
  auto list = ReadQtmLabelsFromString(
      "<QTM_Label_List_Ver_1.00><Trajectories>\n"
      "<Trajectory><Name>A</Name></Trajectory>\n"
      "<Trajectory><Name>B</Name></Trajectory>\n"
      "<Trajectory><Name> A </Name></Trajectory>\n"
      "</Trajectories><Bones><Bone><Index Low=\"1\" High=\"3\"/></Bone></Bones>"
      "</QTM_Label_List_Ver_1.00>\n",
      "twice.xml");
  ASSERT_FALSE(list.ok());
  EXPECT_EQ(list.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(list.status().message().find("twice.xml:4: trajectory name 'A' appears twice "
                                         "(first at line 2)"),
            std::string::npos)
      << list.status().message();
}

TEST(QtmLabels, AttachSkeletonRefusesABoneWhoseEndsAreOneMarker) {
  QtmLabelList list;
  list.labels = {"A", "B", "A"};
  list.bones = {{0, 1, 0.0}, {0, 2, 0.0}};
  streaming::Motion m;
  m.Resize(1, 2);
  m.labels = {"A", "B"};
  auto bones = AttachSkeleton(list, &m);
  ASSERT_FALSE(bones.ok());
  EXPECT_EQ(bones.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bones.status().message().find("'A'"), std::string::npos) << bones.status().message();
  EXPECT_TRUE(m.skeleton.empty());
}

TEST(QtmLabels, ErrorsCarryTheLineNumber) {
  auto list = ReadQtmLabelsFromString("<QTM_Label_List_Ver_1.00>\n<Trajectories>\n<a>\n</b>\n",
                                      "lines.xml");
  ASSERT_FALSE(list.ok());
  EXPECT_NE(list.status().message().find("lines.xml:4:"), std::string::npos)
      << list.status().message();
}

TEST(QtmLabels, EveryTruncationOfTheRealFileIsAnErrorNotACrash) {
  const std::string full = ReadAll(SharedData("03_rolling_labels.xml"));
  const size_t end_of_root = full.rfind("</QTM_Label_List_Ver_1.00>");
  ASSERT_NE(end_of_root, std::string::npos) << "no label list read (../shared/data missing?)";
  for (size_t n = 0; n < end_of_root; n += 13) {
    auto list = ReadQtmLabelsFromString(full.substr(0, n), "cut.xml");
    EXPECT_FALSE(list.ok()) << n;
  }
}

}  // namespace
}  // namespace mend::client
