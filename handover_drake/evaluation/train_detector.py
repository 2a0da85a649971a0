"""Train the default detector's instance classifier on the project's own renders.

    python -m handover_drake.evaluation.train_detector [--scenes 120] [--seed 5000]

Renders seeded scenes (scene seeds from --seed on: the evaluation protocols use
other seeds), segments each frame exactly as perception does, labels every
segment with the ground-truth object it overlaps most (IoU >= 0.5; training data
is the one place ground truth may label perception's input), and saves the
descriptors for the k-NN classifier as ``models/detector/instances.npz``.
"""

from __future__ import annotations

import argparse

import numpy as np

from handover_drake.models.learning import labelled_segments
from handover_drake.perception.detector import MODEL_PATH, InstanceClassifier
from handover_drake.scenario import load_scenario, with_overrides


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=120)
    parser.add_argument("--seed", type=int, default=5000, help="first scene seed (evaluations use 0-4999)")
    parser.add_argument("--out", default=str(MODEL_PATH))
    args = parser.parse_args(argv)
    base = load_scenario()
    features, names = [], []
    for k in tqdm(range(args.scenes), desc="rendering and segmenting"):
        f, n = labelled_segments(with_overrides(base, seed=args.seed + k, count=9 + k % 2))
        features += f
        names += n
    classifier = InstanceClassifier.fit(np.array(features), np.array(names))
    classifier.save(args.out)
    counts = {c: names.count(c) for c in sorted(set(names))}
    print(f"{len(names)} labelled instances over {len(counts)} classes -> {args.out}")
    print(", ".join(f"{c} {n}" for c, n in counts.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
