// Cost of the per-frame map and planning stages. Each benchmark also times a plain pass over
// the map it works on (summing every cell: the least any map stage can do) and reports the
// ratio (x_scan): this machine is shared and noisy, so the ratio is the figure to compare
// between runs and machines.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <random>
#include <vector>

#include "nav/map/global_map.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/plan/ray_astar.hpp"
#include "nav/plan/ray_caster.hpp"
#include "nav/plan/steering.hpp"

using namespace nearfar;

namespace {

template <typename F>
double seconds_per_call(F&& f, int n) {
  f();  // warm-up
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < n; ++i) f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n;
}

double scan_seconds(const VehicleMap& vm) {
  return seconds_per_call(
      [&] {
        float s = 0;
        for (int a = 0; a < vm.angles(); ++a)
          for (int r = 0; r < vm.ranges(); ++r) s += vm.cost(a, r);
        benchmark::DoNotOptimize(s);
      },
      200);
}

double scan_seconds(const GlobalMap& m) {
  return seconds_per_call(
      [&] {
        float s = 0;
        for (int iy = 0; iy < m.height(); ++iy)
          for (int ix = 0; ix < m.width(); ++ix) s += m.cost(ix, iy);
        benchmark::DoNotOptimize(s);
      },
      20);
}

// Seen out to `range` with random bushes (fixed seed): what FAST-OD (5 m) or FAR-OD (40 m)
// hand the map.
VehicleMap bushy_vehicle_map(double range) {
  VehicleMap vm;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(1.0, range), uy(-range, range);
  std::vector<Vec2> bushes;
  for (int i = 0; i < static_cast<int>(range * 2); ++i) bushes.push_back({ux(rng), uy(rng)});
  for (int a = 0; a < vm.angles(); ++a)
    for (int r = 0; r < vm.ranges() && vm.range_of(r) < range; ++r) {
      const Vec2 c = vm.centre_of(a, r);
      float cost = 0.1f;
      for (const Vec2& b : bushes)
        if (std::hypot(c.x - b.x, c.y - b.y) < 0.4) cost = 1.f;
      vm.write(a, r, cost, 0.9f);
    }
  return vm;
}

void report(benchmark::State& state, std::chrono::steady_clock::time_point t0, double scan) {
  const double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
                     static_cast<double>(state.iterations());
  state.counters["scan_us"] = scan * 1e6;
  state.counters["x_scan"] = per / scan;
}

// The local planner on a FAST-OD map: 51 rays over 100 degrees, 5 m.
void BM_RayCast(benchmark::State& state) {
  const VehicleMap vm = bushy_vehicle_map(static_cast<double>(state.range(0)));
  RayCastParams p;
  p.max_range_m = static_cast<double>(state.range(0));
  RayCaster rc(p);
  RayFan fan;
  const double scan = scan_seconds(vm);
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    rc.cast(vm, fan);
    benchmark::DoNotOptimize(fan.count);
  }
  report(state, t0, scan);
}
BENCHMARK(BM_RayCast)->Arg(5)->Arg(15)->Unit(benchmark::kMicrosecond);

// The vehicle map into the global map: FAST-OD's 5 m and FAR-OD's full 40 m.
void BM_WriteVehicleMap(benchmark::State& state) {
  const VehicleMap vm = bushy_vehicle_map(static_cast<double>(state.range(0)));
  GlobalMap m;  // defaults: 200 m x 200 m at 0.2 m
  const double scan = scan_seconds(vm);
  int k = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    m.write(vm, {0.01 * (k % 100), 0.0, 0.001 * (k % 100)});
    ++k;
    benchmark::DoNotOptimize(m.cost(500, 500));
  }
  report(state, t0, scan);
}
BENCHMARK(BM_WriteVehicleMap)->Arg(5)->Arg(40)->Unit(benchmark::kMicrosecond);

// A course-like global map: bushes, and a wall across the way with a gap far to one side, so
// the route must detour; the goal 60 m off. Arg = heuristic weight x 10.
void BM_GlobalAStar(benchmark::State& state) {
  GlobalMap m;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(5, 70), uy(-30, 30);
  for (int i = 0; i < 150; ++i) {
    const double bx = ux(rng), by = uy(rng);
    for (double dx = -0.6; dx <= 0.6; dx += 0.2)
      for (double dy = -0.6; dy <= 0.6; dy += 0.2) {
        int ix, iy;
        if (m.cell_of(bx + dx, by + dy, ix, iy)) m.set_cell(ix, iy, 1.f, 1.f);
      }
  }
  for (double y = -40; y < 40; y += 0.1) {
    if (y > 18 && y < 21) continue;  // the gap
    int ix, iy;
    if (m.cell_of(30.0, y, ix, iy)) m.set_cell(ix, iy, 1.f, 1.f);
  }
  RayAStarParams p;
  p.heuristic_weight = static_cast<double>(state.range(0)) / 10.0;
  RayAStar astar(p);
  std::vector<Vec2> starts;
  std::vector<double> costs;
  for (int i = 0; i < 51; ++i) {
    const double a = deg2rad(-50 + 100.0 * (i + 0.5) / 51);
    starts.push_back({5 * std::cos(a), 5 * std::sin(a)});
    costs.push_back(5.0);
  }
  const Vec2 goal{60, -5};
  const double scan = scan_seconds(m);
  PlanResult r;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    r = astar.plan(m, starts, costs, goal);
    benchmark::DoNotOptimize(r.expanded);  // an int: GCC garbles a double member here
  }
  report(state, t0, scan);
  state.counters["expanded"] = r.expanded;
  state.counters["reached"] = r.reached;
  state.counters["cost"] = r.cost;
}
BENCHMARK(BM_GlobalAStar)->Arg(10)->Arg(15)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
