// Depth recordings: frames written to a file come back equal, in order; a
// file cut inside a record, a broken record length and a foreign file are
// reported, never crash.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "stage/depth/recording.hpp"
#include "test_frames.hpp"

namespace stage::depth {
namespace {

namespace fs = std::filesystem;
using testing::make_frame;

class RecordingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("stage_depth_rec_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const char* name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(RecordingTest, FramesComeBackEqualAndInOrder) {
  std::vector<testing::TestFrame> frames{make_frame(848, 480, 1), make_frame(424, 240, 2),
                                         make_frame(7, 3, 3)};
  frames[2].pose.valid = false;
  {
    DepthRecordingWriter w(path("a.sdf"));
    for (const auto& f : frames) ASSERT_EQ(w.write(f.view()), EncodeStatus::kOk);
    auto bad = make_frame(10, 10, 4);
    bad.pixels.pop_back();
    EXPECT_EQ(w.write(bad.view()), EncodeStatus::kSizeMismatch);  // refused, nothing written
    EXPECT_EQ(w.frames_written(), 3U);
    w.close();
    w.close();
  }
  DepthRecordingReader r(path("a.sdf"));
  for (const auto& want : frames) {
    const DepthFrame* got = r.next();
    ASSERT_NE(got, nullptr) << want.seq;
    EXPECT_EQ(got->seq, want.seq);
    EXPECT_EQ(got->stamp, want.stamp);
    EXPECT_EQ(got->intrinsics, want.intrinsics);
    EXPECT_EQ(got->pose, want.pose);
    EXPECT_TRUE(std::equal(want.pixels.begin(), want.pixels.end(), got->depth().begin()));
  }
  EXPECT_EQ(r.next(), nullptr);
  EXPECT_FALSE(r.truncated());
  EXPECT_FALSE(r.bad_record());
  EXPECT_EQ(r.records_read(), 13U + 4U + 1U);
  EXPECT_EQ(r.stats().dropped_chunks(), 0U);
}

TEST_F(RecordingTest, FileCutInsideARecordKeepsTheFramesBeforeIt) {
  {
    DepthRecordingWriter w(path("b.sdf"));
    ASSERT_EQ(w.write(make_frame(64, 48, 1).view()), EncodeStatus::kOk);
    ASSERT_EQ(w.write(make_frame(848, 480, 2).view()), EncodeStatus::kOk);
    w.close();
  }
  fs::resize_file(path("b.sdf"), fs::file_size(path("b.sdf")) - 1000);
  DepthRecordingReader r(path("b.sdf"));
  const DepthFrame* f = r.next();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->seq, 1U);
  EXPECT_EQ(r.next(), nullptr);  // frame 2 lost its last chunk
  EXPECT_TRUE(r.truncated());
  EXPECT_EQ(r.stats().frames_incomplete, 1U);
}

TEST_F(RecordingTest, BrokenRecordLengthStopsReading) {
  {
    DepthRecordingWriter w(path("c.sdf"));
    ASSERT_EQ(w.write(make_frame(64, 48, 1).view()), EncodeStatus::kOk);
    w.close();
  }
  {
    std::ofstream out(path("c.sdf"), std::ios::binary | std::ios::app);
    const char huge[4] = {'\xff', '\xff', '\xff', '\x7f'};
    out.write(huge, 4);
  }
  DepthRecordingReader r(path("c.sdf"));
  ASSERT_NE(r.next(), nullptr);
  EXPECT_EQ(r.next(), nullptr);
  EXPECT_TRUE(r.bad_record());
}

TEST_F(RecordingTest, ForeignOrMissingFilesThrow) {
  {
    std::ofstream out(path("d.txt"));
    out << "hello, not a recording";
  }
  EXPECT_THROW(DepthRecordingReader{path("d.txt")}, std::runtime_error);
  EXPECT_THROW(DepthRecordingReader{path("missing.sdf")}, std::runtime_error);
  EXPECT_THROW(DepthRecordingWriter{(dir_ / "no_such_dir" / "x.sdf").string()}, std::runtime_error);
}

}  // namespace
}  // namespace stage::depth
