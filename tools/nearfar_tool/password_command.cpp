// nearfar-tool hash-password: the crypt(5) hash for the config's shell.password_hash, from a
// password typed twice without echo (or one line on stdin when it is not a terminal, for
// provisioning scripts). The clear text never appears on the command line or in a file.
#include <termios.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <stdexcept>
#include <string>

#include "firmware/shell/password.hpp"
#include "tools/nearfar_tool/commands.hpp"

namespace nearfar::tool {
namespace {

std::string read_secret(const char* prompt, bool tty) {
  termios old{};
  if (tty) {
    std::fputs(prompt, stderr);
    tcgetattr(STDIN_FILENO, &old);
    termios quiet = old;
    quiet.c_lflag &= ~static_cast<tcflag_t>(ECHO);
    tcsetattr(STDIN_FILENO, TCSANOW, &quiet);
  }
  std::string line;
  const bool ok = static_cast<bool>(std::getline(std::cin, line));
  if (tty) {
    tcsetattr(STDIN_FILENO, TCSANOW, &old);
    std::fputs("\n", stderr);
  }
  if (!ok) throw std::invalid_argument("no password on standard input");
  return line;
}

}  // namespace

int hash_password_command() {
  const bool tty = isatty(STDIN_FILENO) != 0;
  const std::string password = read_secret("password: ", tty);
  if (tty && read_secret("again: ", tty) != password)
    throw std::invalid_argument("the two passwords differ");
  std::printf("%s\n", firmware::shell::hash_password(password).c_str());
  return 0;
}

}  // namespace nearfar::tool
