"""``obm bag info | export | recover | play``: a bag's summary as ``ros2 bag info`` prints it (plus
the run's provenance), one CSV or Parquet file per topic for pandas / MATLAB users, a killed
recording rewritten so every rosbag2 tool reads it, and the recorded topics republished with their
timing (``ros2 bag play``).

Bags are read with the project's reader (:class:`obm_msgs_py.bag.BagReader`), which also reads a
bag whose writer was killed (no summary: counts from a scan).
"""
from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import yaml

from obm_msgs_py.errors import UsageError
from .fields import csv_text, flatten, to_plain

FORMATS = ("csv", "parquet")


def bag_file(path) -> Path:
    """The .mcap file of a bag argument: the file itself, or the one .mcap file of a bag directory
    (what ``ros2 bag`` takes)."""
    p = Path(path)
    if p.is_dir():
        found = sorted(p.glob("*.mcap"))
        if len(found) != 1:
            raise UsageError(f"{path} is a directory with {len(found) or 'no'} .mcap file{'s' * (len(found) != 1)}; "
                             "give the bag's .mcap file")
        return found[0]
    if not p.exists():
        raise UsageError(f"bag {path} does not exist")
    return p


def _open(path):
    from obm_msgs_py.bag import BagFileError, BagReader
    p = bag_file(path)
    try:
        return BagReader(p)
    except BagFileError:                           # one line naming the file and what is wrong
        raise
    except Exception as exc:                       # noqa: BLE001 - a decoder's own error: still one line
        text = str(exc).strip().splitlines()
        raise UsageError(f"{p} cannot be read as an MCAP bag ({type(exc).__name__}"
                         + (f": {text[0]}" if text else "") + ")") from None


def _bag_arg(parser, what: str = "MCAP bag: the .mcap file, or a bag directory holding one") -> None:
    parser.add_argument("bag", help=what)


# ---------------------------------------------------------------------------------------------- info
def info_arguments(parser) -> None:
    _bag_arg(parser)


def _size(n: int) -> str:
    size, units = float(n), ("B", "KiB", "MiB", "GiB", "TiB")
    i = 0
    while size >= 1024 and i < len(units) - 1:
        size, i = size / 1024, i + 1
    return f"{size:.1f} {units[i]}" if i else f"{n} B"


