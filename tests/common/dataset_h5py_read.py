"""Reads a `pianola dataset export` file with h5py only, as a user without pianola would, and prints
what the C++ test compares with pianola's own reader (one JSON object; floats as their float32 bits).

usage: dataset_h5py_read.py FILE DEMO OBS_ROW ACTION_ROW
"""
import json
import sys

import h5py
import numpy as np


def bits(row):
    return np.ascontiguousarray(row, dtype="<f4").view("<u4").tolist()


def main():
    path, demo, obs_row, act_row = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    with h5py.File(path, "r") as f:
        data = f["data"]
        d = data[demo]
        env = json.loads(data.attrs["env_args"])
        out = {
            "total": int(data.attrs["total"]),
            "demos": len([k for k in data.keys() if k.startswith("demo_")]),
            "num_samples": int(d.attrs["num_samples"]),
            "id": d.attrs["id"].decode() if isinstance(d.attrs["id"], bytes) else str(d.attrs["id"]),
            "obs_shape": list(d["obs"].shape),
            "obs": bits(d["obs"][obs_row, :]),
            "next_obs": bits(d["next_obs"][obs_row, :]),
            "actions": bits(d["actions"][act_row, :]),
            "executed_actions": bits(d["executed_actions"][act_row, :]),
            "rewards": bits(d["rewards"][:]),
            "dones": [int(x) for x in d["dones"][:]],
            "obs_dim": env["env_kwargs"]["obs_dim"],
            "hand": env["env_kwargs"]["hand"],
            "clips": len(env["clips"]),
            "expert_f1": env["clips"][0]["expert"]["f1"],
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
