// Route files of the route mission (stage/explore/route.hpp, docs/mission.md):
// both waypoint forms load; bad files are rejected with the file name and the
// key path in the message.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include "stage/explore/route.hpp"

namespace stage::explore {
namespace {

using ::testing::HasSubstr;

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

// The message of the ConfigError that loading `text` (as file `name`) throws.
std::string load_error(const std::string& name, const std::string& text) {
  const std::string path = write_file(name, text);
  try {
    (void)load_route(path);
  } catch (const core::config::ConfigError& e) {
    return e.what();
  }
  return "no error for " + path;
}

TEST(RouteFile, MappingFormLoadsPositionsYawAndSpeedLimit) {
  const std::string path = write_file("mapping.yaml",
                                      "speed_limit_mps: 0.4\n"
                                      "waypoints:\n"
                                      "  - {x_m: 1.0, y_m: 2.0, z_m: 0.5}\n"
                                      "  - {x_m: 4.0, y_m: 2.0, z_m: 0.5, yaw_deg: 90}\n");
  const Route r = load_route(path);
  ASSERT_EQ(r.waypoints.size(), 2u);
  EXPECT_EQ(r.waypoints[0].position_m, Eigen::Vector3d(1.0, 2.0, 0.5));
  EXPECT_FALSE(r.waypoints[0].has_yaw);
  EXPECT_TRUE(r.waypoints[1].has_yaw);
  EXPECT_NEAR(r.waypoints[1].yaw_rad, std::numbers::pi / 2, 1e-12);
  ASSERT_TRUE(r.speed_limit_mps.has_value());
  EXPECT_DOUBLE_EQ(*r.speed_limit_mps, 0.4);
  EXPECT_DOUBLE_EQ(r.length_m(true), 3.0);
}

TEST(RouteFile, CompactListFormLoadsTheSameRoute) {
  const std::string path = write_file("list.yaml",
                                      "waypoints: [[1.0, 2.0, 0.5], [4, 6, 1.5, -45]]\n");
  const Route r = load_route(path);
  ASSERT_EQ(r.waypoints.size(), 2u);
  EXPECT_EQ(r.waypoints[1].position_m, Eigen::Vector3d(4.0, 6.0, 1.5));
  EXPECT_TRUE(r.waypoints[1].has_yaw);
  EXPECT_NEAR(r.waypoints[1].yaw_rad, -std::numbers::pi / 4, 1e-12);
  EXPECT_FALSE(r.speed_limit_mps.has_value());
  EXPECT_DOUBLE_EQ(r.length_m(true), 5.0);
  EXPECT_NEAR(r.length_m(false), std::sqrt(26.0), 1e-12);
}

TEST(RouteFile, MissingWaypointsKeyIsRejectedWithFileAndKey) {
  const std::string e = load_error("nowp.yaml", "speed_limit_mps: 0.5\n");
  EXPECT_THAT(e, HasSubstr("nowp.yaml: waypoints: is required"));
}

TEST(RouteFile, EmptyRouteIsRejected) {
  EXPECT_THAT(load_error("empty.yaml", "waypoints: []\n"),
              HasSubstr("empty.yaml: waypoints: needs at least one waypoint"));
}

TEST(RouteFile, NonNumberCoordinateNamesTheElementAndKey) {
  const std::string e = load_error("badnum.yaml",
                                   "waypoints:\n  - {x_m: 0, y_m: 0, z_m: 0}\n"
                                   "  - {x_m: 1, y_m: north, z_m: 0}\n");
  EXPECT_THAT(e, HasSubstr("badnum.yaml: waypoints[1].y_m"));
}

TEST(RouteFile, MissingCoordinateAndUnknownKeyAreBothReported) {
  const std::string e = load_error("keys.yaml", "waypoints:\n  - {x_m: 0, y_m: 0, heading: 3}\n");
  EXPECT_THAT(e, HasSubstr("keys.yaml: waypoints[0].z_m: is required"));
  EXPECT_THAT(e, HasSubstr("keys.yaml: waypoints[0].heading: unknown key"));
}

TEST(RouteFile, OutOfRangeValuesAreRejected) {
  const std::string e = load_error("range.yaml",
                                   "speed_limit_mps: 50\n"
                                   "waypoints: [{x_m: 0, y_m: 0, z_m: 0, yaw_deg: 720}]\n");
  EXPECT_THAT(e, HasSubstr("range.yaml: speed_limit_mps"));
  EXPECT_THAT(e, HasSubstr("range.yaml: waypoints[0].yaw_deg"));
}

TEST(RouteFile, RepeatedConsecutiveWaypointIsRejected) {
  const std::string e = load_error("dup.yaml", "waypoints: [[0, 0, 0], [1, 0, 0], [1, 0, 0]]\n");
  EXPECT_THAT(e, HasSubstr("dup.yaml: waypoints[2]: is the same point"));
}

TEST(RouteFile, ListElementOfWrongLengthIsRejected) {
  const std::string e = load_error("short.yaml", "waypoints: [[0, 0, 0], [1, 2]]\n");
  EXPECT_THAT(e, HasSubstr("short.yaml: waypoints[1]: expected [x_m, y_m, z_m]"));
}

TEST(RouteFile, SyntaxErrorAndMissingFileNameTheFile) {
  EXPECT_THAT(load_error("syntax.yaml", "waypoints: [[0, 0, 0]\n"), HasSubstr("syntax.yaml:"));
  try {
    (void)load_route(::testing::TempDir() + "/does_not_exist.yaml");
    ADD_FAILURE() << "no error";
  } catch (const core::config::ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("does_not_exist.yaml: cannot open"));
  }
}

TEST(RouteFile, WaypointsMustBeAList) {
  EXPECT_THAT(load_error("scalar.yaml", "waypoints: 3\n"), HasSubstr("scalar.yaml: waypoints: expected a list"));
}

}  // namespace
}  // namespace stage::explore