def _time_point(ns: int) -> str:
    """rosbag2's format: 'Jan  1 1970 00:00:19.990000000 (19.990000000)' (local time)."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return f"{time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))}.{nsec:09d} ({sec}.{nsec:09d})"


def bag_summary(bag) -> dict:
    """Figures ``ros2 bag info`` prints: start/end log time [ns], message count, per-topic rows."""
    stats = bag.statistics
    if stats is not None and stats.message_count:
        start, end = stats.message_start_time, stats.message_end_time
    else:                                          # unfinalised, or no statistics: scan the log times
        times = [m.log_time_ns for m in bag.messages(decode=False, log_time_order=False)]
        start, end = (min(times), max(times)) if times else (0, 0)
    topics = [{"name": t.name, "type": t.type, "count": t.message_count, "serialization_format": t.message_encoding}
              for t in bag.topics.values()]
    return {"start_ns": start, "end_ns": end, "duration_ns": end - start, "messages": bag.message_count,
            "topics": topics}


def provenance(bag) -> list[tuple[str, str]]:
    """Scenario, run record, design attachments and commit (when recorded) of an obm bag."""
    from obm_control.baglog import RUN_RECORD, SCENARIO_RECORD
    rows = []
    sc = bag.metadata(SCENARIO_RECORD)
    if sc is not None:
        try:
            d = yaml.safe_load(sc.get("yaml", "")) or {}
        except yaml.YAMLError:
            d = {}
        ctrl = d.get("controller") or {}
        ctrl = ctrl.get("name", "") if isinstance(ctrl, dict) else ctrl
        parts = [f"{k} {v}" for k, v in (("problem", d.get("problem")), ("controller", ctrl),
                                         ("base source", d.get("base_source")), ("duration", d.get("duration")),
                                         ("Ts", d.get("Ts"))) if v not in (None, "")]
        rows.append(("Scenario", f"{d.get('name', '?')} ({', '.join(parts)})" if parts else str(d.get("name", "?"))))
    run = bag.metadata(RUN_RECORD) or {}
    if run:
        rows.append(("Run", ", ".join(f"{k} {v}" for k, v in run.items() if k != "commit")))
    designs = [a.name for a in bag.attachments() if a.name.endswith(".json")]
    if designs:
        rows.append(("Designs", ", ".join(designs)))
    commit = run.get("commit") or bag.custom_data.get("commit") or (sc or {}).get("commit")
    if commit:
        rows.append(("Commit", commit))
    rows.append(("Finalized", "yes" if bag.finalized else
                 "no (writer did not close it" + (f"; tail: {bag.tail_error}" if bag.tail_error else "") + ")"))
    return rows


def info(args) -> int:
    path = bag_file(args.bag)
    with _open(path) as bag:
        s = bag_summary(bag)
        md = bag.rosbag2_metadata() or {}
        prov = provenance(bag)
    pad = " " * 19
    lines = ["", f"Files:             {path.name}", f"Bag size:          {_size(path.stat().st_size)}",
             f"Storage id:        {md.get('storage_identifier', 'mcap')}",
             f"ROS Distro:        {md.get('ros_distro') or 'unknown'}",
             f"Duration:          {s['duration_ns'] // 1_000_000_000}.{s['duration_ns'] % 1_000_000_000:09d}s",
             f"Start:             {_time_point(s['start_ns'])}", f"End:               {_time_point(s['end_ns'])}",
             f"Messages:          {s['messages']}"]
    rows = [f"Topic: {t['name']} | Type: {t['type']} | Count: {t['count']} | "
            f"Serialization Format: {t['serialization_format']}" for t in s["topics"]]
    lines.append("Topic information: " + (("\n" + pad).join(rows) if rows else ""))
    lines += ["Service:           0", "Service information: ", ""]
    lines += [f"{k + ':':<19}{v}" for k, v in prov]
    print("\n".join(lines))
    return 0


# ---------------------------------------------------------------------------------------------- export
def export_arguments(parser) -> None:
    _bag_arg(parser)
    parser.add_argument("--to", required=True, choices=FORMATS,
                        help="file format: csv (floats written exactly) or parquet (typed columns)")
    parser.add_argument("dir", help="output directory (created); one file per topic, named after it "
                                    "(/obm/joint_states -> obm_joint_states.csv)")
    parser.add_argument("--topics", nargs="+", metavar="T", help="only these topics (default: all)")


def file_stem(topic: str) -> str:
    """'/obm/joint_states' -> 'obm_joint_states'."""
    return topic.strip("/").replace("/", "_") or "root"


def topic_table(bag, topic: str, type_name: str) -> tuple[list[str], list[dict]]:
    """Columns (``log_time_ns`` first, then flattened fields in first-seen order) and rows."""
    from rclpy.serialization import deserialize_message

    from obm_msgs_py.topics import message_class
    try:
        cls = message_class(type_name)
    except LookupError as exc:
        raise UsageError(f"{topic}: {exc}") from None
    columns: dict[str, None] = {"log_time_ns": None}
    rows = []
    for rec in bag.messages([topic], decode=False):
        row = {"log_time_ns": rec.log_time_ns}
        row.update(flatten(to_plain(deserialize_message(rec.data, cls))))
        columns.update(dict.fromkeys(row))
        rows.append(row)
    return list(columns), rows


def write_csv(path: Path, columns, rows) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for row in rows:
            w.writerow([csv_text(row.get(c)) for c in columns])


def write_parquet(path: Path, columns, rows) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.table({c: pa.array([row.get(c) for row in rows]) for c in columns})
    pq.write_table(table, path)


def export(args) -> int:
    out = Path(args.dir)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out} exists and is not a directory")
    with _open(args.bag) as bag:
        infos = bag.topics
        names = args.topics or list(infos)
        missing = [n for n in names if n not in infos]
        if missing:
            raise UsageError(f"topics not in the bag: {', '.join(missing)}; recorded: {', '.join(infos)}")
        out.mkdir(parents=True, exist_ok=True)
        for name in names:
            columns, rows = topic_table(bag, name, infos[name].type)
            path = out / f"{file_stem(name)}.{args.to}"
            (write_csv if args.to == "csv" else write_parquet)(path, columns, rows)
            print(f"{name} -> {path} ({len(rows)} rows, {len(columns)} columns)")
    return 0


# ---------------------------------------------------------------------------------------------- recover
def recover_arguments(parser) -> None:
    _bag_arg(parser, "the recording whose writer was killed (.mcap file)")
    parser.add_argument("-o", "--output", metavar="PATH",
                        help="write the recovered bag to PATH (default: rewrite BAG in place; the new file "
                             "replaces it only once complete)")


def recover(args) -> int:
    """A killed recording (no summary, no footer) rewritten as a finalised bag (obm_msgs_py.bag.recover)."""
    from obm_msgs_py.bag import recover as rewrite
    src = bag_file(args.bag)
    with _open(src) as bag:
        finalized = bag.finalized
    if finalized and args.output is None:
        print(f"{src} is finalised already; nothing to recover")
        return 0
    r = rewrite(src, args.output)
    topics = ", ".join(f"{t} {n}" for t, n in r["topics"].items())
    print(f"{r['output']}: {r['messages']} messages ({topics or 'no topics'})")
    if r["dropped_bytes"] or r["tail_error"]:
        why = f" ({r['tail_error']})" if r["tail_error"] else ""
        print(f"dropped the incomplete tail of {src}: {r['dropped_bytes']} bytes after the last complete "
              f"record{why}; what the writer had not yet written is not in the file")
    return 0


# ---------------------------------------------------------------------------------------------- play
def _rate(text: str):
    if text == "max":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"--rate {text!r}: a positive speed factor or 'max'")
    return value


def _hz(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"--clock {text!r}: a positive frequency in Hz "
                                         "(give the bag before a bare --clock)")
    return value


def play_arguments(parser) -> None:
    _bag_arg(parser)
    parser.add_argument("-r", "--rate", type=_rate, default=1.0, metavar="RATE",
                        help="speed factor (2 = twice as fast; default 1) or 'max' (as fast as the "
                             "subscribers acknowledge)")
    parser.add_argument("-l", "--loop", action="store_true",
                        help="play again from the start when the end is reached, until Ctrl-C")
    parser.add_argument("--topics", nargs="+", metavar="T",
                        help="replay only these topics (default: every recorded topic but /clock)")
    parser.add_argument("--clock", nargs="?", const=True, default=False, type=_hz, metavar="HZ",
                        help="publish /clock (the playback time): alone, before each new log time; with HZ, "
                             "HZ times per second (as ros2 bag play --clock HZ). Default: no /clock")
    parser.add_argument("--subscribers", type=int, default=1, metavar="N",
                        help="matched subscriptions every replayed topic (and /clock) needs before the first "
                             "message (default 1; 0 = publish without waiting)")
    parser.add_argument("--match-timeout", type=float, default=10.0, metavar="S",
                        help="wait at most S s for the subscribers (default 10)")
    parser.add_argument("--ack-timeout", type=float, default=10.0, metavar="S",
                        help="wait at most S s for the subscribers to acknowledge the reliable messages (default 10)")
    parser.add_argument("--domain-id", type=int, metavar="N", help="ROS_DOMAIN_ID (default: the environment's)")


def play(args) -> int:
    """Republish the bag (obm_msgs_py.bag.play); Ctrl-C ends it (exit status 0)."""
    from obm_msgs_py.bag import play as replay
    from .ros import cli_node, interrupted
    path = bag_file(args.bag)
    with _open(path):                              # a file that is not a bag: said before joining the graph
        pass
    with cli_node(args, name="bag_play") as (node, _executor):
        r = replay(bag=path, rate=args.rate, topics=args.topics, clock=args.clock, loops=None if args.loop else 1,
                   subscribers=args.subscribers, match_timeout=args.match_timeout, ack_timeout=args.ack_timeout,
                   node=node, should_stop=interrupted)
    published = ", ".join(f"{k} {v}" for k, v in r["published"].items()) or "nothing"
    print(f"published {published}" + (f", /clock {r['clock']}" if args.clock is not False else "")
          + (f" ({r['loops']} loops)" if args.loop else "") + (" (stopped)" if r["stopped"] else ""))
    if r["delivered"]:
        print("delivered " + ", ".join(f"{k} {v}" for k, v in r["delivered"].items())
              + "  (acknowledged by every matched subscriber)")
    return 0
