// Recording folders (docs/depth.md "Recording folder"): frames written by
// DepthFolderWriter come back pixel for pixel with stamps spaced as listed;
// bad folders are refused naming the file and line; a bad PNG is counted lost
// and skipped; loop mode; keep-latest; pacing checked through the stamps only.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "stage/core/config.hpp"
#include "stage/depth/folder_source.hpp"
#include "test_folders.hpp"

namespace stage::depth {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::ScratchDir;
using testing::write_test_folder;
using testing::write_text;

FolderSourceOptions fast(const ScratchDir& dir, bool loop = false) {
  FolderSourceOptions o;
  o.path = dir.str();
  o.loop = loop;
  o.realtime = false;
  return o;
}

std::vector<std::uint16_t> pixels_of(const DepthFrame& f) {
  return {f.depth().begin(), f.depth().end()};
}

/// The message of the std::runtime_error the constructor throws ("" if none).
std::string construction_error(const FolderSourceOptions& o) {
  try {
    FolderDepthSource source(o);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(DepthFolder, FramesComeBackExactlyWithStampsSpacedAsListed) {
  ScratchDir dir;
  const auto frames = write_test_folder(dir.str(), 5);
  FolderDepthSource source(fast(dir));
  EXPECT_EQ(source.kind(), "folder");
  EXPECT_EQ(source.frame_count(), 5U);
  EXPECT_EQ(source.intrinsics(), frames[0].intrinsics);
  EXPECT_THAT(source.describe(), HasSubstr(dir.str()));
  EXPECT_THAT(source.describe(), HasSubstr("5 frames 64x48"));

  std::vector<core::Time> stamps;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_FALSE(source.finished());
    ASSERT_EQ(source.poll(0ms), 1);
    const DepthFrame* f = source.acquire_latest();
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->seq, i);
    EXPECT_EQ(f->intrinsics, frames[i].intrinsics);
    EXPECT_FALSE(f->pose.valid);
    EXPECT_EQ(pixels_of(*f), frames[i].pixels);
    stamps.push_back(f->stamp);
    source.release(f);
  }
  for (std::size_t i = 1; i < frames.size(); ++i) {
    EXPECT_EQ(stamps[i] - stamps[0], frames[i].stamp - frames[0].stamp);
  }
  EXPECT_TRUE(source.finished());
  EXPECT_EQ(source.poll(0ms), 0);
  EXPECT_EQ(source.acquire_latest(), nullptr);
  const DepthSourceCounters c = source.counters();
  EXPECT_EQ(c.frames, 5U);
  EXPECT_EQ(c.taken, 5U);
  EXPECT_EQ(c.dropped(), 0U);
  EXPECT_EQ(c.errors, 0U);
  EXPECT_STREQ(source.last_problem(), "");
}

TEST(DepthFolder, ReplayStartsAtTheFirstPollOnTheMonotonicClock) {
  ScratchDir dir;
  write_test_folder(dir.str(), 2);
  FolderDepthSource source(fast(dir));
  const core::Time before = core::MonotonicClock::now();
  ASSERT_EQ(source.poll(0ms), 1);
  const core::Time after = core::MonotonicClock::now();
  const DepthFrame* f = source.acquire_latest();
  ASSERT_NE(f, nullptr);
  EXPECT_GE(f->stamp, before);
  EXPECT_LE(f->stamp, after);
}

TEST(DepthFolder, RateScaleDividesTheSpacing) {
  ScratchDir dir;
  const auto frames = write_test_folder(dir.str(), 3);
  FolderSourceOptions o = fast(dir);
  o.rate_scale = 2.0;
  FolderDepthSource source(o);
  std::vector<core::Time> stamps;
  while (!source.finished()) {
    ASSERT_EQ(source.poll(0ms), 1);
    const DepthFrame* f = source.acquire_latest();
    ASSERT_NE(f, nullptr);
    stamps.push_back(f->stamp);
    source.release(f);
  }
  ASSERT_EQ(stamps.size(), 3U);
  for (std::size_t i = 1; i < 3; ++i) {
    const auto want = (frames[i].stamp - frames[0].stamp).count() / 2;
    EXPECT_NEAR(static_cast<double>((stamps[i] - stamps[0]).count()), static_cast<double>(want), 1.0);
  }
}

TEST(DepthFolder, LoopStartsAgainWithRisingStampsAndSeqs) {
  ScratchDir dir;
  const auto frames = write_test_folder(dir.str(), 3);
  FolderDepthSource source(fast(dir, /*loop=*/true));
  const core::Duration spacing = frames[1].stamp - frames[0].stamp;
  std::vector<core::Time> stamps;
  for (std::uint32_t i = 0; i < 7; ++i) {
    ASSERT_EQ(source.poll(0ms), 1);
    const DepthFrame* f = source.acquire_latest();
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->seq, i);
    EXPECT_EQ(pixels_of(*f), frames[i % 3].pixels);
    stamps.push_back(f->stamp);
    source.release(f);
    EXPECT_FALSE(source.finished());
  }
  // A lap is the recorded span plus one mean spacing: the lap boundary keeps
  // the recorded rate.
  for (std::size_t i = 1; i < stamps.size(); ++i) {
    EXPECT_NEAR(static_cast<double>((stamps[i] - stamps[i - 1]).count()),
                static_cast<double>(spacing.count()), 1.0);
  }
  EXPECT_EQ(source.counters().frames, 7U);
}

