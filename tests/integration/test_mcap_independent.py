"""hytrack's MCAP logs read by an independent reader: ``@mcap/core`` (the one Foxglove uses).

``mcap_read.cjs`` runs under node with ``@mcap/core``, ``@mcap/support`` (zstd) and
``@mcap/nodejs`` installed by npm into a cache folder (``~/.cache/hytrack/node-mcap-*`` or
under ``XDG_CACHE_HOME``) on first use. Without node or npm, or when the install fails, the
tests skip and say why.

Checked on a ``hytrack sim`` log and on a ``hytrack fly`` run log: the file validates
(CRCs of chunks and attachments, summary, statistics), the messages counted per topic equal
what our reader counts and what the statistics record says, every payload decodes with
Foxglove's own decoders (JSON, and CDR through ``@foxglove/rosmsg`` and
``@foxglove/rosmsg2-serialization`` for the numeric topics) to the numbers our reader gives,
messages are in log-time order per topic, the Foxglove topics carry the well-known
``jsonschema`` Foxglove names, and every numeric leaf of every message is typed
``number``/``integer`` by its schema (so plots can address it). A truncated file streams
as far as its last complete record, the same messages as our reader recovers.

``pymcap-cli doctor`` (PyPI, in the ``dev`` extra; installed by the set-up when missing, else
skipped), a checker of the MCAP container specification on its own reader, passes both logs
with no error or warning and calls the truncated file what it is.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from clients import pip_install
from conftest import free_base_port, hytrack_command, npm_modules, spawn_hytrack
from test_log_faults import LOG_INCOMPLETE, fly_args, recover, the_line

from ground.live import GROUND_TRACKER, GROUND_TRACKER_SCHEMA
from logs import schemas
from logs.reader import read_log

SCRIPT = Path(__file__).with_name("mcap_read.cjs")
PACKAGES = (
    "@mcap/core@^2",
    "@mcap/support@^1",
    "@mcap/nodejs@^1",
    "@foxglove/rosmsg@^5",  # Foxglove's ROS 2 .msg parser and CDR reader: how Foxglove
    "@foxglove/rosmsg2-serialization@^3",  # decodes our numeric topics
)
NODE_TIMEOUT_S = 60.0
NUMERIC = ("number", "integer")
FOXGLOVE_TOPICS = {
    schemas.VEHICLE_POSE: "foxglove.PoseInFrame",
    schemas.REFERENCE_POSE: "foxglove.PoseInFrame",
    schemas.TRANSFORM: "foxglove.FrameTransform",
    schemas.LOG: "foxglove.Log",
}


@pytest.fixture(scope="session")
def node_modules() -> Path:
    """A node_modules folder with the MCAP packages (npm-installed once into a cache)."""
    return npm_modules(PACKAGES, "mcap", "the independent MCAP reader")


def node_read(modules: Path, mode: str, path: Path) -> dict[str, Any]:
    done = subprocess.run(
        ["node", str(SCRIPT), mode, str(path)],
        capture_output=True,
        text=True,
        timeout=NODE_TIMEOUT_S,
        env={**os.environ, "NODE_PATH": str(modules)},
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A ``hytrack sim`` log (10 s: several 1 MiB chunks, so a cut one keeps some) and a
    ``hytrack fly`` log (0.5 s) of the paper,
    made side by side."""
    d = tmp_path_factory.mktemp("mcap")
    fly_args = [
        "fly", "--duration", "0.5", "--quiet", "--base-port", str(free_base_port()),
        "--gcs-out-port", str(free_base_port()), "--run-dir", str(d / "fly"),
    ]  # fmt: skip
    procs = {
        "sim": spawn_hytrack("sim", "--duration", "10", "--log", str(d / "sim.mcap"), cwd=d),
        "fly": spawn_hytrack(*fly_args, cwd=d),
    }
    for name, proc in procs.items():
        try:
            out, _ = proc.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        assert proc.returncode == 0, f"hytrack {name}: {out.decode(errors='replace')}"
    return d


def _wire_schema(spec: schemas.TopicSpec) -> dict[str, Any]:
    """The topic's JSON Schema with its fields named as a reader of the file sees them (the
    lower-case ROS 2 names of a CDR topic)."""
    if spec.layout is None:
        return spec.schema
    props = {k.lower(): v for k, v in spec.schema["properties"].items()}
    return {**spec.schema, "properties": props}


