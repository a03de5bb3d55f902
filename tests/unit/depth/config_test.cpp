// DepthLinkOptions through the strict YAML loader.
#include <gtest/gtest.h>

#include "stage/core/config.hpp"
#include "stage/depth/config.hpp"

namespace stage::depth {
namespace {

using core::config::ConfigError;

DepthLinkOptions load(const std::string& yaml) {
  DepthLinkOptions o;
  core::config::load_string(yaml, "depth.yaml", [&](core::config::Node& n) { read_config(n, o); });
  return o;
}

TEST(DepthConfig, DefaultsWhenEmpty) {
  const DepthLinkOptions o = load("{}");
  EXPECT_EQ(o.address, "127.0.0.1");
  EXPECT_EQ(o.port, kDefaultDepthPort);
  EXPECT_EQ(o.rcvbuf_bytes, 8U * 1024U * 1024U);
  EXPECT_EQ(o.max_datagram_bytes, 65000U);
  EXPECT_EQ(o.frames.max_width, 1280U);
  EXPECT_EQ(o.frames.frame_buffers, 3U);
}

TEST(DepthConfig, ReadsEveryField) {
  const DepthLinkOptions o = load(R"(
address: 127.0.0.2
port: 9800
rcvbuf_bytes: 1048576
sndbuf_bytes: 0
batch_size: 8
max_datagram_bytes: 32000
max_width: 424
max_height: 240
frame_buffers: 4
poll_timeout_ms: 50
)");
  EXPECT_EQ(o.address, "127.0.0.2");
  EXPECT_EQ(o.port, 9800U);
  EXPECT_EQ(o.rcvbuf_bytes, 1048576U);
  EXPECT_EQ(o.sndbuf_bytes, 0U);
  EXPECT_EQ(o.batch_size, 8U);
  EXPECT_EQ(o.max_datagram_bytes, 32000U);
  EXPECT_EQ(o.frames.max_width, 424U);
  EXPECT_EQ(o.frames.max_height, 240U);
  EXPECT_EQ(o.frames.frame_buffers, 4U);
  EXPECT_EQ(o.poll_timeout_ms, 50U);
}

TEST(DepthConfig, RejectsOutOfRangeAndUnknownKeys) {
  EXPECT_THROW(load("batch_size: 0"), ConfigError);
  EXPECT_THROW(load("max_datagram_bytes: 70000"), ConfigError);
  EXPECT_THROW(load("frame_buffers: 1"), ConfigError);
  EXPECT_THROW(load("max_width: 9000"), ConfigError);
  EXPECT_THROW(load("prot: 9750"), ConfigError);
  EXPECT_THROW(load("address: ''"), ConfigError);
  // A 1280-pixel row (2560 bytes) does not fit 1000-byte datagrams.
  try {
    load("max_datagram_bytes: 1000");
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("max_datagram_bytes"), std::string::npos);
  }
}

}  // namespace
}  // namespace stage::depth
