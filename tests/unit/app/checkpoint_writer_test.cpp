// Unit tests of app::CheckpointWriter (docs/architecture.md "Threads"): the
// bytes handed over are written to the file atomically by the writer thread;
// a failed write is counted and its message kept; drain() waits for the
// write, so the test never sleeps.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "stage/app/checkpoint_writer.hpp"

namespace stage::app {
namespace {

namespace fs = std::filesystem;

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream all;
  all << in.rdbuf();
  return all.str();
}

TEST(CheckpointWriter, WritesWhatIsSubmittedAndReusesTheBuffers) {
  const fs::path dir = fs::path(STAGE_BINARY_DIR) / ("checkpoint_writer_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path file = dir / "map.ckpt";
  {
    CheckpointWriter w(file.string());
    EXPECT_TRUE(w.idle());
    std::string bytes = "first checkpoint";
    ASSERT_TRUE(w.submit(bytes));
    EXPECT_TRUE(bytes.empty());  // the writer's previous (empty) buffer came back
    w.drain();
    EXPECT_TRUE(w.idle());
    EXPECT_EQ(read_file(file), "first checkpoint");
    bytes = "second";
    ASSERT_TRUE(w.submit(bytes));
    w.drain();
    EXPECT_EQ(read_file(file), "second");
    const CheckpointWriter::Stats s = w.stats();
    EXPECT_EQ(s.written, 2u);
    EXPECT_EQ(s.failures, 0u);
    EXPECT_TRUE(w.take_failure().empty());
    bytes = "third, written by the destructor";
    ASSERT_TRUE(w.submit(bytes));
  }
  EXPECT_EQ(read_file(file), "third, written by the destructor");
  // Only the checkpoint itself is left (no temporary file).
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1u);
  fs::remove_all(dir);
}

TEST(CheckpointWriter, AFailedWriteIsCountedWithItsReason) {
  const fs::path file = fs::path(STAGE_BINARY_DIR) / "no_such_directory_for_checkpoints" / "map.ckpt";
  CheckpointWriter w(file.string());
  std::string bytes = "lost";
  ASSERT_TRUE(w.submit(bytes));
  w.drain();
  EXPECT_EQ(w.stats().written, 0u);
  EXPECT_EQ(w.stats().failures, 1u);
  const std::string why = w.take_failure();
  EXPECT_NE(why.find("map.ckpt"), std::string::npos) << why;
  EXPECT_TRUE(w.take_failure().empty());  // taken once
}

}  // namespace
}  // namespace stage::app
