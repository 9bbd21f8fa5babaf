"""``obm bag play``: republish a bag's topics with their recorded timing.

    obm bag play BAG [--rate X|max] [--topics T ...] [--domain-id N] [--no-clock] [--subscribers N]
                     [--match-timeout S] [--loop]

The replay is ``scripts/replay_bag.py`` of the checkout (beside config/), run as a child process with
the arguments unchanged; ``--loop`` plays again as long as a play succeeds (until Ctrl-C). The child's
error line is reported as this verb's (``obm bag play: error: ...``).
"""
from __future__ import annotations

import re
import subprocess
import sys

from obm_msgs_py.errors import RunFailed

from ..cli.args import run_main
from ..cli.registry import examples_text

PROG = "obm bag play"
_ERROR = re.compile(r"^(?:[\w.\-]+: )?error: (.*)$")


def replay_script():
    """The replay program: scripts/replay_bag.py beside the configuration directory in use."""
    from obm_plant.paths import config_dir
    path = config_dir().parent / "scripts" / "replay_bag.py"
    if not path.is_file():
        raise RunFailed(f"the replay program {path} is missing")
    return path


def play_once(argv) -> int:
    """One play with ``argv``: the child's exit status; its stdout passes through, its stderr too but
    for the usage text of a bad argument and its error line, which is reported as this verb's."""
    p = subprocess.Popen([sys.executable, str(replay_script()), *argv], stderr=subprocess.PIPE, text=True)
    _, err = p.communicate()
    code = p.wait()
    errors = []
    for line in err.splitlines():
        m = _ERROR.match(line)
        if m:
            errors.append(m.group(1))
        elif code != 2 or not line.startswith(("usage:", " ")):
            print(line, file=sys.stderr)
    for msg in errors:
        print(f"{PROG}: error: {msg}", file=sys.stderr)
    return code


def main(argv=None) -> int:
    def _main(args) -> int:
        args = list(sys.argv[1:] if args is None else args)
        if any(a in ("-h", "--help") for a in args):
            code = play_once(["--help"])
            sys.stdout.write("\nobm adds:\n  --loop                play again when the end is reached (until Ctrl-C)\n\n"
                             + examples_text(PROG))
            return code
        if "--loop" in args:
            rest = [a for a in args if a != "--loop"]
            while (code := play_once(rest)) == 0:
                pass
            return 0 if code == 130 else code              # Ctrl-C is how a loop ends
        return play_once(args)
    return run_main(_main, argv, prog=PROG)


if __name__ == "__main__":
    sys.exit(main())
