#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Checks deploy/k8s/*.yaml against the server itself (no cluster needed).

    python3 tests/deploy/check_k8s.py --repo . --server build/bin/bwthumb-server

  * probes: readiness GET /readyz, liveness GET /healthz (both routes of server/src/service.cpp),
    on the container port that equals the configured port;
  * BWTHUMB_* env keys are server options (the server refuses to start on an unknown one);
  * workers set explicitly and CPU request/limit consistent with it; memory set;
  * terminationGracePeriodSeconds > deadline_ms/1000 + drain_ms/1000, and the drain outlasts the
    readiness probe's detection time (or a preStop hook covers it);
  * Service/PDB/HPA select/target the Deployment; the ConfigMap equals the one generated from
    config/bwthumb.json and is mounted where the image's BWTHUMB_CONFIG points;
  * the backfill Job is Indexed, SHARDS = completions, mounts a defined PVC, and its sharding script
    (run here with bash and a stand-in bwthumb) splits a list exactly like awk 'NR % N == IDX'.
Needs PyYAML (python3-yaml, in scripts/install-deps.sh). Exit 0/1; 77 (skip) without PyYAML.
"""
import argparse
import json
import os
import pathlib
import re
import shutil
import stat
import subprocess
import sys
import tempfile

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import deploylib  # noqa: E402

try:
    import yaml
except ImportError:
    deploylib.die_skip("PyYAML is not installed (apt-get install python3-yaml)")


def cpu_cores(q):
    q = str(q)
    return int(q[:-1]) / 1000 if q.endswith("m") else float(q)


def mem_bytes(q):
    m = re.fullmatch(r"(\d+)(Ki|Mi|Gi|Ti|K|M|G|T)?", str(q))
    mult = {None: 1, "K": 1e3, "M": 1e6, "G": 1e9, "T": 1e12, "Ki": 1 << 10, "Mi": 1 << 20, "Gi": 1 << 30, "Ti": 1 << 40}
    return int(m.group(1)) * mult[m.group(2)] if m else None


def server_get_routes(repo):
    src = (repo / "server" / "src" / "service.cpp").read_text(encoding="utf-8")
    return set(re.findall(r'\b(?:http|s)\.Get\("([^"]+)"', src))


def image_env(repo):
    """ENV of the Dockerfile's last stage (what the container starts with)."""
    text = (repo / "deploy" / "Dockerfile").read_text(encoding="utf-8")
    stage = text.split("\nFROM ")[-1]
    env = {}
    for m in re.finditer(r"^ENV\s+((?:.*\\\n)*.*)$", stage, re.M):
        for item in m.group(1).replace("\\\n", " ").split():
            k, eq, v = item.partition("=")
            if eq:
                env[k] = v
    return env


def selector_matches(selector, labels):
    return bool(selector) and all(labels.get(k) == v for k, v in selector.items())


def env_of(container):
    return {e["name"]: str(e.get("value", "")) for e in container.get("env", []) if "name" in e}


def check_probe(c, name, probe, want_path, ports, port, routes):
    if not c.check(isinstance(probe, dict) and "httpGet" in probe, f"{name} is an httpGet probe"):
        return
    g = probe["httpGet"]
    c.check(g.get("path") == want_path, f"{name} path is {want_path} (found {g.get('path')})")
    c.check(g.get("path") in routes, f"{name} path {g.get('path')} is a GET route of the server ({sorted(routes)})")
    p = g.get("port")
    resolved = ports.get(p, p)
    c.check(resolved == port, f"{name} port {p} resolves to the server's admin port {port} (got {resolved})")