TEST(DepthFolder, KeepLatestCountsTheFrameNobodyTook) {
  ScratchDir dir;
  const auto frames = write_test_folder(dir.str(), 3);
  FolderDepthSource source(fast(dir));
  ASSERT_EQ(source.poll(0ms), 1);
  ASSERT_EQ(source.poll(0ms), 1);
  const DepthFrame* f = source.acquire_latest();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->seq, 1U);
  EXPECT_EQ(pixels_of(*f), frames[1].pixels);
  EXPECT_EQ(source.acquire_latest(), nullptr);  // nothing newer
  source.release(f);
  const DepthSourceCounters c = source.counters();
  EXPECT_EQ(c.frames, 2U);
  EXPECT_EQ(c.taken, 1U);
  EXPECT_EQ(c.superseded, 1U);
}

TEST(DepthFolder, AHeldFrameIsNeverOverwritten) {
  ScratchDir dir;
  const auto frames = write_test_folder(dir.str(), 4);
  FolderDepthSource source(fast(dir));
  ASSERT_EQ(source.poll(0ms), 1);
  const DepthFrame* held = source.acquire_latest();
  ASSERT_NE(held, nullptr);
  for (int i = 0; i < 3; ++i) ASSERT_EQ(source.poll(0ms), 1);
  EXPECT_EQ(held->seq, 0U);
  EXPECT_EQ(pixels_of(*held), frames[0].pixels);
  source.release(held);
  const DepthFrame* f = source.acquire_latest();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->seq, 3U);
  EXPECT_EQ(pixels_of(*f), frames[3].pixels);
  source.release(f);
  EXPECT_EQ(source.counters().superseded, 2U);
}

TEST(DepthFolder, ABadPngIsCountedLostAndSkipped) {
  struct Damage {
    const char* what;
    void (*apply)(const std::string& png);
    const char* problem;  // part of last_problem()
  };
  const Damage damages[] = {
      {"flipped bytes", [](const std::string& png) {
         std::fstream f(png, std::ios::in | std::ios::out | std::ios::binary);
         f.seekp(static_cast<std::streamoff>(std::filesystem::file_size(png) / 2));
         f.write("\xde\xad\xbe\xef", 4);
       }, "depth_000001.png: "},
      {"truncated", [](const std::string& png) {
         std::filesystem::resize_file(png, std::filesystem::file_size(png) / 2);
       }, "truncated"},
      {"not a PNG", [](const std::string& png) { write_text(png, "hello, not an image\n"); },
       "not a PNG file"},
      {"empty", [](const std::string& png) { std::filesystem::resize_file(png, 0); },
       "not a PNG file"},
  };
  for (const Damage& d : damages) {
    SCOPED_TRACE(d.what);
    ScratchDir dir;
    const auto frames = write_test_folder(dir.str(), 3);
    d.apply(dir / "depth_000001.png");
    FolderDepthSource source(fast(dir));
    ASSERT_EQ(source.poll(0ms), 1);
    EXPECT_EQ(source.poll(0ms), 0);  // frame 1: lost
    EXPECT_THAT(source.last_problem(), HasSubstr(d.problem));
    EXPECT_THAT(source.last_problem(), HasSubstr("depth_000001.png"));
    ASSERT_EQ(source.poll(0ms), 1);
    const DepthFrame* f = source.acquire_latest();
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->seq, 2U);
    EXPECT_EQ(pixels_of(*f), frames[2].pixels);
    source.release(f);
    const DepthSourceCounters c = source.counters();
    EXPECT_EQ(c.frames, 2U);
    EXPECT_EQ(c.lost, 1U);
    EXPECT_EQ(c.errors, 1U);
    EXPECT_EQ(c.superseded, 1U);  // frame 0, never taken
    EXPECT_TRUE(source.finished());
  }
}

