#pragma once
// nearfar-tool's subcommands and their argument parsing.
#include <map>
#include <stdexcept>
#include <string>

namespace nearfar::tool {

// A command line of the wrong shape (unknown command or option, missing or malformed value):
// main prints the usage after it. Errors in the inputs themselves (a file that does not open or
// does not parse) are other exceptions, printed alone so that they are the last line seen.
struct UsageError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

class Args {
 public:
  Args(int argc, char** argv, int first);
  std::string get(const std::string& key) const;  // required
  std::string get_or(const std::string& key, const std::string& fallback) const;
  double number_or(const std::string& key, double fallback) const;

 private:
  std::map<std::string, std::string> values_;
};

int stereo_command(const Args& args);
// scip-decode FILE: a raw capture of URG-to-host bytes as JSON lines; 2 on malformed input.
int scip_decode_command(const std::string& path);
// can-up --config FILE [--interface IF]: the drive bus's bitrate and restart-ms from the robot
// configuration, then the link up (idempotent). 0 ok, 1 the link could not be configured, 2 bad
// configuration.
int can_up_command(const Args& args);
// hash-password: reads a password (twice, without echo, from a terminal; one line otherwise) and
// prints its crypt(5) hash for shell.password_hash. 2 for a password too short or unprintable.
int hash_password_command();
// farod-extract LOGDIR OUTDIR [--every N] [--config FILE] [--width W]: one FAR-OD training shard
// (tools/farod_train/README.md) from a recorded log, labelled by the firmware's stages. 0 ok, 2 a
// log that is not one, has no frames or gives no label (the message names the file).
int farod_extract_command(const std::string& log_dir, const std::string& out_dir, const Args& args);

}  // namespace nearfar::tool
