"""Script verbs: run ``scripts/<name>.py`` as ``__main__`` with the remaining arguments unchanged."""
from __future__ import annotations

import argparse
import os
import sys
import types
from contextlib import contextmanager
from pathlib import Path

from obm_msgs_py.errors import UsageError


def scripts_dir() -> Path | None:
    """The repository's ``scripts/`` directory (``OBM_SCRIPTS_DIR`` overrides the search).

    Searched like :func:`obm_plant.paths.config_dir`: walking up from this file (editable install),
    then from the current directory, for a ``scripts/`` next to ``config/rig.yaml``; then next to
    the config directory in use. None if there is none.
    """
    env = os.environ.get("OBM_SCRIPTS_DIR")
    if env:
        return Path(env)
    for start in (Path(__file__).resolve(), Path.cwd().resolve()):
        for parent in [start, *start.parents]:
            if (parent / "scripts").is_dir() and (parent / "config" / "rig.yaml").is_file():
                return parent / "scripts"
    try:
        from obm_plant.paths import config_dir
        cand = config_dir().parent / "scripts"
    except FileNotFoundError:
        return None
    return cand if cand.is_dir() else None


def script_path(verb) -> Path | None:
    """The file of a script verb, or None when it does not exist (the verb is not offered)."""
    d = scripts_dir()
    if d is None:
        return None
    p = d / verb.script
    return p if p.is_file() else None


@contextmanager
def _script_environment(path: Path, prog: str, argv):
    """sys.argv = [prog, *argv], the scripts directory importable, argparse errors in one line."""
    saved_argv, saved_error = sys.argv, argparse.ArgumentParser.error

    def one_line_error(parser, message):
        parser.exit(2, f"{parser.prog}: error: {message}\n")

    sys.argv = [prog, *argv]
    argparse.ArgumentParser.error = one_line_error
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))        # scripts import their siblings (run_rig, bench_*)
    try:
        yield
    finally:
        sys.argv = saved_argv
        argparse.ArgumentParser.error = saved_error


def _exec_as_main(path: Path) -> None:
    """Execute the file as ``__main__`` (like ``python path``; unlike runpy, sys.argv[0] stays the
    verb's name, which argparse shows as the program)."""
    module = types.ModuleType("__main__")
    module.__file__ = str(path)
    code = compile(path.read_bytes(), str(path), "exec")
    saved = sys.modules.get("__main__")
    sys.modules["__main__"] = module
    try:
        exec(code, module.__dict__)
    finally:
        if saved is not None:
            sys.modules["__main__"] = saved


def run_script(verb, argv) -> int:
    """Run the verb's script with ``argv``; its exit status. ``--help`` also prints the examples.

    A verb with ``loop`` whose script has no ``--loop`` of its own takes ``--loop``: the script runs
    again as long as it succeeds (until Ctrl-C).
    """
    path = script_path(verb)
    prog = f"obm {verb.name}"
    if path is None:
        where = scripts_dir()
        raise UsageError(f"'{prog}' needs scripts/{verb.script}, which is not in "
                       + (str(where) if where else "any scripts/ directory found (set OBM_SCRIPTS_DIR)"))
    if verb.loop and "--loop" in argv and b"--loop" not in path.read_bytes():
        rest = [a for a in argv if a != "--loop"]
        while (code := _run_once(verb, path, prog, rest)) == 0:
            pass
        return 0 if code == 130 else code              # Ctrl-C is how a loop ends
    code = _run_once(verb, path, prog, argv)
    if code == 0 and any(a in ("-h", "--help") for a in argv):
        if verb.loop and b"--loop" not in path.read_bytes():
            sys.stdout.write("\nobm adds:\n  --loop                play again when the end is reached (until Ctrl-C)\n")
        if verb.examples:
            sys.stdout.write(examples_text(verb))
    return code


def _run_once(verb, path: Path, prog: str, argv) -> int:
    code = 0
    with _script_environment(path, prog, argv):
        try:
            _exec_as_main(path)
        except SystemExit as exc:
            code = exc.code
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    return code


def examples_text(verb) -> str:
    return "\nexamples:\n" + "".join(f"  {e}\n" for e in verb.examples)
