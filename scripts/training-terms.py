#!/usr/bin/env python3
"""training-terms.py RUN_DIR [BLOCK]: an expert run's metrics.jsonl by blocks of BLOCK
iterations (default 100): training tracking error, the reward terms (per step, scaled), the
style reward, the discriminator's accuracy on policy and reference samples, episode length,
action std and seconds per iteration. What BENCHMARKS.md's per-block run tables quote:
  scripts/training-terms.py runs/exp/AL 100
Plain Python 3, no packages."""
import json, sys

run = sys.argv[1]
block = int(sys.argv[2]) if len(sys.argv) > 2 else 100
rows = [json.loads(l) for l in open(f"{run}/metrics.jsonl") if l.strip()]
for x in rows:  # each row's terms by name, once
    x["terms"] = dict(x["reward_terms"])
if not rows:
    sys.exit(f"{run}/metrics.jsonl: no iterations yet")
terms = [n for n, _ in rows[0]["reward_terms"]]
# The short names that fit a column; a term the log lacks is skipped.
short = {"tracking_lin_vel": "lin", "tracking_ang_vel": "yaw", "feet_air_time": "air",
         "gait_contact": "gait", "gait_joint_reference": "ref", "action_rate": "act"}
cols = [t for t in terms if t in short]
head = f"{'its':>11} {'track':>6} " + " ".join(f"{short[t]:>6}" for t in cols)
head += f" {'style':>6} {'Dpol':>6} {'Dref':>6} {'ep_s':>5} {'std':>5} {'s/it':>5}"
print(head)
for b in range(0, len(rows), block):
    r = rows[b:b + block]
    mean = lambda f: sum(f(x) for x in r) / len(r)
    term = lambda name: mean(lambda x: x["terms"].get(name, 0.0))
    line = f"{r[0]['iteration']:>5}-{r[-1]['iteration']:<5} {mean(lambda x: x['tracking_error']):6.3f} "
    line += " ".join(f"{term(t):6.3f}" for t in cols)
    u = lambda k: mean(lambda x: x["update"][k])
    line += f" {mean(lambda x: x['style_reward']):6.3f} {u('disc_policy_accuracy'):6.3f}"
    line += f" {u('disc_expert_accuracy'):6.3f} {mean(lambda x: x['mean_episode_length_s']):5.1f}"
    line += f" {u('action_std'):5.3f} {mean(lambda x: x['rollout_s'] + x['update_s']):5.2f}"
    print(line)