TEST(DepthFolder, APngOfAnotherSizeIsLost) {
  ScratchDir dir;
  write_test_folder(dir.str(), 2);
  write_test_folder(dir / "small", 1, 32, 24);
  std::filesystem::copy_file(dir / "small/depth_000000.png", dir / "depth_000001.png",
                             std::filesystem::copy_options::overwrite_existing);
  FolderDepthSource source(fast(dir));
  ASSERT_EQ(source.poll(0ms), 1);
  EXPECT_EQ(source.poll(0ms), 0);
  EXPECT_THAT(source.last_problem(), HasSubstr("is 32x24, the intrinsics say 64x48"));
  EXPECT_EQ(source.counters().lost, 1U);
}

TEST(DepthFolder, AFileRemovedAfterStartIsAnErrorNotACrash) {
  ScratchDir dir;
  write_test_folder(dir.str(), 2);
  FolderDepthSource source(fast(dir));
  std::filesystem::remove(dir / "depth_000000.png");
  EXPECT_EQ(source.poll(0ms), -ENOENT);
  EXPECT_THAT(source.last_problem(), HasSubstr("depth_000000.png"));
  EXPECT_EQ(source.poll(0ms), 1);
  const DepthSourceCounters c = source.counters();
  EXPECT_EQ(c.lost, 1U);
  EXPECT_EQ(c.errors, 1U);
}