def schema_type_at(schema: dict[str, Any], path: str) -> str | None:
    """The JSON type the schema gives the leaf at ``a.b[2].c`` (None if it gives none)."""
    node: dict[str, Any] = schema
    for part in path.replace("[", ".[").split("."):
        if part.startswith("["):
            node = node.get("items", {})
        else:
            node = node.get("properties", {}).get(part, {})
    if "type" in node:
        return node["type"]
    consts = [alt.get("const") for alt in node.get("oneOf", [])]
    if consts and all(isinstance(c, int) and not isinstance(c, bool) for c in consts):
        return "integer"  # an enumeration such as foxglove.LogLevel
    return None


@pytest.mark.parametrize("log_name", ["sim.mcap", "fly/run.mcap"])
def test_node_reader_validates_and_counts_what_we_wrote(
    node_modules: Path, logs_dir: Path, log_name: str
) -> None:
    path = logs_dir / log_name
    report = node_read(node_modules, "indexed", path)
    assert "error" not in report, report["error"]
    ours = read_log(path)
    assert not ours.truncated

    counts = {topic: t["count"] for topic, t in report["topics"].items()}
    assert counts == {topic: ours.count(topic) for topic in schemas.TOPICS if ours.count(topic)}
    assert counts[schemas.TRACKER] > 100
    assert report["statistics"]["by_topic"] == counts
    assert report["statistics"]["message_count"] == sum(counts.values())
    assert report["bad_json"] == 0
    assert all(t["out_of_order"] == 0 for t in report["topics"].values())
    assert report["compression"] == ["zstd"]
    assert "hytrack.run" in report["metadata"]
    assert [a["name"] for a in report["attachments"]] == [schemas.CONFIG_ATTACHMENT_NAME]

    for channel in report["channels"]:
        topic = channel["topic"]
        spec = schemas.TOPICS[topic]
        assert channel["message_encoding"] == spec.message_encoding
        assert channel["schema"] == spec.schema_name
        if topic in FOXGLOVE_TOPICS:
            assert channel["schema"] == FOXGLOVE_TOPICS[topic]
            assert channel["message_encoding"] == "json"
        elif spec.layout is not None:
            assert channel["message_encoding"] == "cdr"
            assert channel["schema"].startswith("hytrack/msg/")
        else:
            assert channel["schema"].startswith("hytrack.")
    for schema in report["schemas"]:
        assert schema["encoding"] in ("jsonschema", "ros2msg") and schema["valid"], schema
    # Foxglove's decoders give the numbers our reader gives, bit for bit (ROS 2 field names
    # are lower case: /tracker's V2 is v2 there, logs.cdr)
    for topic, seen in report["topics"].items():
        mine = ours.messages(topic)[0]
        if schemas.TOPICS[topic].layout is not None:
            mine = {k.lower(): v for k, v in mine.items()}
        assert seen["first"] == mine, topic

    for topic, seen in report["topics"].items():
        schema = _wire_schema(schemas.TOPICS[topic])
        untyped = [p for p in seen["numeric"] if schema_type_at(schema, p) not in NUMERIC]
        assert not untyped, f"{topic}: numeric fields the schema does not type as numbers"


def test_a_truncated_log_streams_as_far_as_it_goes(node_modules: Path, logs_dir: Path) -> None:
    cut = _cut(logs_dir)
    indexed = node_read(node_modules, "indexed", cut)
    assert "error" in indexed  # no footer, no summary: the indexed reader refuses it

    report = node_read(node_modules, "stream", cut)
    assert report["error"] is None and report["done"] is False
    assert report["bad_json"] == 0
    ours = read_log(cut)
    assert ours.truncated
    counts = {topic: t["count"] for topic, t in report["topics"].items()}
    assert counts == {topic: ours.count(topic) for topic in schemas.TOPICS if ours.count(topic)}
    full = read_log(logs_dir / "sim.mcap")
    assert 0 < counts[schemas.TRACKER] < full.count(schemas.TRACKER)


def test_schema_type_at_walks_objects_arrays_and_enumerations() -> None:
    pose = schemas.TOPICS[schemas.VEHICLE_POSE].schema
    assert schema_type_at(pose, "pose.position.x") == "number"
    assert schema_type_at(pose, "timestamp.nsec") == "integer"
    assert schema_type_at(pose, "frame_id") == "string"
    assert schema_type_at(pose, "pose.nothing") is None
    assert schema_type_at(schemas.TOPICS[schemas.VEHICLE_STATE].schema, "q_wb[3]") == "number"
    assert schema_type_at(schemas.TOPICS[schemas.LOG].schema, "level") == "integer"


LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "hytrack.json"


def _panel_ids(tree: Any) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    return _panel_ids(tree["first"]) + _panel_ids(tree["second"])


def _split_path(value: str, topics: list[str]) -> tuple[str, str]:
    """``/vehicle/state.p_w_m[0]`` -> (``/vehicle/state``, ``p_w_m[0]``): the longest topic."""
    for topic in sorted(topics, key=len, reverse=True):
        if value.startswith(topic + "."):
            return topic, value[len(topic) + 1 :]
    raise AssertionError(f"plot path {value!r} names no topic of the log")


def test_the_foxglove_layout_addresses_what_the_log_holds(
    node_modules: Path, logs_dir: Path
) -> None:
    """Every panel of docs/foxglove/hytrack.json shows a topic and field that a fly log has,
    as Foxglove's reader decodes it: plot paths end on numeric leaves (the paths of
    ``hytrack ground --foxglove``'s ``/ground/tracker``, on numbers of its schema)."""
    layout = json.loads(LAYOUT.read_text())
    panels = layout["configById"]
    assert sorted(_panel_ids(layout["layout"])) == sorted(panels)
    report = node_read(node_modules, "indexed", logs_dir / "fly" / "run.mcap")
    schema_of = {c["topic"]: c["schema"] for c in report["channels"]}
    plotted = []
    for panel_id, config in panels.items():
        kind = panel_id.split("!", 1)[0]
        if kind == "Plot":
            for path in config["paths"]:
                if path["value"].startswith(GROUND_TRACKER + "."):  # hytrack ground --foxglove
                    field = path["value"].removeprefix(GROUND_TRACKER + ".")
                    kinds = GROUND_TRACKER_SCHEMA["properties"][field]["type"]
                    assert {"number", "integer"} & set(kinds), path["value"]
                    continue
                topic, field = _split_path(path["value"], list(report["topics"]))
                assert field in report["topics"][topic]["numeric"], path["value"]
                plotted.append(path["value"])
        elif kind == "3D":
            assert config["followTf"] == schemas.WORLD_FRAME_ID
            for topic in config["topics"]:
                assert schema_of[topic] in ("foxglove.PoseInFrame", "foxglove.FrameTransform")
        elif kind == "RosOut":  # the Log panel
            assert schema_of[config["topicToRender"]] == "foxglove.Log"
        else:
            raise AssertionError(f"unexpected panel {panel_id}")
    for wanted in ("position_error_m", "omega_error_rad_s", ".h", ".v2", "thrust_n"):
        assert any(p.endswith(wanted) for p in plotted), wanted


@pytest.fixture(scope="session")
def mcap_doctor() -> str:
    """The ``pymcap-cli`` executable (installed into this environment when missing)."""
    here = Path(sys.executable).with_name("pymcap-cli")
    if not here.exists() and shutil.which("pymcap-cli") is None:
        reason = pip_install("pymcap-cli")
        if reason is not None:
            pytest.skip(f"pymcap-cli is not installed and could not be: {reason}")
    return str(here) if here.exists() else str(shutil.which("pymcap-cli"))