def check_deployment(c, dep, keys, config, routes, img_env, configmaps):
    spec = dep["spec"]
    pod = spec["template"]["spec"]
    labels = spec["template"]["metadata"].get("labels", {})
    c.check(selector_matches(spec["selector"].get("matchLabels", {}), labels), "Deployment selector matches its pods")
    containers = pod["containers"]
    c.check(len(containers) == 1, "one container per pod")
    ct = containers[0]
    env = dict(img_env)
    env.update(env_of(ct))
    for k in env_of(ct):
        problem = deploylib.env_key_problem(k, keys)
        c.check(problem is None, f"Deployment env {k}: {problem}")
    c.check(env.get("BWTHUMB_HOST") == "0.0.0.0", "the server listens on 0.0.0.0 in the pod (BWTHUMB_HOST)")
    port = deploylib.effective(config, env, "port")
    ports = {p.get("name"): p["containerPort"] for p in ct.get("ports", [])}
    c.check(port in ports.values(), f"containerPort {port} = the server's port (found {sorted(ports.values())})")
    # Probes go to the admin listener (its own threads: answered while uploads saturate the main one).
    admin_port = deploylib.effective(config, env, "admin_port")
    c.check(admin_port > 0 and admin_port in ports.values(),
            f"containerPort {admin_port} = the server's admin_port (found {sorted(ports.values())})")
    check_probe(c, "readinessProbe", ct.get("readinessProbe"), "/readyz", ports, admin_port, routes)
    check_probe(c, "livenessProbe", ct.get("livenessProbe"), "/healthz", ports, admin_port, routes)
    if "startupProbe" in ct:
        check_probe(c, "startupProbe", ct["startupProbe"], "/healthz", ports, admin_port, routes)

    # CPU and workers: workers=0 means one per core of the *node*, so it must be explicit.
    workers = deploylib.effective(config, env, "workers")
    render_threads = deploylib.effective(config, env, "render_threads")
    res = ct.get("resources", {})
    req, lim = res.get("requests", {}), res.get("limits", {})
    c.check(workers > 0, f"BWTHUMB_WORKERS is set to the pod's CPU (workers={workers}; 0 = all node cores)")
    if c.check("cpu" in req, "CPU request set"):
        cpu = cpu_cores(req["cpu"])
        c.check(workers > 0 and abs(cpu - workers * max(1, render_threads)) < 1e-9,
                f"CPU request ({req['cpu']}) = workers x render_threads ({workers} x {max(1, render_threads)})")
        if "cpu" in lim:
            c.check(cpu_cores(lim["cpu"]) >= cpu, "CPU limit >= request")
    if c.check("memory" in req and "memory" in lim, "memory request and limit set"):
        c.check(mem_bytes(lim["memory"]) >= mem_bytes(req["memory"]), "memory limit >= request")
        c.check(mem_bytes(lim["memory"]) >= workers * int(config["max_decoded_bytes"]),
                "memory limit holds workers x max_decoded_bytes")

    # Shutdown timing.
    deadline = deploylib.effective(config, env, "deadline_ms") / 1000
    drain = deploylib.effective(config, env, "drain_ms") / 1000
    grace = pod.get("terminationGracePeriodSeconds", 30)
    prestop = ct.get("lifecycle", {}).get("preStop")
    c.check(grace > deadline + drain,
            f"terminationGracePeriodSeconds ({grace}) > deadline ({deadline:g} s) + drain ({drain:g} s)")
    c.check(drain > 0 or prestop is not None,
            "BWTHUMB_DRAIN_MS or a preStop hook keeps serving while endpoints update")
    rp = ct.get("readinessProbe", {})
    detect = rp.get("periodSeconds", 10) * rp.get("failureThreshold", 3)
    c.check(prestop is not None or drain >= detect,
            f"drain ({drain:g} s) >= readiness detection time (period x failureThreshold = {detect} s)")

    # Config file from the ConfigMap, where BWTHUMB_CONFIG points.
    cfg_path = env.get("BWTHUMB_CONFIG")
    c.check(cfg_path is not None, "BWTHUMB_CONFIG is set (image or pod)")
    vols = {v["name"]: v for v in pod.get("volumes", [])}
    mounted = False
    for vm in ct.get("volumeMounts", []):
        v = vols.get(vm["name"])
        c.check(v is not None, f"volumeMount {vm['name']} has a volume")
        if v and "configMap" in v:
            cm = configmaps.get(v["configMap"]["name"])
            c.check(cm is not None, f"ConfigMap {v['configMap']['name']} is defined in deploy/k8s")
            if cm and cfg_path:
                for key in cm.get("data", {}):
                    if os.path.join(vm["mountPath"], key) == cfg_path:
                        mounted = True
    c.check(mounted, f"a ConfigMap key is mounted at BWTHUMB_CONFIG ({cfg_path})")
    sc = ct.get("securityContext", {})
    psc = pod.get("securityContext", {})
    c.check(psc.get("runAsNonRoot") is True, "pod runs as non-root")
    c.check(sc.get("allowPrivilegeEscalation") is False, "no privilege escalation")
    return labels, ports


