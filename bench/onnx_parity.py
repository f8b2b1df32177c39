#!/usr/bin/env python3
"""ONNX Runtime against drdp: parity and CPU latency of graphs from `drdp export onnx`.

For each GRAPH.onnx it reads GRAPH.samples.json (written by `drdp export onnx --samples B`:
random inputs and drdp's own outputs for them) and GRAPH.json (the sidecar), then
  parity        max |ORT - drdp| at batch B and at batch 1 (each row alone), must be < 1e-4
  latency_ms    per action, batch 1, one thread: one call for the expert's actor and the
                one-step policy; a whole DDIM sampling (sidecar timesteps, eta = 0, x0 clipped)
                for the denoiser -- the same work `drdp dp bench`'s action_latency_ms times

Usage: python3 bench/onnx_parity.py GRAPH.onnx [GRAPH.onnx ...] [--reps 200] [--json]
Needs: pip install onnxruntime numpy
"""
import argparse, json, math, sys, time
from pathlib import Path

import numpy as np
import onnxruntime as ort


def session(path):
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def arrays(named):
    out = {}
    for n in named:
        dtype = np.int64 if n["name"] == "timestep" else np.float32
        out[n["name"]] = np.asarray(n["values"], dtype=dtype).reshape(n["shape"])
    return out


def ddim_action(sess, side, obs, cmd, rng):
    """One action of the denoiser the way a robot-side program samples it from the sidecar."""
    d = side["diffusion"]
    abar = d["alphas_cumprod"]
    shape = (1, d["horizon"], side["action"]["dim"])
    x = rng.standard_normal(shape).astype(np.float32)
    ts = d["ddim_timesteps"]
    for i, t in enumerate(ts):
        out = sess.run(None, {"noisy_action": x, "timestep": np.array([t], np.int64),
                              "observation_history": obs, "command": cmd})[0]
        a = abar[t]
        a_prev = abar[ts[i + 1]] if i + 1 < len(ts) else 1.0
        if d["prediction"] == "sample":
            x0 = np.clip(out, -1, 1) if d["clip_sample"] else out
            eps = (x - x0 * math.sqrt(a)) / math.sqrt(max(1 - a, 1e-12))
        else:
            eps = out
            x0 = (x - eps * math.sqrt(1 - a)) / math.sqrt(a)
            x0 = np.clip(x0, -1, 1) if d["clip_sample"] else x0
        x = (x0 * math.sqrt(a_prev) + eps * math.sqrt(max(1 - a_prev, 0.0))).astype(np.float32)
    return x


def check(path, reps):
    path = Path(path)
    side = json.loads(path.with_suffix(".json").read_text())
    samples = json.loads(path.with_suffix(".samples.json").read_text())
    sess = session(path)
    inputs = arrays(samples["inputs"])
    want = arrays(samples["outputs"])[samples["outputs"][0]["name"]]
    got = sess.run(None, inputs)[0]
    err_b = float(np.abs(got - want).max())
    b = want.shape[0]
    err_1 = max(float(np.abs(sess.run(None, {k: v[i:i + 1] for k, v in inputs.items()})[0] - want[i:i + 1]).max())
                for i in range(b))
    one = {k: v[:1] for k, v in inputs.items()}
    rng = np.random.default_rng(0)
    if side["kind"] == "dp-denoiser":
        run = lambda: ddim_action(sess, side, one["observation_history"], one["command"], rng)
        per = f"DDIM-{len(side['diffusion']['ddim_timesteps'])}"
    else:
        run = lambda: sess.run(None, one)
        per = "one call"
    for _ in range(max(5, reps // 20)):
        run()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    times.sort()
    return {
        "graph": str(path), "kind": side["kind"], "batch": b,
        "max_abs_err_batch": err_b, "max_abs_err_batch1": err_1, "ok": max(err_b, err_1) < 1e-4,
        "latency_ms_median": 1e3 * times[len(times) // 2], "latency_ms_mean": 1e3 * sum(times) / len(times),
        "per_action": per, "onnxruntime": ort.__version__,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graphs", nargs="+")
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    rows = [check(g, a.reps) for g in a.graphs]
    if a.json:
        print(json.dumps(rows, indent=1))
    else:
        for r in rows:
            print(f"{r['graph']}: {r['kind']}, max |ORT - drdp| {r['max_abs_err_batch']:.2e} (batch {r['batch']}), "
                  f"{r['max_abs_err_batch1']:.2e} (batch 1) -> {'ok' if r['ok'] else 'MISMATCH'}; "
                  f"latency {r['latency_ms_median']:.3f} ms median per action ({r['per_action']}, 1 thread)")
    sys.exit(0 if all(r["ok"] for r in rows) else 1)


if __name__ == "__main__":
    main()
