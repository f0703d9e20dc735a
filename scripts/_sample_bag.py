"""Check a recorded lockstep session against its scenario (used by scripts/record_sample.sh).

    python scripts/_sample_bag.py BAG [--write-readme] [--max-bytes N]

BAG is a run_all.sh --lockstep session directory holding scenario.yaml. Checked (exit 1 naming
the first failure, else 0 and a per-topic table on stdout):
- metadata.yaml's per-topic counts equal the MCAP's statistics;
- scenario.yaml loads (eaob_teleop.scenario.load_scenario) and gives N = round(duration_s / dt) + 1;
- /clock and each side's per-step topics (hw/encoder, truth, joint_states, estimate, torque_cmd,
  hw/torque, outbound) hold N messages stamped t_0 .. t_{N-1}, each exactly once (header.stamp;
  outbound: send_stamp), and outbound's seq is 0 .. N-1: what phantom_sim, device, observer and
  controller publish, one message each per step;
- each side's inbound holds the packets the offline runner's channel delivers for the same
  scenario (the lockstep relay reproduces it), seqs increasing without duplicates;
- the directory is smaller than --max-bytes (default 5 MB).
``--write-readme`` writes BAG/README.md (how it was recorded, topics, counts, size).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from eaob_teleop.bag import BagError, BagReader, load_metadata
from eaob_teleop.scenario import load_scenario
from eaob_teleop.errors import ConfigError

SIDES = ("master", "slave")
PER_STEP = ("hw/encoder", "truth", "joint_states", "estimate", "torque_cmd", "hw/torque", "outbound")


class CheckError(Exception):
    """A check failed (the message says which)."""


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def check(bag: Path, max_bytes: int) -> dict:
    """Run every check; returns the figures README.md shows. Raises CheckError."""
    from eaob_teleop.run.bilateral import run_bilateral

    cfg = load_scenario(bag / "scenario.yaml")
    N = int(round(cfg.duration_s / cfg.dt)) + 1
    dt_ns = int(round(cfg.dt * 1e9))
    want = [k * dt_ns for k in range(N)]
    with BagReader(bag) as r:
        counts, topics = r.counts, r.topics
        meta = {t["topic_metadata"]["name"]: t["message_count"]
                for t in load_metadata(bag)["topics_with_message_count"]}
        if meta != counts:
            raise CheckError(f"metadata.yaml counts {meta} != MCAP counts {counts}")
        per_step = ["/clock"] + [f"/{s}/{t}" for s in SIDES for t in PER_STEP]
        inbound = [f"/{s}/inbound" for s in SIDES]
        stamps: dict[str, list[int]] = {t: [] for t in per_step}
        seqs: dict[str, list[int]] = {t: [] for t in inbound + [f"/{s}/outbound" for s in SIDES]}
        for m in r.decoded_messages(per_step + inbound):
            if m.topic == "/clock":
                stamps[m.topic].append(_ns(m.msg.clock))
            elif m.topic.endswith("/outbound"):
                stamps[m.topic].append(_ns(m.msg.send_stamp))
            elif m.topic in stamps:
                stamps[m.topic].append(_ns(m.msg.header.stamp))
            if m.topic in seqs:
                seqs[m.topic].append(int(m.msg.seq))
        duration_ns, start_ns = r.duration_ns, r.start_ns
    for t in per_step:
        if sorted(stamps[t]) != want:
            raise CheckError(f"{t}: {len(stamps[t])} messages, stamps not t_0 .. t_{N - 1} once each "
                             f"(N = {N})")
    for s in SIDES:
        if seqs[f"/{s}/outbound"] != list(range(N)):
            raise CheckError(f"/{s}/outbound: seq is not 0 .. {N - 1}")
    off = run_bilateral(cfg, progress=False)
    delivered = {"slave": off.channel_log["forward"]["delivered"],
                 "master": off.channel_log["backward"]["delivered"]}
    for s in SIDES:
        q = seqs[f"/{s}/inbound"]
        if len(q) != delivered[s] or q != sorted(set(q)):
            raise CheckError(f"/{s}/inbound: {len(q)} packets (offline channel delivered "
                             f"{delivered[s]}), or seqs not increasing/unique")
    size = sum(p.stat().st_size for p in bag.iterdir() if p.is_file() and p.name != "README.md")
    if size >= max_bytes:
        raise CheckError(f"{bag}: {size} bytes >= {max_bytes}")
    return {"N": N, "counts": counts, "types": {t: i.type for t, i in topics.items()}, "size": size,
            "delivered": delivered, "contact": off.metrics["intervals"]["contact"],
            "duration_ns": duration_ns, "start_ns": start_ns, "scenario": cfg.name, "dt": cfg.dt,
            "files": sorted(p.name for p in bag.iterdir() if p.is_file())}


def readme(f: dict) -> str:
    """The text of bags/sample/README.md from :func:`check`'s figures."""
    files = ", ".join(f"`{n}`" for n in f["files"] if n != "README.md")
    rows = "\n".join(f"| `{t}` | `{f['types'][t]}` | {c} |" for t, c in sorted(f["counts"].items()))
    contact = ", ".join(f"{a:g}-{b:g} s" for a, b in f["contact"]) or "none"
    return f"""# bags/sample: the committed sample session

Recorded by `bash scripts/record_sample.sh` (reproducible: lockstep, seed 0; ~1-2 min on 2 vCPUs):
the whole node graph, `scripts/run_all.sh sample_session --lockstep --session sample`, separate
processes, on `config/scenarios/sample_session.yaml` (thesis_5_4_3, the 2-DOF Phantom pair,
shortened to {(f['N'] - 1) * f['dt']:g} s with the block moved to x = -0.038 m, so that the slave
moves freely and is in contact {contact}), stopped once phantom_sim had simulated all {f['N']}
steps and the graph had drained. Size {f['size']} bytes: {files} (rosbag2 layout, MCAP profile
ros2, ros2msg schemas, cdr, zstd chunks). `scenario.yaml` is the resolved scenario the observers,
controllers and relay loaded (`eaob_teleop.scenario.load_scenario` reads it); phantom_sim's own
override (runner.divergence_bound, from config/nodes/phantom_sim.yaml) is named in its header.

Checked by `scripts/_sample_bag.py` when recorded: metadata.yaml counts = the MCAP's; /clock and
each side's hw/encoder, truth, joint_states, estimate, torque_cmd, hw/torque, outbound hold
{f['N']} messages stamped t_0 .. t_{f['N'] - 1} once each (outbound seq 0 .. {f['N'] - 1}); inbound
holds exactly the packets the offline runner's channel delivers (master {f['delivered']['master']},
slave {f['delivered']['slave']}); /diagnostics and /relay/stats are periodic, /master/ready and
/slave/ready latched, their counts vary between recordings. `test/bag/test_sample_bag.py` reads
it with third-party readers (rosbags, mcap with CRC validation).

| topic | type | messages |
| --- | --- | --- |
{rows}
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", type=Path)
    ap.add_argument("--write-readme", action="store_true")
    ap.add_argument("--max-bytes", type=int, default=5_000_000)
    a = ap.parse_args(argv)
    try:
        figures = check(a.bag, a.max_bytes)
    except (CheckError, BagError, ConfigError, OSError) as exc:
        print(f"_sample_bag: FAILED: {exc}", file=sys.stderr)
        return 1
    for t, c in sorted(figures["counts"].items()):
        print(f"  {t:24s} {c}")
    print(f"_sample_bag: OK: {figures['N']} steps, {sum(figures['counts'].values())} messages on "
          f"{len(figures['counts'])} topics, {figures['size']} bytes")
    if a.write_readme:
        (a.bag / "README.md").write_text(readme(figures), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
