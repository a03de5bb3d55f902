// stage_sim's two modes (docs/simulator.md "stage_sim"):
//  * lockstep: the components stage_planner's threads run (lidar driver
//    decode + scan assembly, the world model, the route mission, the NMPC
//    controller + supervisor, the firmware link over an in-process CAN bus)
//    run in this one thread on a simulated clock: deterministic for a seed,
//    as fast as the CPU allows.
//  * hil: stage_planner runs as its own process (the robot's binary and
//    profile) and the simulator talks to it only through sockets: VLP-16
//    packets over UDP, CAN frames over the UDP tunnel (the simulator plays
//    the base firmware), depth frames over UDP (docs/depth.md); the sim runs
//    on the monotonic clock in real time.
// Both return the run's report (already written when a report dir is given).
#pragma once

#include <iosfwd>

#include "run_common.hpp"
#include "scenario.hpp"

namespace stage::sim_tool {

struct RunResult {
  sim::RunReport report;
  RunOutcome outcome = RunOutcome::kError;
};

RunResult run_lockstep(const Scenario& scenario, const RunOptions& options, std::ostream& out);
RunResult run_hil(const Scenario& scenario, const RunOptions& options, std::ostream& out);

}  // namespace stage::sim_tool
