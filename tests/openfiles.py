"""What this test process has open, as the kernel lists it (/proc/self/fd), for tests of requests
that live as long as a file is open (the CPU latency request on /dev/cpu_dma_latency)."""
import os


def open_count(path: str) -> int:
    """How many of this process's open files are ``path``."""
    n = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            n += os.readlink(f"/proc/self/fd/{fd}") == path
        except OSError:          # the listing's own descriptor, gone by now
            pass
    return n
