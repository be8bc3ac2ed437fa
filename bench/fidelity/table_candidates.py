"""Candidate definitions of the paper's Table-I Jerk / Snap / Acc. / G.Aff. on a dumped rollout (table_rollout.py).

python bench/fidelity/table_candidates.py ROLLOUT.npz
Prints each candidate's value over the active drones (docs/TRAINING.md "Fidelity to the paper" compares them with the paper's row).
"""
import sys

import numpy as np

G = 9.81


def main(path: str) -> int:
    d = np.load(path)
    dt, act = float(d["dt"]), d["active"].astype(bool)
    a, z = d["accel_w"][:, act], d["altitude"][:, act]
    gz, sz = d["goal_z"][act], d["start_z"][act]
    u = (a + [0, 0, G]) / np.linalg.norm(a + [0, 0, G], axis=-1, keepdims=True)
    j, s, su = np.diff(a, axis=0) / dt, np.diff(a, 2, axis=0) / dt ** 2, np.diff(u, 2, axis=0) / dt ** 2
    sq = lambda x: float(np.mean(np.sum(x ** 2, -1)))
    nrm = lambda x: float(np.mean(np.linalg.norm(x, axis=-1)))
    print(f"active drones {act.sum()}, T {a.shape[0]}, dt {dt:.4f} s")
    rows = [("Acc.  mean |a|^2 (l_acc, DPD loss_d_acc)", sq(a)), ("Acc.  mean |a| (old 'acc')", nrm(a)),
            ("Jerk  mean |da/dt|^2 (l_jrk, DPD loss_d_jerk)", sq(j)), ("Jerk  mean |da/dt| (old 'jerk')", nrm(j)),
            ("Snap  mean |d2a/dt2| (old 'snap')", nrm(s)), ("Snap  mean |d2a/dt2|^2", sq(s)),
            ("Snap  mean |d2u/dt2|^2, u = thrust axis (snap_dir, DPD loss_d_snap)", sq(su)),
            ("Snap  mean |d2u/dt2|", nrm(su)), ("Snap  sqrt(mean |d2u/dt2|^2)", sq(su) ** 0.5),
            ("G.Aff mean relu(z)^2, z above the floor (old 'g_aff')", float(np.mean(np.maximum(z, 0) ** 2)))]
    for name, ref in (("2.0 m (centre of train_altitude_m; g_aff_ref)", 2.0), ("own goal altitude", gz),
                      ("own start altitude", sz), ("mean(start, goal)", (gz + sz) / 2)):
        rows.append((f"G.Aff mean relu(z - {name})^2", float(np.mean(np.maximum(z - ref, 0) ** 2))))
        rows.append((f"G.Aff mean relu({name} - z)^2", float(np.mean(np.maximum(ref - z, 0) ** 2))))
    for name, v in rows:
        print(f"{v:10.4f}  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