def run_shard_script(c, job_ct, completions):
    """Runs the Job's bash script for every index against a sample list, with a stand-in bwthumb
    that copies its --list file out; compares with awk 'NR % N == IDX'."""
    cmd = job_ct.get("command", []) + job_ct.get("args", [])
    if not c.check(cmd[:2] == ["bash", "-c"] and len(cmd) == 3, "backfill container runs a bash -c script"):
        return
    script = cmd[2]
    c.check("bwthumb batch --list" in script, "the script runs bwthumb batch --list")
    if not shutil.which("bash"):
        return
    env_base = env_of(job_ct)
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        lines = [f"/data/models/m{i:03d}/model {i}.glb" for i in range(1, 24)] + ["# comment", "/data/last.glb"]
        (d / "models.txt").write_text("\n".join(lines), encoding="utf-8")  # no final newline
        (d / "bin").mkdir()
        fake = d / "bin" / "bwthumb"
        fake.write_text('#!/bin/bash\nprintf "%s\\n" "$@" >"$CAPTURE.args"\ncp "$3" "$CAPTURE.list"\n', encoding="utf-8")
        fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
        seen = []
        for idx in range(completions):
            env = dict(os.environ)
            env.update(env_base)
            env.update({"JOB_COMPLETION_INDEX": str(idx), "LIST": str(d / "models.txt"), "SCRATCH": str(d),
                        "PATH": f"{d / 'bin'}:{os.environ.get('PATH', '/usr/bin:/bin')}",
                        "CAPTURE": str(d / f"cap{idx}")})
            r = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True, timeout=30)
            if not c.check(r.returncode == 0, f"shard script index {idx} runs ({r.stderr.strip()})"):
                return
            got = (d / f"cap{idx}.list").read_text(encoding="utf-8").splitlines()
            want = subprocess.run(["awk", "-v", f"n={completions}", "-v", f"i={idx}", "NR % n == i",
                                   str(d / "models.txt")], capture_output=True, text=True).stdout.splitlines()
            c.check(got == want, f"shard {idx} = awk 'NR % {completions} == {idx}' ({len(got)} vs {len(want)} lines)")
            args = (d / f"cap{idx}.args").read_text(encoding="utf-8").splitlines()
            c.check(args[:2] == ["batch", "--list"] and args[3] == env_base.get("OUT"),
                    f"shard {idx} calls bwthumb batch --list SHARD $OUT ({args[:4]})")
            seen += got
        c.check(sorted(seen) == sorted(lines), "the shards together hold every line of the list exactly once")


