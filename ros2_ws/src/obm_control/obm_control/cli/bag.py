"""``obm bag info | convert``: a bag's summary as ``ros2 bag info`` prints it (plus the run's
provenance), and one CSV or Parquet file per topic for pandas / MATLAB users.

Bags are read with the project's reader (:class:`obm_msgs_py.bag.BagReader`), which also reads a
bag whose writer was killed (no summary: counts from a scan).
"""
from __future__ import annotations

import csv
import time
from pathlib import Path

import yaml

from obm_msgs_py.errors import UsageError
from .fields import csv_text, flatten, to_plain

FORMATS = ("csv", "parquet")


def _open(path):
    from obm_msgs_py.bag import BagReader
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"bag {path} does not exist" + (" (a bag here is one .mcap file)" if p.is_dir() else ""))
    try:
        return BagReader(p)
    except Exception as exc:                       # noqa: BLE001 - any unreadable file: one line
        raise UsageError(f"{path} is not a readable MCAP bag: {exc}") from None


# ---------------------------------------------------------------------------------------------- info
def info_arguments(parser) -> None:
    parser.add_argument("bag", help="MCAP bag file")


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
    path = Path(args.bag)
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


# ---------------------------------------------------------------------------------------------- convert
def convert_arguments(parser) -> None:
    parser.add_argument("bag", help="MCAP bag file")
    parser.add_argument("--to", required=True, choices=FORMATS, help="output format")
    parser.add_argument("dir", help="output directory (created); one file per topic")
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


def convert(args) -> int:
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
