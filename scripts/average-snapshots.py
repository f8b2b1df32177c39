#!/usr/bin/env python3
"""average-snapshots.py OUT SNAPSHOT... : one expert policy whose actor weights, log-std and
observation normalizer (mean, var) are the plain means of the given snapshots' (weight
averaging, as SWA does for supervised nets), written as OUT/policy/ so that
`drdp expert eval --checkpoint OUT` evaluates it. Every other file (policy.json's layout and
gait clock, env.toml) comes from the last snapshot. A probe (BENCHMARKS, session 32), not part
of training:
  scripts/average-snapshots.py /tmp/avg runs/exp/BD/snapshots/it-03{1,2,3}00
Needs numpy; safetensors is read and written by hand (8-byte header length, JSON header, data)."""
import json, os, shutil, struct, sys

import numpy as np


def load(path):
    """The F32 tensors of a safetensors file, by name, and its header."""
    blob = open(path, "rb").read()
    (n,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8 : 8 + n])
    base = 8 + n
    tensors = {}
    for name, t in header.items():
        if name == "__metadata__":
            continue
        if t["dtype"] != "F32":
            sys.exit(f"{path}: tensor {name} is {t['dtype']}; only F32 policies are averaged")
        a, b = t["data_offsets"]
        tensors[name] = np.frombuffer(blob[base + a : base + b], dtype=np.float32).reshape(t["shape"])
    return header, tensors


def save(path, tensors, metadata):
    header, blobs, offset = {}, [], 0
    for name, t in tensors.items():
        data = np.ascontiguousarray(t, dtype=np.float32).tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
        blobs.append(data)
    if metadata is not None:
        header["__metadata__"] = metadata
    text = json.dumps(header).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, snaps = sys.argv[1], sys.argv[2:]
    if os.path.exists(out):
        sys.exit(f"{out}: already exists (pick a new folder)")
    loaded = [load(os.path.join(s, "policy", "policy.safetensors")) for s in snaps]
    names = list(loaded[0][1])
    for s, (_, t) in zip(snaps, loaded):
        if list(t) != names or any(t[n].shape != loaded[0][1][n].shape for n in names):
            sys.exit(f"{s}: its policy's tensors differ from {snaps[0]}'s (not the same run?)")
    mean = {n: np.mean([t[n] for _, t in loaded], axis=0) for n in names}
    tmp = out + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(os.path.join(snaps[-1], "policy"), os.path.join(tmp, "policy"))
    save(os.path.join(tmp, "policy", "policy.safetensors"), mean, loaded[-1][0].get("__metadata__"))
    metas = [json.load(open(os.path.join(s, "policy", "policy.json"))) for s in snaps]
    meta = metas[-1]
    for key in ("mean", "var"):
        meta["obs_normalizer"][key] = np.mean([m["obs_normalizer"][key] for m in metas], axis=0).tolist()
    with open(os.path.join(tmp, "policy", "policy.json"), "w") as f:
        json.dump(meta, f, indent=2)
    os.rename(tmp, out)
    print(f"{out}: the mean of {len(snaps)} snapshots")


main()