TEST(DepthFolder, BadFoldersAreRefusedNamingTheFileAndLine) {
  ScratchDir dir;
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("intrinsics.yaml: cannot open"));
  FolderSourceOptions missing;
  missing.path = dir / "nowhere";
  EXPECT_THAT(construction_error(missing), HasSubstr("nowhere is not a folder"));

  write_test_folder(dir.str(), 3);
  const std::string good_yaml = [&] {
    std::ostringstream text;
    text << std::ifstream(dir / "intrinsics.yaml").rdbuf();
    return text.str();
  }();
  write_text(dir / "intrinsics.yaml", "width: 64\nheight: 48\nfx: 50\nfy: 50\ncx: 31.5\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("intrinsics.yaml: cy: is required"));
  write_text(dir / "intrinsics.yaml", good_yaml + "fx_typo: 3\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("fx_typo"));
  write_text(dir / "intrinsics.yaml", "width: [64\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("intrinsics.yaml"));
  write_text(dir / "intrinsics.yaml", good_yaml + "depth_unit_m: -1\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("intrinsics.yaml"));
  write_text(dir / "intrinsics.yaml", good_yaml);

  const std::string list = dir / "timestamps.txt";
  write_text(list, "# nothing yet\n\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("timestamps.txt: lists no frames"));
  write_text(list, "depth_000000.png 10\ndepth_000001.png 20\ngone.png 30\n");
  EXPECT_THAT(construction_error(fast(dir)),
              HasSubstr("timestamps.txt:3: " + (dir / "gone.png") + " does not exist"));
  write_text(list, "depth_000000.png 10\ndepth_000001.png\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("timestamps.txt:2: want `FILE TIMESTAMP_MS`"));
  write_text(list, "depth_000000.png 10 extra\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("timestamps.txt:1: want"));
  write_text(list, "depth_000000.png 10ms\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("timestamps.txt:1: '10ms' is not a timestamp"));
  write_text(list, "# comment\ndepth_000000.png 10\ndepth_000001.png 10\n");
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("timestamps.txt:3: timestamp 10 ms is not after"));
  std::filesystem::remove(list);
  EXPECT_THAT(construction_error(fast(dir)), HasSubstr("timestamps.txt: cannot open"));

  FolderSourceOptions o = fast(dir);
  o.rate_scale = 0.0;
  EXPECT_THROW(FolderDepthSource{o}, std::invalid_argument);
  o.path.clear();
  o.rate_scale = 1.0;
  EXPECT_THROW(FolderDepthSource{o}, std::invalid_argument);
}

TEST(DepthFolder, RealtimeHoldsAFrameBackUntilItsStamp) {
  ScratchDir dir;
  testing::write_hour_apart_folder(dir.str());
  FolderSourceOptions o = fast(dir);
  o.realtime = true;
  FolderDepthSource source(o);
  EXPECT_EQ(source.poll(0ms), 1);  // due at the start
  EXPECT_EQ(source.poll(0ms), 0);
  EXPECT_EQ(source.poll(1ms), 0);  // waits 1 ms, not an hour
  EXPECT_EQ(source.counters().frames, 1U);
  EXPECT_FALSE(source.finished());
}

TEST(DepthFolder, RealtimeSkipsFramesWhoseSuccessorIsDue) {
  // Frames 1 ns apart, then one an hour later: by the second poll (after a
  // decode, microseconds) frames 1 and 2 are both due; only 2 is decoded.
  ScratchDir dir;
  const auto frame = testing::make_frame(64, 48, 0);
  {
    DepthFolderWriter writer(dir.str(), frame.intrinsics);
    for (double t : {0.0, 1e-6, 2e-6, 3'600'000.0}) writer.write(frame.pixels, t);
  }
  FolderSourceOptions o = fast(dir);
  o.realtime = true;
  FolderDepthSource source(o);
  ASSERT_EQ(source.poll(0ms), 1);
  ASSERT_EQ(source.poll(0ms), 1);
  const DepthFrame* f = source.acquire_latest();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->seq, 2U);
  source.release(f);
  EXPECT_EQ(source.poll(0ms), 0);
  const DepthSourceCounters c = source.counters();
  EXPECT_EQ(c.frames, 3U);
  EXPECT_EQ(c.superseded, 2U);  // frame 0 (not taken) and frame 1 (skipped)
}

TEST(DepthFolder, LargeFramesFitTheDecoderArena) {
  ScratchDir dir;
  const auto frames = write_test_folder(dir.str(), 2, 848, 480);
  FolderDepthSource source(fast(dir));
  for (const auto& want : frames) {
    ASSERT_EQ(source.poll(0ms), 1) << source.last_problem();
    const DepthFrame* f = source.acquire_latest();
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(pixels_of(*f), want.pixels);
    source.release(f);
  }
  EXPECT_GT(source.arena_high_water_bytes(), 0U);
  EXPECT_LT(source.arena_high_water_bytes(), source.arena_capacity_bytes() / 2);
}

TEST(DepthFolder, WriterRefusesFramesThatDoNotFit) {
  ScratchDir dir;
  auto frame = testing::make_frame(64, 48, 0);
  DepthFolderWriter writer(dir.str(), frame.intrinsics);
  EXPECT_EQ(writer.write(frame.view()), "depth_000000.png");
  EXPECT_THROW(writer.write(frame.pixels, core::to_ms(frame.stamp.time_since_epoch())),
               std::invalid_argument);  // not after the previous timestamp
  std::vector<std::uint16_t> small(10);
  EXPECT_THROW(writer.write(small, 1e9), std::invalid_argument);
  frame.intrinsics.fx += 1.0;
  frame.stamp += 1s;
  EXPECT_THROW(writer.write(frame.view()), std::invalid_argument);
  writer.close();
  EXPECT_THROW(writer.write(frame.pixels, 2e9), std::runtime_error);
  EXPECT_EQ(writer.frames_written(), 1U);
}

TEST(DepthFolder, OptionsFromYaml) {
  FolderSourceOptions o;
  core::config::load_string("path: /data/run1\nloop: true\nrealtime: false\nrate_scale: 0.5\n",
                            "folder.yaml", [&](core::config::Node& n) { read_config(n, o); });
  EXPECT_EQ(o.path, "/data/run1");
  EXPECT_TRUE(o.loop);
  EXPECT_FALSE(o.realtime);
  EXPECT_DOUBLE_EQ(o.rate_scale, 0.5);
  const auto problem = [](const std::string& yaml) {
    FolderSourceOptions x;
    try {
      core::config::load_string(yaml, "folder.yaml", [&](core::config::Node& n) { read_config(n, x); });
    } catch (const core::config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_THAT(problem("loop: true\n"), HasSubstr("path: is required"));
  EXPECT_THAT(problem("path: ''\n"), HasSubstr("path: must not be empty"));
  EXPECT_THAT(problem("path: x\nrate_scale: 0\n"), HasSubstr("rate_scale"));
  EXPECT_THAT(problem("path: x\nspeed: 2\n"), HasSubstr("speed"));
}

}  // namespace
}  // namespace stage::depth
