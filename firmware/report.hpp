#pragma once
// What a run did, for people (a table on stdout) and for tools (summary.json, map PNGs).
#include <string>
#include <vector>

#include "firmware/options.hpp"
#include "firmware/run_result.hpp"

namespace nearfar::firmware {

void print_report(const Options& options, const std::string& world_file,
                  const std::vector<RunResult>& runs);
// DIR/summary.json and DIR/map_SEED.png (overview with the path). Throws naming the file.
void write_outputs(const Options& options, const sim::World& world,
                   const std::vector<RunResult>& runs);

}  // namespace nearfar::firmware
