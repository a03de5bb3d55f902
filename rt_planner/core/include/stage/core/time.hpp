// One time type for the whole project (CONVENTIONS: never a bare double of
// seconds). Time is a point on the monotonic clock (CLOCK_MONOTONIC) in live
// runs, or on the simulated clock in lockstep runs: pure cores never read a
// clock, they take `Time now` as an argument.
#pragma once

#include <chrono>
#include <cstdint>
#include <ctime>

namespace stage::core {

/// Nanosecond durations, signed 64-bit (about +/-292 years).
using Duration = std::chrono::nanoseconds;

/// CLOCK_MONOTONIC as a std::chrono clock. Real-time safe (vDSO, no syscall).
struct MonotonicClock {
  using rep = std::int64_t;
  using period = std::nano;
  using duration = Duration;
  using time_point = std::chrono::time_point<MonotonicClock, Duration>;
  static constexpr bool is_steady = true;

  static time_point now() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return time_point{Duration{std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec}};
  }
};

/// A point in time. In lockstep simulation it counts from the simulation's start.
using Time = MonotonicClock::time_point;

/// Wall-clock (CLOCK_REALTIME) nanoseconds since the Unix epoch, for logs,
/// file names and pcap records only; never for control or planning.
using WallTime = std::chrono::time_point<std::chrono::system_clock, Duration>;

constexpr Duration from_seconds(double s) noexcept {
  return Duration{static_cast<std::int64_t>(s * 1e9)};
}
constexpr Duration from_ms(double ms) noexcept {
  return Duration{static_cast<std::int64_t>(ms * 1e6)};
}
constexpr Duration from_us(double us) noexcept {
  return Duration{static_cast<std::int64_t>(us * 1e3)};
}
constexpr double to_seconds(Duration d) noexcept { return static_cast<double>(d.count()) * 1e-9; }
constexpr double to_ms(Duration d) noexcept { return static_cast<double>(d.count()) * 1e-6; }
constexpr double to_us(Duration d) noexcept { return static_cast<double>(d.count()) * 1e-3; }

/// Seconds since the clock's epoch, for display and reports.
constexpr double to_seconds(Time t) noexcept { return to_seconds(t.time_since_epoch()); }
constexpr Time time_from_ns(std::int64_t ns) noexcept { return Time{Duration{ns}}; }

/// timespec for clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, ...).
constexpr timespec to_timespec(Time t) noexcept {
  const std::int64_t ns = t.time_since_epoch().count();
  return timespec{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

/// CPU time the calling thread has used (CLOCK_THREAD_CPUTIME_ID); zero
/// when the clock is not available. Real-time safe (one system call).
inline Duration thread_cpu_time() noexcept {
  timespec ts{};
  if (::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return Duration::zero();
  return Duration{std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec};
}

}  // namespace stage::core
