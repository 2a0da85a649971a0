"""Why grasps failed: a taxonomy of failed Table 6 trials and e2e episodes from their records.

Each trial's record carries the pads' contacts when they had closed and the object's motion in the
fingers while they closed and while it was lifted (`grasp_contacts.GripRecorder`). `failure_class`
names what those say: no grasp (and why), never closed, pushed while closing, pinched at the pads'
tips, on one pad only, touching the table, turned or slid in the pads on the lift; and what the robot
touched most on the way down (the target or a neighbour, and with which body: a blocked approach).

    python -m handover_drake.evaluation.failures out/eval/stability.trials.jsonl [--trials]

prints the counts per class (and with `--trials` each failed trial and its contacts). Keep a
validation range's records to the counts: reading them trial by trial is tuning on them.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

PUSHED_MM, PUSHED_DEG = 5.0, 8.0          # the object moved this much in the fingers while they closed
TIPS_MM = 10.0                            # a patch that starts this far down the pads (of 18) is at their tips
TURNED_DEG, SLID_MM = 10.0, 10.0          # ... and on the lift


def pad_patches(record: dict | None) -> list[dict]:
    """The hydroelastic contacts on the two pads in a contact record."""
    return [c for c in (record or {}).get("gripper", []) if c["with"] in ("left", "right") and c.get("z_span_mm")]


def failure_class(result: dict) -> str:
    """The failure's class, from a failed trial's (or episode's) result."""
    reason = result.get("reason") or result.get("outcome", "")
    if reason.startswith("no grasp"):
        return "no grasp: wider than the stroke" if " across, " in reason else "no grasp: " + reason[10:].split(" (")[0]
    contacts = result.get("contacts", {})
    if contacts and all(key.isdigit() for key in contacts):           # an episode: per try, the last one
        contacts = contacts[max(contacts, key=int)] if contacts else {}
    closed = contacts.get("at_close")
    touched = [f"the {t['robot']} touched {'the target' if t['with'] == 'target' else 'a neighbour'} on the approach"
               for t in contacts.get("approach_touches", [])[:1]]
    if closed is None:
        return "; ".join(["never closed: " + reason.split(" (")[0], *touched])
    tags = []
    closing, lifting = contacts.get("while_closing", {}), contacts.get("while_lifting", {})
    if closing.get("moved_mm", 0) > PUSHED_MM or closing.get("turned_deg", 0) > PUSHED_DEG:
        tags.append("pushed while closing")
    pads = pad_patches(closed)
    if pads and min(c["z_span_mm"][0] for c in pads) > TIPS_MM:
        tags.append("pinched at the pads' tips")
    if len({c["with"] for c in pads}) < 2:
        tags.append("on one pad")
    if any(o["f_n"] > 0.5 for o in closed.get("others", [])):
        tags.append("touching " + ", ".join(sorted({o["with"] for o in closed["others"] if o["f_n"] > 0.5})))
    if lifting.get("turned_deg", 0) > TURNED_DEG:
        tags.append("turned in the pads on the lift")
    elif lifting.get("moved_mm", 0) > SLID_MM:
        tags.append("slid in the pads on the lift")
    return "; ".join(tags + touched) or reason.split(" (")[0]


def failures(path: Path) -> list[tuple[dict, dict, str]]:
    """(spec, result, class) of every failed trial in a trials log."""
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    return [(r["spec"], r["result"], failure_class(r["result"])) for r in rows if not r["result"]["success"]]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Count the failed trials of a trials log by why they failed.")
    parser.add_argument("log", nargs="+", type=Path, help="DIR/stability.trials.jsonl or DIR/e2e.trials.jsonl")
    parser.add_argument("--trials", action="store_true", help="list each failed trial and its pads' contacts")
    args = parser.parse_args(argv)
    for path in args.log:
        failed = failures(path)
        total = sum(1 for line in path.read_text().splitlines() if line.strip())
        print(f"{path}: {total - len(failed)} of {total} succeeded")
        for name, count in Counter(c for *_, c in failed).most_common():
            print(f"  {count:3d}  {name}")
        if args.trials:
            for spec, result, name in failed:
                print(f"- {spec}: {name}\n    {result.get('grasp')}  {json.dumps(result.get('contacts', {}))[:400]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
