#!/usr/bin/env python3
"""The stability protocol: train one config on many seeds, held-out greedy success at
every evaluation, collapse counts, the *final* network on the evaluation episodes, and
IQM with a stratified-bootstrap 95 % CI across seeds (docs/stability.md).

    .venv/bin/python scripts/stability.py configs/default.yaml --seeds 1-10 --out runs/stability/default
    .venv/bin/python scripts/stability.py configs/default.yaml --seeds 1-10 --set agent.n_step=1 --out runs/stability/n1

A collapse is a held-out evaluation below 90 % after the run first reached 95 % (both
thresholds are options: where some held-out episodes cannot be won, as with no-fly
zones, scale them by the winnable share).
All seeds train as one batch, in one process (`uavroute train --seeds`, the critics
stacked: docs/performance.md), into OUT/seed<K>; an interrupted batch is resumed
(`train --resume OUT`), finished runs and their final evaluations are reused, so a
study continues where it stopped. Writes OUT/stability.json, OUT/stability.md
and OUT/heldout.png (per-seed curves and the IQM band).
"""
import argparse
import concurrent.futures as cf
import csv
import json
import os
import pathlib
import subprocess
import sys

import yaml

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import rlstats  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = ROOT / "target" / "release" / "uavroute"


def seeds_arg(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def finished(run):
    """Whether a seed's run ran to its end (an interrupted one has summary.json too)."""
    try:
        return not json.loads((run / "summary.json").read_text())["interrupted"]
    except (OSError, ValueError, KeyError):
        return False


def train_batch(config, seeds, sets, out, eval_every):
    """Trains the seeds as one batch, or resumes the batch an earlier call left (every
    seed's checkpoint there); returns the seeds that stopped on an error (the others
    train on, `train --seeds`)."""
    if all(finished(out / f"seed{s}") for s in seeds):
        return failed_seeds(out)
    saved = out / "seeds.json"
    resumable = all((out / f"seed{s}" / "checkpoint.pt").is_file() for s in seeds)
    if saved.is_file() and json.loads(saved.read_text()).get("seeds") == seeds and resumable:
        print(f"stability: resuming the batch in '{out}' (its own config: --set and --eval-every "
              "apply to a new study)", file=sys.stderr)
        cmd = [str(BIN), "train", "--quiet", "--resume", str(out)]
        for s in seeds:  # evaluations of networks that now train on
            (out / f"seed{s}" / "eval_final.json").unlink(missing_ok=True)
    else:
        spec = ",".join(str(s) for s in seeds)
        cmd = [str(BIN), "train", "--quiet", "--config", str(config), "--seeds", spec, "--out", str(out),
               "--force", "--set", f"training.heldout_every={eval_every}"]
        for s in sets:
            cmd += ["--set", s]
    # The trainer shares the terminal: a Ctrl-C reaches it too, and it checkpoints every
    # seed before it exits, so wait for it rather than kill it (subprocess.run would).
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    try:
        rc = proc.wait()
    except KeyboardInterrupt:
        proc.wait()
        raise
    failed = failed_seeds(out)
    if rc != 0 and not failed:
        sys.exit(f"stability: uavroute train exited with {rc}")
    if not all(finished(out / f"seed{s}") for s in seeds if s not in failed):
        print(f"stability: the batch was interrupted (checkpoints written); run the same command "
              f"again to resume it", file=sys.stderr)
        sys.exit(130)
    return failed


def failed_seeds(out):
    """{seed: error} of the batch's seeds that stopped on an error (OUT/summary.json)."""
    try:
        runs = json.loads((out / "summary.json").read_text())["seeds"]
    except (OSError, ValueError, KeyError):
        return {}
    return {r["seed"]: r["error"] for r in runs if r.get("error")}


def batch_wall_s(out):
    """The batch's training wall time (`train --seeds` writes OUT/summary.json)."""
    try:
        return json.loads((out / "summary.json").read_text())["wall_s"]
    except (OSError, ValueError, KeyError):
        return None


def eval_seed(seed, out, eval_episodes, reach, collapse):
    """Evaluates one seed's final network (unless done) and reads its metrics."""
    run = out / f"seed{seed}"
    report = run / "eval_final.json"
    if not report.is_file():
        cmd = [str(BIN), "eval", "--policy", str(run / "checkpoint.pt"), "--out", str(report)]
        if eval_episodes:
            cmd += ["--episodes", str(eval_episodes)]
        if route_with_zones(run):
            # Their reference is a planner's feasible flights (minutes per seed), not a
            # denominator of what can be won: plain success, as before it existed.
            cmd += ["--no-reference"]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return seed_metrics(seed, run, reach, collapse)


def route_with_zones(run):
    """Whether the run folder's task is a route through no-fly zones (its config.yaml)."""
    sc = (yaml.safe_load((run / "config.yaml").read_text()) or {}).get("scenario") or {}
    return bool((sc.get("route") or {}).get("enabled") and (sc.get("zones") or {}).get("enabled"))


def seed_metrics(seed, run, reach, collapse):
    """Held-out curve, collapses and final evaluation of one run folder."""
    with open(run / "heldout.csv") as f:
        rows = [(int(r["episode"]), float(r["success_rate"])) for r in csv.DictReader(f)]
    reached = next((i for i, (_, s) in enumerate(rows) if s >= reach), None)
    after = [s for _, s in rows[reached:]] if reached is not None else []
    collapses = sum(1 for s in after if s < collapse)
    summary = json.loads((run / "summary.json").read_text())
    final = json.loads((run / "eval_final.json").read_text())["reports"][0]
    ref = final.get("reference")  # None where evaluated without one (routes with zones)
    return {
        "seed": seed,
        "heldout": rows,
        "first_reach_episode": rows[reached][0] if reached is not None else None,
        "collapses": collapses,
        "min_after_reach": min(after) if after else None,
        "final_success": final["success_rate"],
        "final_success_among_winnable": ref["success_among_winnable"] if ref else None,
        "final_time_ratio": ref["time_ratio"]["mean"] if ref else None,
        "wall_s": summary["wall_s"],
    }


def plot(results, path, title, every, collapse):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for r in results:
        eps, s = zip(*r["heldout"])
        ax.plot(eps, [100 * v for v in s], lw=0.8, alpha=0.6, label=f"seed {r['seed']}")
    # An evaluation can land an episode late (several envs finish in one step):
    # group them by the nearest multiple of the evaluation period.
    slot = lambda e: every * round(e / every)  # noqa: E731
    points = sorted({slot(e) for r in results for e, _ in r["heldout"]})
    band = []
    for e in points:
        vals = [s for r in results for ee, s in r["heldout"] if slot(ee) == e]
        if len(vals) == len(results):
            lo, hi = rlstats.stratified_bootstrap_ci(vals, reps=500)
            band.append((e, rlstats.iqm(vals), lo, hi))
    if band:
        e, m, lo, hi = zip(*band)
        ax.plot(e, [100 * v for v in m], color="k", lw=2, label="IQM")
        ax.fill_between(e, [100 * v for v in lo], [100 * v for v in hi], color="k", alpha=0.15, label="95 % CI")
    ax.axhline(100 * collapse, color="r", ls=":", lw=1)
    ax.set_xlabel("training episode")
    ax.set_ylabel("held-out greedy success (%)")
    ax.set_ylim(0, 100)
    import textwrap
    ax.set_title("\n".join(textwrap.wrap(title, 90)), fontsize=8)
    ax.legend(fontsize=6, ncol=2, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def table(results, agg, reach, collapse):
    lines = [f"| seed | first ≥ {100 * reach:g} % (episode) | evaluations < {100 * collapse:g} % after | min after | final: success | final: of winnable | final: time / min | done at s |",
             "|---|---|---|---|---|---|---|---|"]
    pct = lambda v: "–" if v is None else f"{100 * v:.2f} %"  # noqa: E731
    for r in results:
        mn = "–" if r["min_after_reach"] is None else f"{100 * r['min_after_reach']:.1f} %"
        ratio = "–" if r["final_time_ratio"] is None else f"{r['final_time_ratio']:.4f}"
        lines.append(f"| {r['seed']} | {r['first_reach_episode'] or 'never'} | {r['collapses']} | {mn} | "
                     f"{pct(r['final_success'])} | {pct(r['final_success_among_winnable'])} | "
                     f"{ratio} | {r['wall_s']:.1f} |")
    measure = agg["final_measure"]
    f = agg[measure]
    lines += ["", f"- seeds without a collapse: {agg['seeds_without_collapse']} of {agg['seeds']}"]
    if measure == "final_success_among_winnable":
        lines.append(f"- seeds whose final network wins ≥ 99.5 % of the winnable episodes: {agg['seeds_final_ge_99_5']} of {agg['seeds']}")
    label = "final success among winnable" if measure == "final_success_among_winnable" else \
        "final success (the task has no reference, so no winnable share)"
    lines.append(f"- {label}: IQM {100 * f['iqm']:.2f} % (95 % CI {100 * f['ci95'][0]:.2f}–{100 * f['ci95'][1]:.2f}), "
                 f"min {100 * f['min']:.2f} %, max {100 * f['max']:.2f} %")
    for seed, error in agg.get("failed_seeds", {}).items():
        lines.append(f"- seed {seed} stopped on an error and is left out: {error}")
    if agg.get("train_wall_s") is not None:
        lines.append(f"- training: {agg['train_wall_s']:.1f} s for all {agg['seeds']} seeds in one process "
                     "(`done at s`: when each seed finished, on the batch's clock)")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config")
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("1-10"), help="e.g. 1-10 or 1,3,5")
    ap.add_argument("--set", action="append", default=[], help="override passed to every train")
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="final evaluations at once (each single-threaded)")
    ap.add_argument("--eval-every", type=int, default=100, help="held-out evaluation period, episodes")
    ap.add_argument("--eval-episodes", type=int, default=0, help="final evaluation episodes (default: eval.episodes)")
    ap.add_argument("--reach", type=float, default=0.95, help="held-out success a run must first reach")
    ap.add_argument("--collapse", type=float, default=0.90, help="held-out success below which, after --reach, a run collapsed")
    a = ap.parse_args()
    if not 0.0 < a.collapse < a.reach <= 1.0:
        ap.error(f"--collapse {a.collapse} and --reach {a.reach} must satisfy 0 < collapse < reach <= 1")
    if not BIN.is_file():
        sys.exit(f"stability: {BIN} not found; build it with `cargo build --release`")
    a.out.mkdir(parents=True, exist_ok=True)
    failed = train_batch(a.config, a.seeds, a.set, a.out, a.eval_every)
    for seed, error in failed.items():
        print(f"stability: seed {seed} stopped on an error, left out: {error}", file=sys.stderr)
    trained = [s for s in a.seeds if s not in failed]
    with cf.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        futures = [pool.submit(eval_seed, s, a.out, a.eval_episodes, a.reach, a.collapse) for s in trained]
        results = sorted((f.result() for f in futures), key=lambda r: r["seed"])
    # The winnable share where the task has a reference; plain success where it has none.
    measure = ("final_success_among_winnable"
               if all(r["final_success_among_winnable"] is not None for r in results) else "final_success")
    finals = [r[measure] for r in results]
    ratios = [r["final_time_ratio"] for r in results]
    agg = {
        "config": str(a.config), "overrides": a.set, "seeds": len(results),
        "failed_seeds": {str(k): v for k, v in failed.items()},
        "reach": a.reach, "collapse": a.collapse,
        "seeds_without_collapse": sum(r["collapses"] == 0 and r["first_reach_episode"] is not None for r in results),
        "seeds_final_ge_99_5": sum(f >= 0.995 for f in finals),
        "final_measure": measure,
        measure: rlstats.summary(finals),
        "final_time_ratio": rlstats.summary(ratios) if None not in ratios else None,
        # One process trained every seed: its wall time is the study's training cost
        # (each seed's summary counts from the batch's start to that seed's end).
        "train_wall_s": batch_wall_s(a.out),
    }
    (a.out / "stability.json").write_text(json.dumps({"aggregate": agg, "seeds": results}, indent=1))
    md = table(results, agg, a.reach, a.collapse)
    (a.out / "stability.md").write_text(md)
    plot(results, a.out / "heldout.png", f"{pathlib.Path(a.config).name} {' '.join(a.set)}".strip(), a.eval_every, a.collapse)
    print(md)


if __name__ == "__main__":
    main()
