"""`vbt bench flags [--clean 50] [--perturbed 10]`: precision and recall of the motion quality
flags (vbt_core/data/flags.py) against defects injected at known steps; prints JSON.

Plays `--clean` scripted episodes of every collection protocol on scene seeds 0..N-1, and
`--perturbed` episodes of each defect (vbt_core/protocols/perturbed.py) per protocol it can be
injected in (slip needs a lift: Success and VBT), on seeds 1000.. . A flag finds its defect
when it is raised with the defect's name and its steps lie within the injected steps, give or
take `SLACK` steps. Recall per defect: the share of its injections found. Precision per flag:
of every flag of that name raised on any episode, clean or perturbed, the share that found an
injection of it. `clean_raised` counts the clean episodes that raised any motion flag;
`unmatched` lists the flags that found no injection (protocol, seed, defect or "clean")."""

from __future__ import annotations

import argparse
import json
import os
import time

from vbt_core.data.flags import MOTION_FLAGS, quality_flags
from vbt_core.protocols import COLLECTION_PROTOCOLS
from vbt_core.protocols.perturbed import DEFECTS, SLACK, play_many
from vbt_core.sim import SimConfig

PROTOCOLS_OF = {defect: ("success", "vbt") if defect == "slip" else tuple(COLLECTION_PROTOCOLS) for defect in DEFECTS}


def finds(flag, defect: str, injected: tuple[int, int] | None) -> bool:
    return (injected is not None and flag.name == defect
            and injected[0] - SLACK <= flag.start and flag.end <= injected[1] + SLACK)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clean", type=int, default=50)
    parser.add_argument("--perturbed", type=int, default=10)
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="processes playing episodes")
    args = parser.parse_args()
    start = time.perf_counter()
    clean = [(protocol, seed, None) for protocol in COLLECTION_PROTOCOLS for seed in range(args.clean)]
    perturbed = [(protocol, seed, defect) for defect in DEFECTS for protocol in PROTOCOLS_OF[defect]
                 for seed in range(1000, 1000 + args.perturbed)]
    played = play_many(SimConfig(), clean + perturbed, args.workers)
    raised = {name: 0 for name in MOTION_FLAGS}
    true_positives = {name: 0 for name in MOTION_FLAGS}
    clean_raised = {protocol: {} for protocol in COLLECTION_PROTOCOLS}
    unmatched = []
    for (protocol, seed, _), (trace, _) in zip(clean, played):
        for flag in quality_flags(trace):
            if flag.name in raised:
                raised[flag.name] += 1
                unmatched.append(f"{protocol} {seed} clean: {flag.name} {flag.start}-{flag.end}")
                clean_raised[protocol][flag.name] = clean_raised[protocol].get(flag.name, 0) + 1
    injections = {defect: 0 for defect in DEFECTS}
    found = {defect: 0 for defect in DEFECTS}
    for (protocol, seed, defect), (trace, injected) in zip(perturbed, played[len(clean):]):
        if injected is None:
            continue  # the episode ended before the defect was due (a slip needs a lift)
        injections[defect] += 1
        flags = [f for f in quality_flags(trace) if f.name in raised]
        hits = [f for f in flags if finds(f, defect, injected)]
        found[defect] += bool(hits)
        true_positives[defect] += len(hits)
        for flag in flags:
            raised[flag.name] += 1
            if flag not in hits:
                unmatched.append(f"{protocol} {seed} {defect}: {flag.name} {flag.start}-{flag.end}")
    recall = {}
    for defect in DEFECTS:
        assert injections[defect] >= args.perturbed, f"{defect}: injected in only {injections[defect]} episodes"
        recall[defect] = {"injected": injections[defect], "found": found[defect],
                          "recall": round(found[defect] / injections[defect], 3)}
    precision = {name: {"raised": raised[name], "found_a_defect": true_positives[name],
                        "precision": round(true_positives[name] / raised[name], 3) if raised[name] else None}
                 for name in MOTION_FLAGS}
    episodes = args.clean * len(COLLECTION_PROTOCOLS) + sum(r["injected"] for r in recall.values())
    print(json.dumps({"clean_per_protocol": args.clean, "perturbed_per_protocol": args.perturbed, "slack_steps": SLACK,
                      "clean_raised": clean_raised, "unmatched": unmatched, "recall": recall, "precision": precision,
                      "episodes": episodes, "seconds": round(time.perf_counter() - start, 1)}))


if __name__ == "__main__":
    main()
