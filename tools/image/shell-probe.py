#!/usr/bin/python3
"""tools/image/shell-probe.py PTY TIMEOUT_S — asks nearfard's diagnostics shell for `status`.

PTY is the host end of the VM's second UART (qemu -serial pty; ttyS1 = /dev/nearfar-shell in
the guest). Opens it raw (no echo, no CR/LF translation: the shell does its own line editing),
sends "status\r" (again every 5 s until answered: bytes sent before nearfard opened its UART are
lost), and waits for the status report's first two lines, which only a real answer contains:
  "nearfard VERSION, hal sim, mode fast, loop time 12.3 s"
  "loop: N frames at F Hz; ..."
(firmware/shell/shell_reports.cpp, status_text). Prints everything received, as text.
Exit status: 0 answered; 1 no answer within TIMEOUT_S; 2 usage error or the PTY cannot be opened.
"""
import os
import re
import select
import sys
import termios
import time
import tty

STATUS_HEAD = re.compile(rb"nearfard [^\r\n]*, hal sim, mode \w+, loop time [0-9.]+ s")
STATUS_LOOP = re.compile(rb"\nloop: [0-9]+ frames at [0-9.]+ Hz")


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.splitlines()[0], file=sys.stderr)
        return 2
    path, timeout_s = sys.argv[1], float(sys.argv[2])
    try:
        fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as e:
        print(f"shell-probe: cannot open {path}: {e.strerror}", file=sys.stderr)
        return 2
    tty.setraw(fd, termios.TCSANOW)
    received = b""
    start = time.monotonic()
    next_send = start
    answered = False
    while time.monotonic() - start < timeout_s:
        now = time.monotonic()
        if now >= next_send:
            os.write(fd, b"status\r")
            print(f"shell-probe: [{now - start:5.1f} s] sent status", file=sys.stderr)
            next_send = now + 5.0
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                received += os.read(fd, 4096)
            except BlockingIOError:
                pass
            except OSError:  # EIO: qemu closed the pty (the VM is gone)
                break
        if STATUS_HEAD.search(received) and STATUS_LOOP.search(received):
            # The rest of the report (devices, faults) arrives in the same burst; give it 0.5 s.
            end = time.monotonic() + 0.5
            while time.monotonic() < end:
                if select.select([fd], [], [], 0.1)[0]:
                    received += os.read(fd, 4096)
            answered = True
            break
    os.close(fd)
    text = received.decode("utf-8", "replace").replace("\r\n", "\n").replace("\r", "\n")
    sys.stdout.write(text)
    elapsed = time.monotonic() - start
    verdict = "answered" if answered else "no status report"
    print(f"\nshell-probe: {verdict} after {elapsed:.1f} s ({len(received)} bytes)", file=sys.stderr)
    return 0 if answered else 1


if __name__ == "__main__":
    sys.exit(main())