def check_job(c, job, pvcs, keys):
    spec = job["spec"]
    c.check(spec.get("completionMode") == "Indexed", "backfill Job is completionMode: Indexed")
    completions = spec.get("completions", 1)
    parallelism = spec.get("parallelism", 1)
    c.check(1 <= parallelism <= completions, f"1 <= parallelism ({parallelism}) <= completions ({completions})")
    pod = spec["template"]["spec"]
    c.check(pod.get("restartPolicy") == "Never", "restartPolicy Never (needed by podFailurePolicy)")
    ct = pod["containers"][0]
    env = env_of(ct)
    for k in env:
        problem = deploylib.env_key_problem(k, keys)
        c.check(problem is None, f"Job env {k}: {problem}")
    c.check(env.get("SHARDS") == str(completions), f"SHARDS ({env.get('SHARDS')}) = completions ({completions})")
    if "JOBS" in env and "cpu" in ct.get("resources", {}).get("requests", {}):
        c.check(int(env["JOBS"]) == cpu_cores(ct["resources"]["requests"]["cpu"]), "JOBS (-j) = CPU request")
    vols = {v["name"]: v for v in pod.get("volumes", [])}
    mounts = {vm["mountPath"]: vm["name"] for vm in ct.get("volumeMounts", [])}
    for path in ("LIST", "OUT", "SCRATCH"):
        if path in env:
            c.check(any(env[path] == m or env[path].startswith(m.rstrip("/") + "/") for m in mounts),
                    f"{path} ({env[path]}) is on a mounted volume")
    for name in mounts.values():
        v = vols.get(name)
        c.check(v is not None, f"Job volumeMount {name} has a volume")
        if v and "persistentVolumeClaim" in v:
            claim = v["persistentVolumeClaim"]["claimName"]
            c.check(claim in pvcs, f"PVC {claim} is defined in deploy/k8s")
            if claim in pvcs and parallelism > 1:
                c.check("ReadWriteMany" in pvcs[claim]["spec"].get("accessModes", []),
                        f"PVC {claim} is ReadWriteMany (parallel pods mount it)")
    run_shard_script(c, ct, completions)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parents[2])
    ap.add_argument("--server", type=pathlib.Path, help="built bwthumb-server (its --help lists the keys)")
    args = ap.parse_args()
    repo = args.repo.resolve()
    c = deploylib.Checker("check_k8s")
    keys, source = deploylib.config_keys(repo, args.server)
    print(f"config keys from {source}: {len(keys)}")
    config = deploylib.load_config(repo)
    routes = server_get_routes(repo)
    c.check({"/healthz", "/readyz"} <= routes, f"the server has /healthz and /readyz routes ({sorted(routes)})")

    docs = []
    for f in sorted((repo / "deploy" / "k8s").glob("*.yaml")):
        try:
            for d in yaml.safe_load_all(f.read_text(encoding="utf-8")):
                if d:
                    docs.append((f.name, d))
        except yaml.YAMLError as e:
            c.check(False, f"{f.name} parses as YAML: {e}")
    by_kind = {}
    for fname, d in docs:
        c.check({"apiVersion", "kind", "metadata"} <= set(d), f"{fname}: {d.get('kind')} has apiVersion/kind/metadata")
        by_kind.setdefault(d["kind"], {})[d["metadata"]["name"]] = d
    for kind in ("Deployment", "Service", "HorizontalPodAutoscaler", "PodDisruptionBudget", "ConfigMap", "Job"):
        c.check(kind in by_kind, f"deploy/k8s defines a {kind}")

    # ConfigMap = generated from config/bwthumb.json.
    gen = repo / "deploy" / "k8s" / "generate-configmap.py"
    r = subprocess.run([sys.executable, str(gen), "--repo", str(repo), "--check"], capture_output=True, text=True)
    c.check(r.returncode == 0, f"deploy/k8s/configmap.yaml is what generate-configmap.py makes ({r.stderr.strip()})")
    configmaps = by_kind.get("ConfigMap", {})
    with open(repo / "config" / "bwthumb.json", encoding="utf-8") as f:
        raw_config = json.load(f)
    c.check(any(json.loads(cm.get("data", {}).get("bwthumb.json", "null")) == raw_config for cm in configmaps.values()),
            "a ConfigMap holds config/bwthumb.json (same JSON)")

    img_env = image_env(repo)
    labels, ports = {}, {}
    for dep in by_kind.get("Deployment", {}).values():
        labels, ports = check_deployment(c, dep, keys, config, routes, img_env, configmaps)
        dep_name = dep["metadata"]["name"]
        replicas = dep["spec"].get("replicas", 1)
    for svc in by_kind.get("Service", {}).values():
        c.check(selector_matches(svc["spec"].get("selector", {}), labels), "Service selects the Deployment's pods")
        for p in svc["spec"].get("ports", []):
            t = p.get("targetPort", p.get("port"))
            c.check(t in ports or t in ports.values(), f"Service targetPort {t} is a container port")
    for pdb in by_kind.get("PodDisruptionBudget", {}).values():
        c.check(pdb["apiVersion"] == "policy/v1", "PDB is policy/v1")
        c.check(selector_matches(pdb["spec"]["selector"].get("matchLabels", {}), labels), "PDB selects the Deployment's pods")
        c.check(("minAvailable" in pdb["spec"]) != ("maxUnavailable" in pdb["spec"]), "PDB sets one of minAvailable/maxUnavailable")
    for hpa in by_kind.get("HorizontalPodAutoscaler", {}).values():
        c.check(hpa["apiVersion"] == "autoscaling/v2", "HPA is autoscaling/v2")
        t = hpa["spec"]["scaleTargetRef"]
        c.check(t.get("kind") == "Deployment" and t.get("name") == dep_name, "HPA targets the Deployment")
        c.check(any(m.get("type") == "Resource" and m["resource"]["name"] == "cpu" for m in hpa["spec"]["metrics"]),
                "HPA scales on CPU")
        lo, hi = hpa["spec"].get("minReplicas", 1), hpa["spec"]["maxReplicas"]
        c.check(2 <= lo <= replicas <= hi, f"HPA minReplicas ({lo}) >= 2 and <= Deployment replicas ({replicas}) <= max ({hi})")
    pvcs = by_kind.get("PersistentVolumeClaim", {})
    for job in by_kind.get("Job", {}).values():
        check_job(c, job, pvcs, keys)
    return c.finish()


if __name__ == "__main__":
    sys.exit(main())
