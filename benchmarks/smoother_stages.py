"""Where the RTS smoother's time goes: its CPU time with one part of its step switched off at a time.

As benchmarks/kernel_stages.py does for the filter's step: fusion/ is copied into a scratch
directory, a run-time switch (a `prof_skip` field in the params record) is put in front of each
part of `fusion.smoother.smooth`'s per-sample step, compiled once, and the smoother is timed on
pass 2's stored states of benchmarks/fusion_speed.py's recording with each part off in turn,
variant after variant in every round (the load is shared; each run gets a fresh copy of the
states, copied outside the timing). A part switched off changes what later parts compute on
(e.g. no prediction: the gain is solved from the filtered covariance), not how much they compute,
so the savings are each part's cost; they need not add up exactly. The code under test is never
changed: a source line this expects and does not find is an error.

Run: .venv/bin/python benchmarks/smoother_stages.py [--rounds 9] [--samples 360000 --rate 100]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from kernel_stages import PARAM_LINE, PROF_SKIP_LINE, stage_args, timed_variants


def _behind(v: int, line: str, indent: str = "        ") -> tuple[str, str]:
    """(line, the same line run only when variant v is not the one switched off)."""
    body = line[len(indent) :]
    return line, f"{indent}if p.prof_skip != {v}.0:\n{indent}    {body}"


# (variant number, what it switches off, [(source line(s), the same behind the switch)])
SWITCHES = [
    (
        1,
        "unpack the filtered P and its basis, copy P (`_unpack_stored`)",
        [_behind(1, "        _unpack_stored(ps[k], pf, pa, ef)  # of sample k\n")],
    ),
    (
        2,
        "Phi P_filtered",
        [_behind(2, "        _phi_times(sc.a_tb, pf, tmp)  # tmp = Phi pf\n")],
    ),
    (
        3,
        "predict_tangent (transition, Phi P Phi^T + Q, r and the basis turned)",
        [_behind(3, "        predict_tangent(xp[0:3], ep, npred, pa, u, dt, p, sc)  # eqs. (9)-(12)\n")],
    ),
    (
        4,
        "dx and D = P_s,k+1 - P_pred in the predicted basis",
        [_behind(4, "        _difference_in_predicted_basis(xs, k, xp, ep, enext, pnext, pa, dx, d)\n")],
    ),
    (
        5,
        "Cholesky solve G^T = P_pred^-1 Phi P (5x5)",
        [_behind(5, "        _chol_solve5(pa, tmp, gt, sc.inv_diag)  # G^T = pa^-1 Phi pf\n")],
    ),
    (6, "state: x_s = x_f (+) G dx", [_behind(6, "        _weighted_rows(dx, gt, row)\n")]),
    (7, "G D", [_behind(7, "        _gain_times(gt, d, tmp)  # tmp = G D\n")]),
    (8, "(G D) G^T, rows", [_behind(8, "            _weighted_rows(tmp[i], gt, row)\n", "            ")]),
    (9, "rebase onto the smoothed r (unit r, basis, P)", [_behind(9, "        rebase_tangent(sc, pk)\n")]),
    (
        10,
        "heading's scalar RTS (two wraps)",
        [
            (
                "        psi_out[k] = _wrap(psi_filt[k] + g * _wrap(psi_out[k + 1] - psi_pred[k + 1]))\n",
                "        if p.prof_skip != 10.0:\n"
                "            psi_out[k] = _wrap(psi_filt[k] + g * _wrap(psi_out[k + 1] - psi_pred[k + 1]))\n",
            )
        ],
    ),
    (
        11,
        "outputs (_store_output)",
        [
            (
                "        ph_out[k] = phs[k] + g * g * (ph_out[k + 1] - ph_pred[k + 1])\n"
                "        _store_output(xs, ek, pk, k, r_out, b_out, prr_out, psi_out)\n",
                "        ph_out[k] = phs[k] + g * g * (ph_out[k + 1] - ph_pred[k + 1])\n"
                "        if p.prof_skip != 11.0:\n"
                "            _store_output(xs, ek, pk, k, r_out, b_out, prr_out, psi_out)\n",
            )
        ],
    ),
]

WORKER = r"""
import sys, time
root, n, rate, rounds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
variants = [int(v) for v in sys.argv[5].split(",")]
sys.path[:0] = [root, root + "/benchmarks"]
import numpy as np
import fusion_speed
from fusion.attitude import FORWARD_STORED, G0, FilterParams, forward, forward_arrays, new_state
from fusion.estimation import held_gyro
from fusion.smoother import new_work, smooth
t, w, acc, mag, _ = fusion_speed.recording(n, rate)
y = np.ascontiguousarray(acc / G0)
out = forward_arrays(n)
prm = FilterParams().record()
forward(t, w, y, mag, np.full(n, np.nan), np.ones(n), np.full((n, 2), np.nan), np.tile([np.nan, np.nan, 0.0], (n, 1)), prm,
        *(out[k] for k in FORWARD_STORED), *new_state())
gyro = held_gyro(w)
recs = {v: FilterParams(prof_skip=float(v)).record() for v in variants}
def run(v):
    xs = out["xs"].copy()
    outs = (np.zeros(n), np.zeros(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3)))
    psi, ph, r, b, prr = outs
    c0 = time.process_time()
    smooth(t, gyro, recs[v], xs, out["ps"], out["psi_filt"], out["phs"], out["psi_pred"], out["ph_pred"],
           psi, ph, out["flags"], new_work(), r, b, prr)
    return time.process_time() - c0
print("compile", run(0), flush=True)
for _ in range(rounds):
    for v in variants:
        print(v, run(v), flush=True)
"""


def main() -> None:
    args = stage_args(__doc__)
    names = {0: "nothing (the whole smoother)"} | {v: name for v, name, _ in SWITCHES}
    patches = {
        "attitude.py": [(PARAM_LINE, PROF_SKIP_LINE + PARAM_LINE)],
        "smoother.py": [edit for _, _, patch in SWITCHES for edit in patch],
    }
    timed_variants(WORKER, names, patches, args, "mrec-smoother-stages-")


if __name__ == "__main__":
    main()
