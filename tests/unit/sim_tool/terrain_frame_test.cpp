// A simulated corridor_door frame through the traversability core, as
// stage_sim lockstep and stage_planner's depth thread run it
// (docs/traversability.md "Tests"): the D455 simulator (noise model on) on
// the generated corridor, the robot at the scenario's start looking along the
// corridor; every cell the frame measured is compared with the ground truth:
// a cell with solid ground truth between 0.3 m and 1.0 m above the floor is
// an obstacle, a cell on open floor with nothing solid near it (0.3 m) is
// traversable.
#include <gtest/gtest.h>

#include <vector>

#include "plant.hpp"
#include "scenario.hpp"
#include "stage/app/terrain.hpp"
#include "stage/sim/depth_sim.hpp"
#include "stage/traversability/grid.hpp"

namespace stage::sim_tool {
namespace {

namespace trav = stage::traversability;

const std::string kScenario = std::string(STAGE_SOURCE_DIR) + "/config/sim/corridor_door.yaml";

bool solid_column(const sim::World& w, double x, double y, double z0, double z1) {
  for (double z = z0; z <= z1; z += 0.05) {
    if (w.is_occupied({x, y, z})) return true;
  }
  return false;
}

TEST(TerrainFrame, ASimulatedCorridorDoorFrameMatchesTheGroundTruth) {
  const Scenario sc = load_scenario(kScenario);
  ASSERT_TRUE(sc.depth_enabled);
  ASSERT_TRUE(sc.planner.depth.has_value());
  const Site site = load_site(sc);
  const core::Time t0{std::chrono::seconds(10)};
  sim::DepthCameraSimulator cam(site.world, sc.depth, t0);
  // The planner's side: the profile's camera and mount (the scenario's).
  app::TerrainPipeline pipeline(sc.planner.traversability, sc.planner.depth->camera);
  ASSERT_EQ(cam.intrinsics(), pipeline.processor().intrinsics());

  // The robot at the start, standing on the floor, looking along +x.
  const double floor = site.world.ground_height(site.start.position_m.x(), site.start.position_m.y(),
                                                site.start.position_m.z() + 1.0, 3.0)
                           .value_or(0.0);
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() = Eigen::Vector3d(site.start.position_m.x(), site.start.position_m.y(), floor);
  base.linear() = Eigen::AngleAxisd(site.start.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Isometry3d world_from_camera = base * sc.planner.traversability.base_from_camera();
  sim::Pose cam_pose;
  cam_pose.position_m = world_from_camera.translation();
  cam_pose.orientation = Eigen::Quaterniond(world_from_camera.rotation());
  std::vector<std::uint16_t> pixels(cam.intrinsics().pixel_count());
  ASSERT_TRUE(cam.render(t0, cam_pose, pixels));

  // The pose history as fw_rx fills it: the base standing still.
  map::PoseHistory history{map::PoseHistoryConfig{}};
  ASSERT_EQ(history.push(t0 - core::from_ms(20), base), map::PosePushResult::kOk);
  ASSERT_EQ(history.push(t0 + core::from_ms(20), base), map::PosePushResult::kOk);
  ASSERT_EQ(pipeline.offer(cam.last_frame_view(pixels), history, t0, core::from_ms(100), true),
            app::FrameOutcome::kProcessed);

  const trav::TraversabilityGrid& g = pipeline.grid();
  int obstacle_truth = 0, obstacle_ok = 0, open_truth = 0, open_ok = 0, measured = 0;
  const trav::CellKey o = g.origin();
  for (std::int32_t iy = o.iy; iy < o.iy + static_cast<std::int32_t>(g.cells_per_side()); ++iy) {
    for (std::int32_t ix = o.ix; ix < o.ix + static_cast<std::int32_t>(g.cells_per_side()); ++ix) {
      const trav::CellState* c = g.cell({ix, iy});
      if (c == nullptr || c->cls == trav::TerrainClass::kUnknown) continue;
      ++measured;
      const Eigen::Vector2d p = g.center_of({ix, iy});
      if (solid_column(site.world, p.x(), p.y(), floor + 0.3, floor + 1.0)) {
        ++obstacle_truth;
        obstacle_ok += c->cls == trav::TerrainClass::kObstacle ? 1 : 0;
        continue;
      }
      bool near_solid = false;
      for (double dx = -0.3; dx <= 0.3 && !near_solid; dx += 0.1) {
        for (double dy = -0.3; dy <= 0.3 && !near_solid; dy += 0.1) {
          near_solid = solid_column(site.world, p.x() + dx, p.y() + dy, floor + 0.1, floor + 1.0);
        }
      }
      if (near_solid) continue;  // the wall's foot: rough, step or obstacle by design
      ++open_truth;
      open_ok += trav::traversable(c->cls) ? 1 : 0;
    }
  }
  ASSERT_GT(measured, 500);
  ASSERT_GT(obstacle_truth, 20);  // the corridor's walls are in view
  ASSERT_GT(open_truth, 300);     // and its floor
  EXPECT_GT(static_cast<double>(obstacle_ok) / obstacle_truth, 0.95)
      << obstacle_ok << " of " << obstacle_truth << " wall cells are obstacle";
  EXPECT_GT(static_cast<double>(open_ok) / open_truth, 0.98)
      << open_ok << " of " << open_truth << " open floor cells are traversable";
}

}  // namespace
}  // namespace stage::sim_tool
