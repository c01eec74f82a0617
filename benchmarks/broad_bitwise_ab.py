"""Are two checkouts' estimates on the BROAD trials (no GPS) the same to the last bit?

Each checkout runs `estimate` (forward and smoothed) over every trial in its own process, with
its own numba cache; the attitude (r), heading (psi), their variances and the flags are compared
with numpy.array_equal. A change that should leave recordings without GPS alone (the GPS course
in the heading, branch G11) must print "identical" for every trial.
Run: .venv/bin/python benchmarks/broad_bitwise_ab.py BEFORE_DIR AFTER_DIR
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

WORKER = r"""
import sys
import numpy as np
root, out = sys.argv[1], sys.argv[2]
sys.path[:0] = [root, root + "/tests"]
from realdata import REAL_DATA
from fusion.estimation import estimate
res = {}
for f in sorted((REAL_DATA / "broad").glob("*.npz")):
    z = np.load(f)
    for smooth in (False, True):
        e = estimate(z["t"], z["gyr"], z["acc"], z["mag"], smooth_pass=smooth)
        key = f"{f.stem}|{'smoothed' if smooth else 'forward'}"
        for name in ("r", "psi_rad", "p_rr", "heading_var_rad2", "flags"):
            res[key + "|" + name] = getattr(e, name)
np.savez(out, **res)
"""


def run(root: str, out: Path) -> dict[str, np.ndarray]:
    subprocess.run([sys.executable, "-c", WORKER, root, str(out)], check=True)
    z = np.load(out)
    return {k: z[k] for k in z.files}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        a = run(args.before, Path(tmp) / "a.npz")
        b = run(args.after, Path(tmp) / "b.npz")
    assert a.keys() == b.keys()
    for trial in sorted({k.rsplit("|", 2)[0] for k in a}):
        for path in ("forward", "smoothed"):
            keys = [k for k in a if k.startswith(f"{trial}|{path}|")]
            same = all(np.array_equal(a[k], b[k], equal_nan=True) for k in keys)
            print(f"{trial} {path}: {'identical' if same else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
