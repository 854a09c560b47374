"""Speed of the subject mask and the inflation prior at the canonical frame size (701x841).

Run: PYTHONPATH=src python bench/bench_segment.py  (median of 7 runs after one warm-up, milliseconds)."""

import time
from importlib import resources

import cv2
import numpy as np

from basrelief.face.segment import person_probability, subject_mask
from basrelief.core.imageio import read_image
from basrelief.prior.inflate import inflate
from basrelief.shape.edge import bounded_edge


def median_ms(fn, runs=7):
    fn()
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return 1000 * float(np.median(ts))


def main():
    photos = resources.files("basrelief") / "assets" / "photos"
    ast = cv2.resize(read_image(photos / "astronaut.png", colour=True), (701, 841))
    cat = cv2.resize(read_image(photos / "chelsea.png", colour=True), (701, 841))
    mask = subject_mask(ast).mask
    heights = inflate(mask, height=30.0)
    print(f"person_probability 701x841: {median_ms(lambda: person_probability(ast)):.1f} ms")
    print(f"subject_mask person (astronaut) 701x841: {median_ms(lambda: subject_mask(ast)):.1f} ms")
    print(f"subject_mask salient (chelsea) 701x841: {median_ms(lambda: subject_mask(cat)):.1f} ms")
    print(f"inflate 701x841: {median_ms(lambda: inflate(mask, height=30.0)):.1f} ms")
    print(f"bounded_edge 701x841: {median_ms(lambda: bounded_edge(heights * 3, mask, 0.5, roll=0.0)):.1f} ms")


if __name__ == "__main__":
    main()
