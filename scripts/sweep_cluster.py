#!/usr/bin/env python3
"""A two-node Ray cluster on this machine (Ray's own `ray.cluster_utils.Cluster`: a
head and a second node, 1 CPU each, on this machine's address), and a sweep run on it
through `scripts/sweep.py --address`, as on a real cluster. Prints which node ran each
trial, after checking that the cluster runs with token authentication (Ray 2.61's
default): a client without the head's token is refused.

    .venv/bin/python scripts/sweep_cluster.py SWEEP.yaml --root DIR [sweep.py options]
"""
import os
import pathlib
import secrets
import subprocess
import sys

from ray.cluster_utils import Cluster

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import sweep  # noqa: E402

#: A client that tries to join the cluster: prints CONNECTED, or the error's class and message.
_PROBE = """
import sys, ray
try:
    ray.init(address=sys.argv[1], log_to_driver=False)
except Exception as e:
    print(type(e).__name__, e)
else:
    print("CONNECTED")
"""


def refuses_clients_without_token(address: str) -> bool:
    """Whether the cluster's GCS refuses both a client that sends no token and one
    with a wrong token, while this process (the head's token in ~/.ray/auth_token,
    as on the head node) gets in: the evidence that token authentication is on.
    Each probe is a fresh process, since Ray reads its auth settings once."""
    base = {k: v for k, v in os.environ.items() if k not in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    clients = {
        "no token": {**base, "RAY_AUTH_MODE": "disabled"},
        "wrong token": {**base, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)},
    }
    for label, env in clients.items():
        out = subprocess.run([sys.executable, "-c", _PROBE, address], env=env,
                             capture_output=True, text=True, timeout=120).stdout
        if not out.startswith("AuthenticationError"):
            print(f"cluster: a client with {label} got: {out.strip()[:200]}", file=sys.stderr)
            return False
    return True


def main(argv):
    # enable_token_auth=True is the default; named because the check below relies on it.
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1}, enable_token_auth=True)
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        if not refuses_clients_without_token(cluster.address):
            print("cluster: token authentication is off; not running the sweep", file=sys.stderr)
            return 1
        print("cluster: token authentication on (clients without the head's token are refused)")
        rc = sweep.main([*argv, "--address", cluster.address])
        nodes = {}
        name = sweep.load_sweep(pathlib.Path(argv[0]), [], None)["name"]
        root = pathlib.Path(argv[argv.index("--root") + 1]) if "--root" in argv else sweep.ROOT / "runs" / "sweeps"
        table = root / name / "table.csv"
        for row in sweep.csv.DictReader(open(table)) if table.is_file() else []:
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
