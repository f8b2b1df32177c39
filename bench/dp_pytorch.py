#!/usr/bin/env python3
"""The PyTorch side of `drdp dp bench`: the same denoiser (SPEC §6, crates/diffusion/src/model.rs)
in plain PyTorch, timed the same way, so the two can be compared on one machine.

  action_latency_ms   one action = DDIM-10 sampling at batch 1, torch.set_num_threads(1)
  train_samples_per_s AdamW steps at batch 256 with 2 threads (and under bf16 autocast)

Usage: python3 bench/dp_pytorch.py [--ddim-steps 10] [--batch 256] [--json]
Needs an importable torch: `python3 -m venv V && V/bin/pip install torch==2.15.0 numpy` (PyPI's CUDA
build runs on the CPU once its nvidia-* wheels are installed), or a CPU wheel from
https://download.pytorch.org/whl/cpu.
"""
import argparse, json, math, time
import torch
import torch.nn as nn
import torch.nn.functional as F

D, HEADS, LAYERS, FF, N_OBS, HORIZON, OBS, ACT, CMD, T = 256, 8, 6, 1024, 8, 16, 63, 19, 3, 100


class Attention(nn.Module):
    def __init__(self):
        super().__init__()
        self.q, self.k, self.v, self.o = (nn.Linear(D, D) for _ in range(4))

    def forward(self, x, kv):
        b, lq, _ = x.shape
        split = lambda t: t.view(b, -1, HEADS, D // HEADS).transpose(1, 2)
        y = F.scaled_dot_product_attention(split(self.q(x)), split(self.k(kv)), split(self.v(kv)))
        return self.o(y.transpose(1, 2).reshape(b, lq, D))


class Layer(nn.Module):
    def __init__(self):
        super().__init__()
        self.ln1, self.ln2, self.ln3 = nn.LayerNorm(D), nn.LayerNorm(D), nn.LayerNorm(D)
        self.self_attn, self.cross_attn = Attention(), Attention()
        self.ff1, self.ff2 = nn.Linear(D, FF), nn.Linear(FF, D)

    def forward(self, x, mem):
        h = self.ln1(x)
        x = x + self.self_attn(h, h)
        x = x + self.cross_attn(self.ln2(x), mem)
        return x + self.ff2(F.gelu(self.ff1(self.ln3(x))))


def mlp(i):
    return nn.Sequential(nn.Linear(i, D), nn.GELU(), nn.Linear(D, D))


def sinusoidal(t):
    half = D // 2
    f = torch.exp(torch.arange(half, dtype=torch.float32) * (-math.log(10000.0) / (half - 1)))
    a = t.float()[:, None] * f[None]
    return torch.cat([a.sin(), a.cos()], 1)


class Denoiser(nn.Module):
    def __init__(self):
        super().__init__()
        self.obs_encoder, self.cmd_encoder, self.time_mlp = mlp(OBS), mlp(CMD), mlp(D)
        self.action_in = nn.Linear(ACT, D)
        self.action_pos = nn.Parameter(torch.randn(1, HORIZON, D) * 0.02)
        self.memory_pos = nn.Parameter(torch.randn(1, N_OBS + 2, D) * 0.02)
        self.layers = nn.ModuleList(Layer() for _ in range(LAYERS))
        self.ln_f, self.head = nn.LayerNorm(D), nn.Linear(D, ACT)

    def forward(self, x, t, obs, cmd):
        mem = torch.cat([self.obs_encoder(obs), self.cmd_encoder(cmd)[:, None],
                         self.time_mlp(sinusoidal(t))[:, None]], 1) + self.memory_pos
        h = self.action_in(x) + self.action_pos
        for layer in self.layers:
            h = layer(h, mem)
        return self.head(self.ln_f(h))


def alphas_cumprod(n):
    f = lambda t: math.cos((t / n + 0.008) / 1.008 * math.pi / 2) ** 2
    betas = [min(1 - f(i + 1) / f(i), 0.999) for i in range(n)]
    out, p = [], 1.0
    for b in betas:
        p *= 1 - b
        out.append(p)
    return out


@torch.no_grad()
def ddim(model, ac, obs, cmd, steps):
    x = torch.randn(1, HORIZON, ACT)
    ts = [int(round(T - 1 - i * T / steps)) for i in range(steps)]
    for i, t in enumerate(ts):
        eps = model(x, torch.full((1,), t), obs, cmd)
        a, a_prev = ac[t], (ac[ts[i + 1]] if i + 1 < len(ts) else 1.0)
        x0 = ((x - math.sqrt(1 - a) * eps) / math.sqrt(a)).clamp(-1, 1)
        x = math.sqrt(a_prev) * x0 + math.sqrt(1 - a_prev) * eps
    return x


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--ddim-steps", type=int, default=10)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    torch.manual_seed(0)
    model, ac = Denoiser().eval(), alphas_cumprod(T)
    torch.set_num_threads(1)
    obs, cmd = torch.randn(1, N_OBS, OBS), torch.randn(1, CMD)
    for _ in range(3):
        ddim(model, ac, obs, cmd, a.ddim_steps)
    reps = 30
    t0 = time.perf_counter()
    for _ in range(reps):
        ddim(model, ac, obs, cmd, a.ddim_steps)
    latency = (time.perf_counter() - t0) * 1000 / reps
    torch.set_num_threads(2)
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=1e-3, betas=(0.9, 0.95))
    b = a.batch

    def step():
        x, noise = torch.randn(b, HORIZON, ACT), torch.randn(b, HORIZON, ACT)
        loss = F.mse_loss(model(x, torch.randint(0, T, (b,)), torch.randn(b, N_OBS, OBS), torch.randn(b, CMD)), noise)
        opt.zero_grad()
        loss.backward()
        opt.step()

    def throughput():
        step()
        n = 5
        t0 = time.perf_counter()
        for _ in range(n):
            step()
        return n * b / (time.perf_counter() - t0)

    sps = throughput()
    # The like-for-like of drdp's `bf16_matmul`: PyTorch's CPU autocast to bf16.
    with torch.autocast("cpu", dtype=torch.bfloat16):
        sps_bf16 = throughput()
    out = {"action_latency_ms": latency, "ddim_steps": a.ddim_steps, "train_samples_per_s": sps,
           "train_samples_per_s_bf16_autocast": sps_bf16,
           "batch": b, "parameters": sum(p.numel() for p in model.parameters()), "torch": torch.__version__}
    print(json.dumps(out) if a.json else
          f"PyTorch {torch.__version__}: action latency {latency:.2f} ms (DDIM-{a.ddim_steps}, batch 1, 1 thread); "
          f"training {sps:.0f} samples/s f32, {sps_bf16:.0f} with bf16 autocast (batch {b}); "
          f"{out['parameters']} parameters")


if __name__ == "__main__":
    main()
