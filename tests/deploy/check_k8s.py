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
  * Service/PDB/HPA select/target the Deployment, which has no `replicas` when an HPA owns it;
    the ConfigMap equals the one generated from config/bwthumb.json and is mounted where the
    image's BWTHUMB_CONFIG points;
  * the Indexed backfill Job: SHARDS = completions, mounts a defined PVC, its script (run here with
    bash and a stand-in bwthumb) calls `bwthumb batch --list LIST --root MODELS --shard INDEX/SHARDS
    OUT` for each index, and the real bwthumb (beside --server) splits a list into exactly those
    shards; the work-queue Job: no completions, Redis >= 6.2 behind a defined Service, an init
    container that fills the queue once per Job uid, workers `bwthumb batch --queue` with --root;
  * monitoring: the ServiceMonitor scrapes the port named `admin` of the server's Service on
    /metrics; every metric and label in the PrometheusRule and the Grafana dashboard
    (deploy/grafana/*.json) is one that server/src/metrics.cpp exports; the alerts cover error
    rate, p99, queue saturation and 503 rate; the queue alert's divisor is the pods' `queue`.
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


def exported_metrics(repo):
    """{series name: type} of server/src/metrics.cpp (histograms also give _bucket/_sum/_count),
    and the label names it writes."""
    src = "".join((repo / "server" / "src" / f).read_text(encoding="utf-8") for f in ("metrics.cpp", "service.cpp", "shared_store.cpp", "result_cache.cpp"))
    names = {}
    for name, kind in re.findall(r"# TYPE (bwthumb_[a-z_]+) (counter|gauge|histogram)", src):
        names[name] = kind
        if kind == "histogram":
            for suffix in ("_bucket", "_sum", "_count"):
                names[name + suffix] = kind
    labels = set(re.findall(r'([a-z_]+)=\\"', src)) | {"le"}
    return names, labels


def check_promql(c, where, expr, metrics, labels):
    used = set(re.findall(r"\b(bwthumb_[a-z_]+)\b", expr))
    c.check(bool(used), f"{where}: uses a bwthumb metric ({expr.strip()[:60]})")
    for m in sorted(used):
        c.check(m in metrics, f"{where}: metric {m} is exported by server/src/metrics.cpp "
                              f"(if it is needed, the server must add it)")
    for sel in re.findall(r"\{([^}]*)\}", expr):
        for name in re.findall(r"([a-z_]+)\s*(?:=~|!=|!~|=)", sel):
            c.check(name in labels, f"{where}: label {name} is one metrics.cpp writes ({sorted(labels)})")
    for name in re.findall(r"\b(?:by|without)\s*\(([^)]*)\)", expr):
        for lab in (x.strip() for x in name.split(",")):
            c.check(lab in labels | {"pod", "namespace", "instance", "job", "service"},
                    f"{where}: grouping label {lab} exists")
    c.check(expr.count("(") == expr.count(")"), f"{where}: balanced parentheses")


def check_monitoring(c, repo, by_kind, server_service, config, env):
    metrics, labels = exported_metrics(repo)
    c.check(len(metrics) >= 10, f"metric names read from server/src/metrics.cpp ({len(metrics)})")
    service_src = (repo / "server" / "src" / "service.cpp").read_text(encoding="utf-8")
    c.check('metrics.request("/v1/thumbnails"' in service_src, 'the server labels thumbnails route="/v1/thumbnails"')
    sms = by_kind.get("ServiceMonitor", {})
    c.check(len(sms) == 1, "deploy/k8s defines a ServiceMonitor")
    for sm in sms.values():
        c.check(sm["apiVersion"] == "monitoring.coreos.com/v1", "ServiceMonitor is monitoring.coreos.com/v1")
        svc_labels = (server_service or {}).get("metadata", {}).get("labels", {})
        c.check(selector_matches(sm["spec"]["selector"].get("matchLabels", {}), svc_labels),
                "ServiceMonitor selects the server's Service (by its labels)")
        ports = {p.get("name"): p for p in (server_service or {}).get("spec", {}).get("ports", [])}
        for ep in sm["spec"].get("endpoints", []):
            c.check(ep.get("port") == "admin", f"ServiceMonitor scrapes the port named admin ({ep.get('port')})")
            c.check(ep.get("path", "/metrics") == "/metrics", "ServiceMonitor path is /metrics")
            c.check(ep.get("port") in ports, "the server's Service has that port")
    rules = by_kind.get("PrometheusRule", {})
    c.check(len(rules) == 1, "deploy/k8s defines a PrometheusRule")
    alerts = {}
    for pr in rules.values():
        c.check(pr["apiVersion"] == "monitoring.coreos.com/v1", "PrometheusRule is monitoring.coreos.com/v1")
        for g in pr["spec"]["groups"]:
            for rule in g["rules"]:
                if "alert" in rule:
                    alerts[rule["alert"]] = rule
                    check_promql(c, f"alert {rule['alert']}", rule["expr"], metrics, labels)
                    c.check("summary" in rule.get("annotations", {}), f"alert {rule['alert']} has a summary")
                    c.check("severity" in rule.get("labels", {}), f"alert {rule['alert']} has a severity")
    exprs = {name: " ".join(r["expr"].split()) for name, r in alerts.items()}
    def covers(what, pred):
        c.check(any(pred(e) for e in exprs.values()), f"an alert on {what}")
    covers("the error rate (5xx)", lambda e: "bwthumb_requests_total" in e and '"5.."' in e)
    covers("p99 latency", lambda e: "histogram_quantile(0.99" in e and "bwthumb_request_duration_seconds_bucket" in e)
    covers("queue saturation", lambda e: "bwthumb_queue_depth" in e)
    covers("the 503 rate", lambda e: 'status="503"' in e)
    queue = deploylib.effective(config, env, "queue")
    for name, e in exprs.items():
        m = re.search(r"bwthumb_queue_depth\)?\s*/\s*(\d+)", e)
        if m:
            c.check(int(m.group(1)) == queue, f"alert {name}: divides the queue depth by the pods' queue ({queue})")
        elif "bwthumb_queue_depth" in e:
            c.check("bwthumb_queue_capacity" in e, f"alert {name}: divides the queue depth by bwthumb_queue_capacity")
    dashboards = sorted((repo / "deploy" / "grafana").glob("*.json"))
    c.check(bool(dashboards), "a Grafana dashboard in deploy/grafana/")
    for f in dashboards:
        try:
            d = json.loads(f.read_text(encoding="utf-8"))
        except ValueError as e:
            c.check(False, f"{f.name} is JSON: {e}")
            continue
        c.check(bool(d.get("title")) and bool(d.get("uid")), f"{f.name}: has a title and a uid")
        targets = [(p.get("title", "?"), tg["expr"]) for p in d.get("panels", []) for tg in p.get("targets", [])]
        c.check(len(targets) >= 6, f"{f.name}: {len(targets)} queries")
        for title, expr in targets:
            check_promql(c, f"{f.name} panel '{title}'", expr, metrics, labels)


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


def run_shard_script(c, job_ct, completions, cli):
    """Runs the Job's bash script for every index with a stand-in bwthumb that records its
    arguments; then runs the real bwthumb on a list of missing models for each --shard: each model
    fails at once, so its "failed:" lines name exactly the shard's models (k % N == I)."""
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
        lines = [f"{d}/models/m{i:03d}/model {i}.glb" for i in range(1, 24)] + ["# comment", f"{d}/models/last.glb"]
        (d / "models.txt").write_text("\n".join(lines), encoding="utf-8")  # no final newline
        models = [x for x in lines if not x.startswith("#")]
        (d / "bin").mkdir()
        fake = d / "bin" / "bwthumb"
        fake.write_text('#!/bin/bash\nprintf "%s\\n" "$@" >"$CAPTURE.args"\n', encoding="utf-8")
        fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
        seen = []
        for idx in range(completions):
            env = dict(os.environ)
            env.update(env_base)
            env.update({"JOB_COMPLETION_INDEX": str(idx), "LIST": str(d / "models.txt"), "MODELS": str(d / "models"),
                        "OUT": str(d / "out"), "PATH": f"{d / 'bin'}:{os.environ.get('PATH', '/usr/bin:/bin')}",
                        "CAPTURE": str(d / f"cap{idx}")})
            r = subprocess.run(["bash", "-c", script], env=env, capture_output=True, text=True, timeout=30)
            if not c.check(r.returncode == 0, f"shard script index {idx} runs ({r.stderr.strip()})"):
                return
            args = (d / f"cap{idx}.args").read_text(encoding="utf-8").splitlines()
            want = ["batch", "--list", env["LIST"], "--root", env["MODELS"], "--shard", f"{idx}/{completions}", env["OUT"]]
            c.check(args[:8] == want, f"shard {idx} calls bwthumb batch --list LIST --root MODELS --shard {idx}/{completions} OUT ({args[:8]})")
            if cli and cli.exists():
                r = subprocess.run([str(cli)] + args[:8], capture_output=True, text=True, timeout=60)
                got = [x[len("failed: "):x.index(": ", len("failed: "))] for x in r.stderr.splitlines() if x.startswith("failed: ")]
                want_models = [m for k, m in enumerate(models) if k % completions == idx]
                c.check(r.returncode == 1 and sorted(got) == sorted(want_models),
                        f"bwthumb batch --shard {idx}/{completions} takes the models k % {completions} == {idx} "
                        f"({len(got)} vs {len(want_models)}; {r.stderr.strip()[-200:]})")
                seen += got
        if cli and cli.exists():
            c.check(sorted(seen) == sorted(models), "the shards together hold every model of the list exactly once")


def check_pod_volumes(c, pod, containers, env, pvcs, parallel, paths):
    vols = {v["name"]: v for v in pod.get("volumes", [])}
    mounts = {vm["mountPath"]: vm["name"] for ct in containers for vm in ct.get("volumeMounts", [])}
    for path in paths:
        if path in env:
            c.check(any(env[path] == m or env[path].startswith(m.rstrip("/") + "/") for m in mounts),
                    f"{path} ({env[path]}) is on a mounted volume")
    for name in set(mounts.values()):
        v = vols.get(name)
        c.check(v is not None, f"Job volumeMount {name} has a volume")
        if v and "persistentVolumeClaim" in v:
            claim = v["persistentVolumeClaim"]["claimName"]
            c.check(claim in pvcs, f"PVC {claim} is defined in deploy/k8s")
            if claim in pvcs and parallel:
                c.check("ReadWriteMany" in pvcs[claim]["spec"].get("accessModes", []),
                        f"PVC {claim} is ReadWriteMany (parallel pods mount it)")


def check_job_env(c, ct, keys):
    env = env_of(ct)
    for k in env:
        problem = deploylib.env_key_problem(k, keys)
        c.check(problem is None, f"Job env {k}: {problem}")
    if "JOBS" in env and "cpu" in ct.get("resources", {}).get("requests", {}):
        c.check(int(env["JOBS"]) == cpu_cores(ct["resources"]["requests"]["cpu"]), "JOBS (-j) = CPU request")
    return env


def expand(args, env):
    """Kubernetes $(VAR) expansion of container args."""
    return [re.sub(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)", lambda m: env.get(m.group(1), m.group(0)), a) for a in args]


def check_queue_job(c, job, pvcs, keys, services, deployments):
    name = job["metadata"]["name"]
    spec = job["spec"]
    c.check("completions" not in spec and spec.get("completionMode", "NonIndexed") == "NonIndexed",
            f"{name}: work-queue Job (no completions, not Indexed)")
    c.check(spec.get("parallelism", 1) >= 2, f"{name}: several pods take from the queue")
    pod = spec["template"]["spec"]
    c.check(pod.get("restartPolicy") == "Never", f"{name}: restartPolicy Never (needed by podFailurePolicy)")
    rules = spec.get("podFailurePolicy", {}).get("rules", [])
    c.check(any(r.get("action") == "FailJob" and 2 in r.get("onExitCodes", {}).get("values", []) for r in rules),
            f"{name}: exit 2 (bad arguments) fails the Job at once")
    c.check(not any(1 in r.get("onExitCodes", {}).get("values", []) for r in rules),
            f"{name}: no rule on exit 1 (failed models are recorded, the worker exits 0)")
    ct = pod["containers"][0]
    env = check_job_env(c, ct, keys)
    args = expand(ct.get("command", []) + ct.get("args", []), env)
    c.check(args[:3] == ["bwthumb", "batch", "--queue"], f"{name}: runs bwthumb batch --queue ({args[:3]})")
    c.check("--root" in args, f"{name}: passes --root (outputs mirror the model paths: unique names)")
    url = args[3] if len(args) > 3 else ""
    m = re.fullmatch(r"redis://([a-z0-9.-]+):(\d+)/(\S+)", url)
    if c.check(m is not None, f"{name}: the queue is redis://HOST:PORT/KEY ({url})"):
        host, port = m.group(1).split(".")[0], int(m.group(2))
        svc = services.get(host)
        if c.check(svc is not None, f"{name}: Service {host} of the queue is defined in deploy/k8s"):
            c.check(any(p["port"] == port for p in svc["spec"]["ports"]), f"Service {host} has port {port}")
            backing = [d for d in deployments.values()
                       if selector_matches(svc["spec"]["selector"], d["spec"]["template"]["metadata"].get("labels", {}))]
            if c.check(len(backing) == 1, f"Service {host} selects one Deployment"):
                image = backing[0]["spec"]["template"]["spec"]["containers"][0]["image"]
                ver = re.search(r"redis:(\d+)\.(\d+)", image)
                c.check(ver is not None and (int(ver.group(1)), int(ver.group(2))) >= (6, 2),
                        f"the queue runs Redis >= 6.2 (BLMOVE, LMOVE): {image}")
    inits = pod.get("initContainers", [])
    fill = [expand(i.get("command", []) + i.get("args", []), env_of(i)) for i in inits]
    c.check(any(f[:3] == ["bwthumb", "queue", "push"] and url in f and "--once" in f for f in fill),
            f"{name}: an init container fills the same queue once per Job (bwthumb queue push {url} --once ...)")
    for i in inits:
        for e in i.get("env", []):
            if e["name"] == "JOB_UID":
                c.check("controller-uid" in e.get("valueFrom", {}).get("fieldRef", {}).get("fieldPath", ""),
                        f"{name}: --once is the Job's uid (a rerun refills)")
    c.check("LEASE_SECONDS" in env and "--lease-seconds" in args, f"{name}: the lease is set explicitly")
    check_pod_volumes(c, pod, [ct] + inits, env, pvcs, True, ("MODELS", "OUT"))


def check_job(c, job, pvcs, keys, cli):
    spec = job["spec"]
    c.check(spec.get("completionMode") == "Indexed", "backfill Job is completionMode: Indexed")
    completions = spec.get("completions", 1)
    parallelism = spec.get("parallelism", 1)
    c.check(1 <= parallelism <= completions, f"1 <= parallelism ({parallelism}) <= completions ({completions})")
    pod = spec["template"]["spec"]
    c.check(pod.get("restartPolicy") == "Never", "restartPolicy Never (needed by podFailurePolicy)")
    ct = pod["containers"][0]
    env = check_job_env(c, ct, keys)
    c.check(env.get("SHARDS") == str(completions), f"SHARDS ({env.get('SHARDS')}) = completions ({completions})")
    check_pod_volumes(c, pod, [ct], env, pvcs, parallelism > 1, ("LIST", "MODELS", "OUT"))
    run_shard_script(c, ct, completions, cli)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", type=pathlib.Path, default=pathlib.Path(__file__).resolve().parents[2])
    ap.add_argument("--server", type=pathlib.Path, help="built bwthumb-server (its --help lists the keys)")
    ap.add_argument("--cli", type=pathlib.Path, help="built bwthumb (default: beside --server)")
    args = ap.parse_args()
    cli = args.cli or (args.server.parent / "bwthumb" if args.server else None)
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
    for kind in ("Deployment", "Service", "HorizontalPodAutoscaler", "PodDisruptionBudget", "ConfigMap", "Job",
                 "ServiceMonitor", "PrometheusRule"):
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
    labels, ports, server_env = {}, {}, dict(img_env)
    deployments = by_kind.get("Deployment", {})
    server = deployments.get("bwthumb")
    c.check(server is not None, "the server Deployment is named bwthumb")
    for name, dep in deployments.items():
        c.check(selector_matches(dep["spec"]["selector"].get("matchLabels", {}),
                                 dep["spec"]["template"]["metadata"].get("labels", {})), f"Deployment {name} selector matches its pods")
    dep_name = None
    if server:
        labels, ports = check_deployment(c, server, keys, config, routes, img_env, configmaps)
        server_env.update(env_of(server["spec"]["template"]["spec"]["containers"][0]))
        dep_name = server["metadata"]["name"]
    services = by_kind.get("Service", {})
    server_service = None
    for sname, svc in services.items():
        backing = [d for d in deployments.values()
                   if selector_matches(svc["spec"].get("selector", {}), d["spec"]["template"]["metadata"].get("labels", {}))]
        if not c.check(len(backing) == 1, f"Service {sname} selects the pods of one Deployment"):
            continue
        if backing[0] is server:
            server_service = svc
        pod_ports = {p.get("name"): p["containerPort"] for p in backing[0]["spec"]["template"]["spec"]["containers"][0].get("ports", [])}
        for p in svc["spec"].get("ports", []):
            t_ = p.get("targetPort", p.get("port"))
            c.check(t_ in pod_ports or t_ in pod_ports.values(), f"Service {sname} targetPort {t_} is a container port")
    c.check(server_service is not None, "a Service selects the server's pods")
    for pdb in by_kind.get("PodDisruptionBudget", {}).values():
        c.check(pdb["apiVersion"] == "policy/v1", "PDB is policy/v1")
        c.check(selector_matches(pdb["spec"]["selector"].get("matchLabels", {}), labels), "PDB selects the Deployment's pods")
        c.check(("minAvailable" in pdb["spec"]) != ("maxUnavailable" in pdb["spec"]), "PDB sets one of minAvailable/maxUnavailable")
    for hpa in by_kind.get("HorizontalPodAutoscaler", {}).values():
        c.check(hpa["apiVersion"] == "autoscaling/v2", "HPA is autoscaling/v2")
        t_ = hpa["spec"]["scaleTargetRef"]
        c.check(t_.get("kind") == "Deployment" and t_.get("name") == dep_name, "HPA targets the Deployment")
        c.check(any(m.get("type") == "Resource" and m["resource"]["name"] == "cpu" for m in hpa["spec"]["metrics"]),
                "HPA scales on CPU")
        lo, hi = hpa["spec"].get("minReplicas", 1), hpa["spec"]["maxReplicas"]
        c.check(2 <= lo <= hi, f"HPA minReplicas ({lo}) >= 2 and <= maxReplicas ({hi})")
        if server:
            c.check("replicas" not in server["spec"],
                    f"the Deployment sets no replicas while the HPA owns them (found {server['spec'].get('replicas')})")
    pvcs = by_kind.get("PersistentVolumeClaim", {})
    jobs = by_kind.get("Job", {})
    c.check(any(j["spec"].get("completionMode") == "Indexed" for j in jobs.values()), "an Indexed backfill Job")
    c.check(any("completions" not in j["spec"] for j in jobs.values()), "a work-queue backfill Job")
    for job in jobs.values():
        if job["spec"].get("completionMode") == "Indexed":
            check_job(c, job, pvcs, keys, cli)
        else:
            check_queue_job(c, job, pvcs, keys, services, deployments)
    check_monitoring(c, repo, by_kind, server_service, config, server_env)
    return c.finish()


if __name__ == "__main__":
    sys.exit(main())
