"""``obm``: the rig, its studies and a running ROS 2 graph from one command, ros2cli-style.

    obm <command> [<args>]        obm <command> --help        obm --help        obm --version

Every command reports an error as one line on stderr (``obm <command>: error: …``) with a non-zero
exit status, never a traceback (set ``OBM_DEBUG=1`` to get one).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from obm_msgs_py.errors import expected_errors, report

from .args import ArgumentParser
from .registry import SECTIONS, VERBS, Verb, examples_text


def version() -> str:
    """The installed obm_control package's version ("unknown" when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version as pkg_version
    try:
        return pkg_version("obm_control")
    except PackageNotFoundError:
        return "unknown"


def top_help() -> str:
    lines = ["usage: obm <command> [<args>]", "",
             "The OBM rig emulator and robust-control toolkit, ros2-style. `obm <command> --help` shows a",
             "command's options and examples; `obm --version` the package version.", ""]
    for title in SECTIONS:
        verbs = [v for v in VERBS if v.section == title]
        if verbs:
            lines.append(f"{title}:")
            lines += [f"  {v.name:<18} {v.summary}" for v in verbs]
            lines.append("")
    lines += ["environment: ROS_DOMAIN_ID (the graph's domain), ROS_AUTOMATIC_DISCOVERY_RANGE (default",
              "LOCALHOST), OBM_CONFIG_DIR (config/), OBM_DEBUG=1 (tracebacks)."]
    return "\n".join(lines) + "\n"


def group_help(first: str) -> str:
    verbs = [v for v in VERBS if v.words[0] == first and len(v.words) > 1]
    lines = [f"usage: obm {first} <{'|'.join(v.words[1] for v in verbs)}> [<args>]", ""]
    lines += [f"  {v.name:<18} {v.summary}" for v in verbs]
    return "\n".join(lines) + "\n"


def find_verb(argv: list[str]) -> tuple[Verb | None, list[str]]:
    """The longest verb whose words start ``argv``, and the remaining arguments."""
    best = None
    for v in VERBS:
        n = len(v.words)
        if tuple(argv[:n]) == v.words and (best is None or n > len(best.words)):
            best = v
    return best, (argv[len(best.words):] if best else argv)


def run_native(verb: Verb, argv: list[str]) -> int:
    module_name, func_name = verb.handler.split(":")
    module = importlib.import_module(f"{__package__}.{module_name}")
    parser = ArgumentParser(prog=f"obm {verb.name}", description=verb.summary,
                            epilog=examples_text(f"obm {verb.name}"),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    getattr(module, f"{func_name}_arguments")(parser)
    args = parser.parse_args(argv)
    return int(getattr(module, func_name)(args) or 0)


def run_module(verb: Verb, argv: list[str]) -> int:
    return int(importlib.import_module(verb.module).main(argv) or 0)


def _fail(prog: str, message: str, code: int) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return code


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        sys.stdout.write(top_help())
        return 0
    if argv[0] == "--version":
        print(f"obm {version()}")
        return 0
    verb, rest = find_verb(argv)
    if verb is None:
        group = [v for v in VERBS if v.words[0] == argv[0] and len(v.words) > 1]
        if group and (len(argv) == 1 or argv[1] in ("-h", "--help")):
            sys.stdout.write(group_help(argv[0]))
            return 0
        if group:
            return _fail(f"obm {argv[0]}", f"unknown command {argv[1]!r}; allowed: "
                         + ", ".join(v.words[1] for v in group), 2)
        firsts = dict.fromkeys(v.words[0] for v in VERBS)
        return _fail("obm", f"unknown command {argv[0]!r}; allowed: {', '.join(firsts)} (obm --help)", 2)
    prog = f"obm {verb.name}"
    try:
        return run_module(verb, rest) if verb.module else run_native(verb, rest)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:              # `obm ... | head`: the reader left; exit quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except SystemExit as exc:            # argparse --help / errors of native verbs
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except expected_errors() as exc:
        if os.environ.get("OBM_DEBUG"):
            raise
        return report(prog, exc)
    except Exception as exc:             # noqa: BLE001 - the one error style: never a traceback
        if os.environ.get("OBM_DEBUG"):
            raise
        text = str(exc).strip().splitlines()
        return _fail(prog, f"{type(exc).__name__}: {text[0] if text else 'unexpected error'}", 1)


if __name__ == "__main__":
    sys.exit(main())