def _cut(logs_dir: Path) -> Path:
    """The sim log cut at 3/5 of its bytes, as a killed writer leaves it: mid-chunk."""
    cut = logs_dir / "cut.mcap"
    if not cut.exists():
        whole = (logs_dir / "sim.mcap").read_bytes()
        cut.write_bytes(whole[: len(whole) * 3 // 5])
    return cut


@pytest.fixture(scope="module")
def doctor_reports(mcap_doctor: str, logs_dir: Path) -> dict[str, tuple[list, dict]]:
    """``pymcap-cli doctor --format jsonl`` on the logs and the cut one, run side by side:
    by file name, its findings and its summary line."""
    paths = {
        "sim.mcap": logs_dir / "sim.mcap",
        "fly/run.mcap": logs_dir / "fly" / "run.mcap",
        "cut.mcap": _cut(logs_dir),
    }
    procs = {
        name: subprocess.Popen(
            [mcap_doctor, "doctor", "--format", "jsonl", str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name, path in paths.items()
    }
    reports = {}
    for name, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=NODE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        records = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
        summaries = [r for r in records if r.get("type") == "summary"]
        assert len(summaries) == 1, f"doctor {name}: {out}{err}"
        reports[name] = ([r for r in records if r.get("type") == "finding"], summaries[0])
    return reports


@pytest.mark.parametrize("log_name", ["sim.mcap", "fly/run.mcap"])
def test_mcap_doctor_passes_our_logs(
    doctor_reports: dict[str, tuple[list, dict]], logs_dir: Path, log_name: str
) -> None:
    findings, summary = doctor_reports[log_name]
    serious = [f for f in findings if f["severity"] in ("error", "warning")]
    assert not serious, serious
    assert (summary["errors"], summary["warnings"], summary["complete"]) == (0, 0, True)
    ours = read_log(logs_dir / log_name)
    assert summary["messages"] == sum(ours.count(topic) for topic in schemas.TOPICS)


def test_mcap_doctor_calls_a_truncated_log_truncated(
    doctor_reports: dict[str, tuple[list, dict]],
) -> None:
    findings, summary = doctor_reports["cut.mcap"]
    codes = {f["code"] for f in findings if f["severity"] == "error"}
    assert {"MISSING_FOOTER", "TRUNCATED_RECORD_BODY"} <= codes, codes
    assert summary["errors"] > 0


def _run_log_writer(launcher: int) -> int | None:
    """The pid of ``hytrack fly``'s run-log writer (a child of ``launcher`` named
    ``hytrack-runlog``), None while there is none."""
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        ppid = int(stat[stat.rindex(")") + 2 :].split()[1])
        if ppid == launcher and name == "hytrack-runlog":
            return int(proc.name)
    return None


@pytest.mark.parametrize(
    ("mode", "duration", "spool_bytes"),
    [("--lockstep", 60.0, 1_000_000), ("--realtime", 3.0, 150_000), ("--lockstep", 20.0, 0)],
)
def test_a_killed_run_log_writer_leaves_spools_that_make_an_indexed_log(
    node_modules: Path, tmp_path: Path, mode: str, duration: float, spool_bytes: int
) -> None:
    """``kill -9`` of the run's log writer mid-flight (or at once: before it wrote anything):
    the flight flies to its end, the command says so in one line (exit 5), and the recovery it
    prints writes a run.mcap that ``@mcap/core``'s indexed reader reads whole."""
    run_dir = tmp_path / "run"
    args = fly_args(run_dir, mode, "--duration", f"{duration:g}")
    fly = subprocess.Popen(hytrack_command(*args), cwd=tmp_path, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)  # fmt: skip
    spool = run_dir / "controller.mcap.spool"
    killed = False
    deadline = time.monotonic() + 120
    while fly.poll() is None and time.monotonic() < deadline:
        writer = _run_log_writer(fly.pid)
        if writer is not None and spool.exists() and spool.stat().st_size > spool_bytes:
            os.kill(writer, signal.SIGKILL)
            killed = True
            break
        time.sleep(0.01)
    out, err = fly.communicate(timeout=300)
    assert killed, "the flight ended before its writer could be killed"
    done = subprocess.CompletedProcess(fly.args, fly.returncode, out, err)
    assert done.returncode == LOG_INCOMPLETE, err
    line = the_line(done)
    assert "the run's log writer was killed (signal 9)" in line and "all of it" in line
    assert f"flight       {duration:.3f} s simulated" in out  # flown to its end
    recovered = recover(line, run_dir)
    assert recovered.returncode == 0, recovered.stderr
    report = node_read(node_modules, "indexed", run_dir / "run.mcap")
    assert "error" not in report, report["error"]
    ours = read_log(run_dir / "run.mcap")
    counts = {topic: t["count"] for topic, t in report["topics"].items()}
    assert counts == {topic: ours.count(topic) for topic in schemas.TOPICS if ours.count(topic)}
    steps = [m["t_s"] for m in ours.messages(schemas.TRACKER)]
    assert counts[schemas.TRACKER] == len(steps)
    if mode == "--lockstep":  # every step; in real time a late state may be skipped
        assert len(steps) == duration * 250 + 1
    assert len(steps) >= 0.98 * duration * 250
    assert steps[-1] == pytest.approx(duration, abs=0.005)
    assert all(t["out_of_order"] == 0 for t in report["topics"].values())
