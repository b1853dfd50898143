#!/usr/bin/env python3
"""A two-node Ray cluster on this machine (Ray's own `ray.cluster_utils.Cluster`: a
head and a second node, 1 CPU each, on 127.0.0.1), and a sweep run on it through
`scripts/sweep.py --address`, as on a real cluster. Prints which node ran each trial.

    .venv/bin/python scripts/sweep_cluster.py SWEEP.yaml --root DIR [sweep.py options]
"""
import pathlib
import sys

from ray.cluster_utils import Cluster

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import sweep  # noqa: E402


def main(argv):
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    try:
        rc = sweep.main([*argv, "--address", cluster.address])
        nodes = {}
        name = sweep.load_sweep(pathlib.Path(argv[0]), [], None)["name"]
        root = pathlib.Path(argv[argv.index("--root") + 1]) if "--root" in argv else sweep.ROOT / "runs" / "sweeps"
        for row in sweep.csv.DictReader(open(root / name / "table.csv")):
            nodes.setdefault(row["node"], []).append(row["trial"])
        print(f"cluster: {len(cluster.list_all_nodes())} nodes; trials per node: "
              + "; ".join(f"{n}: {', '.join(t)}" for n, t in nodes.items()))
    finally:
        import ray

        ray.shutdown()
        cluster.shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
